#!/usr/bin/env bash
# install_test.sh BUILD_DIR — `cmake --install` into a scratch prefix, its layout checked (every
# part in place, the units naming the prefix, no test executables, no text file naming the
# checkout or the build), then tests/installed_use.sh runs the install from outside the checkout
# with checkout and build hidden. Needs no root; changes nothing outside its scratch folder.
set -euo pipefail
BUILD="$(cd "$1" && pwd)"
here="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(dirname "$here")"
work="$(mktemp -d /tmp/tandem-install-test.XXXXXX)"
trap 'rm -rf "$work"' EXIT
prefix="$work/prefix"
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

cmake --install "$BUILD" --prefix "$prefix" >"$work/install.log"
echo "installed $(find "$prefix" -type f | wc -l) files into $prefix ($(du -sh "$prefix" | cut -f1))"

for f in bin/tandem libexec/tandem/tandem_ekf libexec/tandem/tandem_sim libexec/tandem/tandem_eval libexec/tandem/tandem_media.so \
  libexec/tandem/tandem_info libexec/tandem/plot_log.sh share/tandem/profiles/sim.yaml share/tandem/supervisord.conf \
  share/tandem/lcmtypes/ekf_state_t.lcm include/tandem/ekf_state_t.hpp lib/cmake/tandem/tandemConfig.cmake \
  lib/cmake/tandem/tandemTargets.cmake lib/python3/dist-packages/tandem/imu_t.py \
  lib/python3/dist-packages/tandem_lcmlog.py share/tandem/examples/load_log.py \
  share/bash-completion/completions/tandem lib/systemd/system/tandem@.service \
  lib/systemd/system/tandem-logger.service lib/systemd/system/tandem.target \
  lib/systemd/system/tandem-arm-pc.target lib/systemd/system/tandem-robot-pc.target share/tandem/profiles/hardware.yaml; do
  [ -e "$prefix/$f" ] || fail "not installed: $f"
done
extra="$(find "$prefix/libexec/tandem" -name '*test*' -o -name 'tandem_bench*' -o -name '*fuzz*' -o -name 'tandem_bus_*')"
[ -z "$extra" ] || fail "test or benchmark executables installed: $extra"
grep -qxF "ExecStart=$prefix/libexec/tandem/tandem_%i --config $prefix/etc/tandem/profile.yaml" \
  "$prefix/lib/systemd/system/tandem@.service" || fail "tandem@.service: $(grep ExecStart "$prefix/lib/systemd/system/tandem@.service")"
grep -qF -- "-s $prefix/var/log/tandem/tandem-" "$prefix/lib/systemd/system/tandem-logger.service" ||
  fail "tandem-logger.service: $(grep ExecStart "$prefix/lib/systemd/system/tandem-logger.service")"
# the units as systemd reads them (where systemd-analyze is): each host's target and what it starts
if command -v systemd-analyze >/dev/null; then
  units="$prefix/lib/systemd/system"
  for u in tandem.target tandem-arm-pc.target tandem-robot-pc.target tandem-logger.service tandem@ekf.service \
    tandem@ultrasonic.service; do
    (cd "$units" && SYSTEMD_UNIT_PATH="$units:" systemd-analyze verify "$u") >"$work/verify" 2>&1 || true
    [ ! -s "$work/verify" ] || fail "systemd-analyze verify $u: $(cat "$work/verify")"
  done
fi
if grep -rlI '@TANDEM_' "$prefix" >"$work/refs"; then fail "a @TANDEM_…@ left in $(tr '\n' ' ' <"$work/refs")"; fi
if grep -rlI -e "$ROOT" -e "$BUILD" "$prefix" >"$work/refs"; then
  fail "installed text files name the checkout or the build folder: $(tr '\n' ' ' <"$work/refs")"
fi

if ! bash "$here/installed_use.sh" "$work" "$prefix" "$BUILD" "$ROOT" >"$work/use.log" 2>&1; then
  fail "the installed tandem (tests/installed_use.sh):"
fi
cat "$work/use.log"

[ "$failures" -eq 0 ] && echo "install test: ok" || echo "install test: $failures failures"
[ "$failures" -eq 0 ]

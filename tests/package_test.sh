#!/usr/bin/env bash
# package_test.sh BUILD_DIR — the .deb end to end, as root, on this machine: `cpack` in BUILD_DIR,
# `dpkg -I`/`-c` of the package, `dpkg -i`, then tests/installed_use.sh with the checkout and the
# build hidden (sim, eval, info, the Python example, completion, find_package against /usr), then
# `dpkg -r` and a check that every file `dpkg -L` listed is gone and no folder of tandem's is
# left. It installs and removes a package, so ctest runs it only with TANDEM_PACKAGE_TEST=1
# (otherwise it is skipped, exit 77); it refuses to run over a tandem already installed.
set -euo pipefail
BUILD="$(cd "$1" && pwd)"
here="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(dirname "$here")"
if [ -n "${CTEST_RUN:-}" ] && [ "${TANDEM_PACKAGE_TEST:-0}" != 1 ]; then
  echo "skipped: installs a package; run with TANDEM_PACKAGE_TEST=1 (as root)"
  exit 77
fi
[ "$(id -u)" -eq 0 ] || { echo "package_test: dpkg -i needs root" >&2; exit 1; }
if dpkg-query -W -f='${Status}' tandem 2>/dev/null | grep -q 'install ok'; then
  echo "package_test: a tandem package is installed already; not touching it (dpkg -r tandem first)" >&2
  exit 1
fi
work="$(mktemp -d /tmp/tandem-package-test.XXXXXX)"
installed=0
cleanup() {
  if [ "$installed" = 1 ]; then dpkg -r tandem >/dev/null 2>&1 || true; fi
  rm -rf "$work"
}
trap cleanup EXIT

echo "== cpack"
(cd "$BUILD" && cpack -G DEB -B "$work/cpack") >"$work/cpack.log" 2>&1 || { cat "$work/cpack.log"; exit 1; }
deb="$(ls "$work"/cpack/tandem_*.deb)"
echo "$(basename "$deb"): $(stat -c %s "$deb") bytes, $(dpkg-deb -c "$deb" | grep -vc '^d') files"
dpkg-deb -I "$deb"
[ "$(dpkg-deb -f "$deb" Package)" = tandem ] || { echo "FAIL: the package is not named tandem"; exit 1; }
for want in liblcm1 libyaml-cpp0.7 libopencv-core libspdlog; do
  dpkg-deb -f "$deb" Depends | grep -q "$want" || { echo "FAIL: Depends has no $want"; exit 1; }
done

echo "== dpkg -i"
find /usr /etc /var/lib/systemd -xdev 2>/dev/null | sort >"$work/before.txt"
dpkg -i "$deb"
installed=1
dpkg -L tandem | sort >"$work/files.txt"
echo "dpkg -L tandem: $(wc -l <"$work/files.txt") paths, $(while read -r f; do [ -f "$f" ] && echo; done <"$work/files.txt" | wc -l) files, installed size $(dpkg-query -W -f='${Installed-Size}' tandem) KiB"

echo "== the installed tandem, checkout and build hidden"
bash "$here/installed_use.sh" "$work" /usr "$BUILD" "$ROOT"

echo "== dpkg -r"
# the byte code Python wrote as root beside the modules goes with the package (its prerm)
echo "before dpkg -r: $(find /usr/lib/python3/dist-packages -path '*__pycache__*' -name '*tandem*' -o -path '*/dist-packages/tandem/__pycache__/*' | wc -l) tandem .pyc files"
dpkg -r tandem
installed=0
left=0
while read -r f; do
  if [ -f "$f" ] || [ -L "$f" ]; then echo "FAIL: left behind: $f"; left=$((left + 1)); fi
done <"$work/files.txt"
for d in /usr/libexec/tandem /usr/share/tandem /usr/include/tandem /usr/lib/cmake/tandem /usr/lib/python3/dist-packages/tandem; do
  if [ -e "$d" ]; then echo "FAIL: left behind: $d"; left=$((left + 1)); fi
done
find /usr /etc /var/lib/systemd -xdev 2>/dev/null | sort >"$work/after.txt"
new="$(comm -13 "$work/before.txt" "$work/after.txt")"
if [ -n "$new" ]; then echo "FAIL: new after dpkg -i and -r: $new"; left=$((left + 1)); fi
[ "$left" -eq 0 ] || exit 1
echo "dpkg -r tandem: every file of the $(wc -l <"$work/files.txt") paths dpkg -L listed is gone, no folder of tandem's left, nothing new under /usr, /etc, /var/lib/systemd"
echo "package test: ok"

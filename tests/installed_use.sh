#!/usr/bin/env bash
# installed_use.sh WORK PREFIX [HIDE...] — use an installed tandem the way a user of the install
# would, in WORK (a scratch folder outside the checkout) with PATH holding only PREFIX/bin and
# the system's: `tandem --version`, `tandem sim` (5 simulated seconds without camera; 2 with JPEG frames
# through the installed video and image module), `eval` and
# `info` of its log, `info` of the committed live log, the Python example, the Python types and
# reader, the installed bash completion, `tandem build` refused, and tests/find_package (another
# project: find_package(tandem), encode and decode a message) built against PREFIX.
# HIDE...: folders (the checkout, the build) laid under empty tmpfs mounts in a private mount
# namespace while this runs (as root; otherwise they are only off PATH), so nothing can reach
# them. Used by tests/install_test.sh (a scratch prefix) and tests/package_test.sh (/usr).
set -euo pipefail
work="$1" prefix="$2"
shift 2
if [ $# -gt 0 ] && [ -z "${TANDEM_HIDDEN:-}" ]; then
  here="$(cd "$(dirname "$0")" && pwd)"
  root="$(dirname "$here")"
  # what the run needs from the checkout, copied out before it is hidden
  cp "$here/installed_use.sh" "$here/test_completion.sh" "$work/"
  cp "$root/logs/dynamic_live.lcm" "$work/live.lcm"
  rm -rf "$work/find_package" && cp -r "$here/find_package" "$work/find_package"
  if [ "$(id -u)" -eq 0 ] && unshare -m true 2>/dev/null; then
    echo "hidden under empty tmpfs mounts: $*"
    # deepest first: a folder inside another is mounted over before its parent is
    mapfile -t hide < <(printf '%s\n' "$@" | awk '{ print length($0), $0 }' | sort -rn | cut -d' ' -f2-)
    exec env TANDEM_HIDDEN=1 unshare -m bash -c \
      'for d in "${@:3}"; do mount -t tmpfs none "$d"; done; exec bash "$1/installed_use.sh" "$1" "$2"' \
      hide "$work" "$prefix" "${hide[@]}"
  fi
  echo "not root or no mount namespace: $* are only off PATH"
  exec env TANDEM_HIDDEN=1 bash "$work/installed_use.sh" "$work" "$prefix"
fi

cd "$work"
pydir="$prefix/lib/python3/dist-packages"
export PATH="$prefix/bin:/usr/bin:/bin" HOME="$work/home"
unset TANDEM_BUILD TANDEM_RUN PYTHONDONTWRITEBYTECODE  # a user's python writes its byte code
if [ "$prefix" != /usr ]; then export PYTHONPATH="$pydir"; fi
mkdir -p "$HOME"
set -x
command -v tandem
env -u HOME tandem --version
tandem sim --out sim.lcm --duration 5 --nodes sim_world,imu,ultrasonic,wheel_odometry,ekf
tandem eval sim.lcm | tee eval.txt
# JPEG frames: the camera encodes and vision decodes them through the installed tandem_media.so
tandem sim --out jpeg.lcm --duration 2 --nodes sim_world,arm,arm_control,camera,vision --set camera.encoding=mjpeg
tandem info jpeg.lcm | tee jpeg.txt
tandem info sim.lcm | tee info.txt
tandem info live.lcm
/usr/bin/python3 "$prefix/share/tandem/examples/load_log.py" sim.lcm | tee example.txt
/usr/bin/python3 -c 'import tandem, tandem_lcmlog; print(tandem.__file__, tandem_lcmlog.__file__)'
/usr/bin/python3 -m tandem_lcmlog live.lcm
{ set +x; } 2>/dev/null
grep -Eq '^EKF_STATE +[0-9]+ +200' eval.txt || { echo "eval of the sim log has no EKF_STATE"; exit 1; }
grep -Eq '^EKF_STATE +ekf_state_t +1000 ' info.txt || { echo "info of the sim log has not 1000 EKF_STATE"; exit 1; }
grep -Eq '^MARKER_DETECTION +marker_detection_t +[1-9]' jpeg.txt || { echo "no MARKER_DETECTION from JPEG frames"; exit 1; }
grep -Eq '^EKF_STATE +1000 events' example.txt || { echo "the example did not load 1000 EKF_STATE"; exit 1; }
if tandem build 2>err.txt; then echo "tandem build ran in an installed tandem"; exit 1; fi
grep -q 'needs the source checkout' err.txt || { echo "tandem build: $(cat err.txt)"; exit 1; }
bash "$work/test_completion.sh" "$prefix/share/bash-completion/completions/tandem" tandem
if ! { cmake -S "$work/find_package" -B "$work/consumer" -DCMAKE_PREFIX_PATH="$prefix" &&
  cmake --build "$work/consumer"; } >consumer.log 2>&1; then
  cat consumer.log
  exit 1
fi
grep -E 'tandem [0-9.]+ from' consumer.log || { cat consumer.log; exit 1; }
"$work/consumer/consumer"
echo "installed tandem in $prefix: ok"

#!/usr/bin/env bash
# spy_screenshot.sh PNG — runs the simulated cell and `tandem spy` under Xvfb in a
# private network namespace and saves a screenshot of lcm-spy decoding the tandem channels.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
PNG="$(readlink -f "$1")"
if [ "${TANDEM_IN_NETNS:-0}" != 1 ]; then exec "$ROOT/tests/netns.sh" env TANDEM_IN_NETNS=1 "$0" "$@"; fi
BIN="${TANDEM_BUILD:-$ROOT/build}/bin" PROFILE="$ROOT/deploy/profiles/sim.yaml"
pids=()
cleanup() { kill "${pids[@]}" 2>/dev/null || true; wait 2>/dev/null || true; }
trap cleanup EXIT
Xvfb :77 -screen 0 1280x800x24 >/dev/null 2>&1 & pids+=($!)
for s in ekf wheel_odometry switcher vision arm_control arm imu ultrasonic camera sim_world; do "$BIN/tandem_$s" --config "$PROFILE" 2>/dev/null & pids+=($!); done
sleep 1
DISPLAY=:77 "$ROOT/tools/tandem" spy >/dev/null 2>&1 & pids+=($!)
sleep "${SPY_WAIT:-10}"
DISPLAY=:77 import -window root "$PNG"
echo "screenshot: $PNG"

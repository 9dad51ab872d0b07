#!/usr/bin/env bash
# record_regression_log.sh OUT [SECONDS] — records the paper's dynamic path from the live
# simulated sources with lcm-logger (inputs only: IMU, ULTRASONIC, GROUND_TRUTH, WHEEL_TICKS),
# in a private network namespace. The robot waits 2.5 s (the EKF calibrates in 2 s) so the
# whole path fits in under 3 MB. This is how logs/dynamic_live.lcm was made.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
OUT="$(readlink -f "$1")" SECS="${2:-45}"
BIN="${TANDEM_BUILD:-$ROOT/build}/bin" PROFILE="$ROOT/deploy/profiles/sim.yaml"
if [ "${TANDEM_IN_NETNS:-0}" != 1 ]; then exec "$ROOT/tests/netns.sh" env TANDEM_IN_NETNS=1 "$0" "$@"; fi
URL="$("$BIN/tandem_config" defaults bus_url)"
pids=()
lcm-logger -q -f --lcm-url="$URL" -c 'IMU|ULTRASONIC|GROUND_TRUTH|WHEEL_TICKS' "$OUT" & pids+=($!)
"$BIN/tandem_imu" --config "$PROFILE" & pids+=($!)
"$BIN/tandem_ultrasonic" --config "$PROFILE" & pids+=($!)
sleep 1
"$BIN/tandem_sim_world" --config "$PROFILE" --set sim_world.start_delay_s=2.5 & world=$!
sleep "$SECS"
kill -TERM "$world"; wait "$world" || true
sleep 0.5
kill -INT "${pids[@]}"; wait || true
ls -la "$OUT"

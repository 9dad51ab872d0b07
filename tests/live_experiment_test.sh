#!/usr/bin/env bash
# live_experiment_test.sh BUILD_DIR — `tandem experiment convergence --live` (two runs of 12 s and
# 16 s on the live bus under supervisord, inside tests/netns.sh): the report says it ran live, with
# its wall time; metrics.json has the EKF's figures; the logs were recorded by lcm-logger in real
# time (today's date, the services' STATUS, the logger's own log); no supervisord is left behind.
set -euo pipefail
export TANDEM_BUILD="${1:?build dir}"
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
T="$ROOT/tools/tandem"
out="$TANDEM_BUILD/test_out/live_experiment"
rm -rf "$out"
fail() { echo "FAIL: $*"; exit 1; }

start=$(date +%s)
"$T" experiment convergence --live --out "$out"
wall=$(($(date +%s) - start))
dir="$out/convergence"
echo "experiment convergence --live: $wall s of wall time"

[ -s "$dir/report.md" ] || fail "no report.md"
grep -q 'live bus, supervisord' "$dir/report.md" || fail "report.md does not say it ran on the live bus"
grep -Eq 'Wall time per run: convergence [0-9.]+ s; kidnap [0-9.]+ s;' "$dir/report.md" ||
  fail "report.md does not give the wall time per run"
grep -q 'not bit-deterministic' "$dir/report.md" || fail "report.md does not say live runs are not deterministic"
[ -s "$dir/convergence.png" ] && [ -s "$dir/kidnap.svg" ] || fail "plots missing"

# live, the wall time of each run, and the EKF's figures of both (eval's channels with their RMSE)
python3 - "$dir/metrics.json" <<'PY' || fail "metrics.json: not live, or without the EKF's figures"
import json, sys
m = json.load(open(sys.argv[1]))
assert m["mode"] == "live", m.get("mode")
for run in ("convergence", "kidnap"):
    assert m["live_wall_s"][run] > 0, run
    ekf = m["runs"][run]["channels"]["EKF_STATE"]
    assert ekf["count"] > 1000 and 0 < ekf["rmse"] < 0.05, (run, ekf)
    print(run, "live: EKF RMSE", ekf["rmse"], "m over", ekf["count"], "states, p95", ekf["p95"],
          "m; wall", m["live_wall_s"][run], "s")
print("convergence_s", m.get("convergence_s"), "kidnap_recovery_s", m.get("kidnap_recovery_s"))
PY

# recorded by lcm-logger on the bus: real time (today), every run's services on STATUS, the
# logger's own log beside the recording, and the effective profile with the run's overrides
for run in convergence kidnap; do
  info="$("$T" info "$dir/$run.lcm")"
  echo "$info"
  grep -q 'complete' <<<"$info" || fail "$run.lcm is not complete"
  grep -q "$(date -u +%Y-%m-%d)" <<<"$info" || fail "$run.lcm was not recorded today (simulated time?)"
  for ch in GROUND_TRUTH IMU ULTRASONIC WHEEL_ODOMETRY EKF_STATE STATUS; do
    grep -Eq "^ *$ch " <<<"$info" || fail "$run.lcm has no $ch"
  done
  grep -Eq '^ *(CAMERA_IMAGE|ROBOT_POSITION|ARM_STATE) ' <<<"$info" && fail "$run.lcm has services outside the backup nodes"
  [ -f "$dir/$run.logs/logger.log" ] && [ -f "$dir/$run.logs/ekf.log" ] || fail "no service logs for $run"
  [ ! -e "$dir/$run.logs/camera.log" ] || fail "camera started in $run"
  grep -q 'known: true' "$dir/$run.profile.yaml" || [ "$run" = kidnap ] || fail "$run.profile.yaml lacks the overrides"
done
grep -q 'time_s: 8' "$dir/kidnap.profile.yaml" || fail "kidnap.profile.yaml lacks the kidnap"
pgrep -f "supervisord -c $ROOT/deploy/supervisord.conf" >/dev/null && fail "a supervisord was left running"
echo "PASS: convergence --live in $wall s"

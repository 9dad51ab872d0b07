#!/usr/bin/env bash
# A service killed by a signal is restarted by supervisord and comes back to a sane state:
# a new process, its stored start-up calibration taken up (the robot is moving by then), STATUS OK. Runs inside tests/netns.sh.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
export TANDEM_BUILD="${1:?build dir}"
export TANDEM_RUN="$TANDEM_BUILD/test_out/supervisor_run" TANDEM_NETNS=0
TANDEM="$ROOT/tools/tandem"
rm -rf "$TANDEM_RUN"
trap '"$TANDEM" down >/dev/null 2>&1 || true' EXIT
"$TANDEM" up sim
sleep 6
pid_of() { supervisorctl -c "$ROOT/deploy/supervisord.conf" pid "tandem:$1"; }
export TANDEM_BIN="$TANDEM_BUILD/bin"
before="$(pid_of ekf)"
kill -SEGV "$before"
sleep 4
after="$(pid_of ekf)"
echo "ekf pid before $before, after $after"
[ "$after" != "$before" ] && [ "$after" != 0 ] || { echo "FAIL: ekf was not restarted"; exit 1; }
status="$("$TANDEM_BUILD/bin/tandem_status" --listen 2.5 --counters)"
echo "$status"
echo "$status" | grep -E '^ekf +OK .*running' >/dev/null || { echo "FAIL: ekf not OK after restart"; exit 1; }
echo "$status" | grep -E '^ +calibration_restored +1$' >/dev/null || { echo "FAIL: the restarted ekf did not take up its calibration"; exit 1; }
echo "PASS: ekf restarted, took up its stored calibration, running"

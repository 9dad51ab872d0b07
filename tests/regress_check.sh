#!/usr/bin/env bash
# regress_check.sh BUILD_DIR all|worsened|update — the regression net over logs/ (tandem regress).
#   all:      every log in logs/ within its tolerances, twice, with identical figures (replay is
#             deterministic)
#   worsened: the net catches a change: a deliberately worse EKF (process noise floor 0.01 -> 0.5
#             m/s^2) and a worse stop distance (arm_control.d_stop_m 0.35 -> 0.30) each fail the
#             check (exit 1), naming the metrics that moved
#   update:   --update rewrites the values of a copy and keeps its tolerances, header and comments;
#             a misspelt metric fails, and --update refuses it
set -uo pipefail
BIN="$1/bin" ROOT="$(cd "$(dirname "$0")/.." && pwd)"
R="$BIN/tandem_regress"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
figures() { sed 's/ ([0-9.]* s)//' "$1"; }  # the tables without their wall times

case "$2" in
  all)
    "$R" >"$work/a" 2>"$work/a.err"; rc=$?
    cat "$work/a" "$work/a.err"
    [ "$rc" -eq 0 ] || fail "regress over logs/: exit $rc"
    n="$(ls "$ROOT"/logs/*.lcm | wc -l)"
    grep -q "^regress: $n logs, " "$work/a" || fail "regress did not check all $n logs in logs/"
    "$R" >"$work/b" 2>&1
    diff <(figures "$work/a") <(figures "$work/b") >/dev/null || fail "two runs of regress differ: $(diff <(figures "$work/a") <(figures "$work/b") | head -5)"
    ;;
  worsened)
    "$R" "$ROOT/logs/dynamic_live.lcm" --set ekf.q_sigma_min=0.5 >"$work/w" 2>"$work/w.err"; rc=$?
    cat "$work/w" "$work/w.err"
    [ "$rc" -eq 1 ] || fail "a worse EKF noise floor: exit $rc (want 1)"
    grep -Eq '^  EKF_STATE\.rmse .* FAIL$' "$work/w" || fail "a worse EKF noise floor: EKF_STATE.rmse not FAIL"
    grep -q 'outside tolerance: .*dynamic_live: EKF_STATE.rmse' "$work/w.err" || fail "the failing metric is not named on stderr"
    "$R" "$ROOT/logs/interaction.lcm" --set arm_control.d_stop_m=0.30 >"$work/i" 2>"$work/i.err"; rc=$?
    cat "$work/i" "$work/i.err"
    [ "$rc" -eq 1 ] || fail "a worse stop distance: exit $rc (want 1)"
    grep -Eq '^  INTERACTION\.first_stop_d_rel .* FAIL$' "$work/i" || fail "a worse stop distance: first_stop_d_rel not FAIL"
    ;;
  update)
    cp "$ROOT/logs/convergence.lcm" "$ROOT/logs/convergence.expected" "$work/"
    # one value off: the check fails, --update puts the current figure back, nothing else changes
    awk '$1 == "EKF_STATE.rmse" { $2 = 0.5 } { print }' "$ROOT/logs/convergence.expected" >"$work/convergence.expected"
    "$R" "$work/convergence.lcm" >/dev/null 2>&1; rc=$?
    [ "$rc" -eq 1 ] || fail "a wrong expected value: exit $rc (want 1)"
    "$R" --update "$work/convergence.lcm" >"$work/u" 2>&1 || fail "regress --update: exit $?: $(cat "$work/u")"
    grep -q '1 values changed' "$work/u" || fail "--update did not report one changed value: $(cat "$work/u")"
    cmp -s "$work/convergence.expected" "$ROOT/logs/convergence.expected" ||
      fail "--update did not restore the file exactly: $(diff "$work/convergence.expected" "$ROOT/logs/convergence.expected")"
    "$R" "$work/convergence.lcm" >/dev/null 2>&1 || fail "after --update the check still fails"
    # a misspelt metric is a FAIL ("missing"), and --update refuses it rather than write a nan
    echo "EKF_STATE.rmsee 0 1" >>"$work/convergence.expected"
    cp "$work/convergence.expected" "$work/before"
    "$R" "$work/convergence.lcm" >"$work/m" 2>&1; rc=$?
    [ "$rc" -eq 1 ] && grep -Eq '^  EKF_STATE\.rmsee .* missing .* FAIL$' "$work/m" || fail "a misspelt metric: exit $rc: $(cat "$work/m")"
    "$R" --update "$work/convergence.lcm" >"$work/m" 2>&1; rc=$?
    [ "$rc" -eq 1 ] && grep -q 'no EKF_STATE.rmsee' "$work/m" || fail "--update of a misspelt metric: exit $rc: $(cat "$work/m")"
    cmp -s "$work/before" "$work/convergence.expected" || fail "--update of a misspelt metric changed the file"
    # a malformed line (a NaN tolerance would fail every run unexplained) is an error naming the line
    cp "$ROOT/logs/convergence.expected" "$work/convergence.expected"
    awk '$1 == "EKF_STATE.rmse" { $3 = "nan" } { print }' "$ROOT/logs/convergence.expected" >"$work/convergence.expected"
    "$R" "$work/convergence.lcm" >"$work/n" 2>&1; rc=$?
    [ "$rc" -eq 1 ] && grep -q "not 'CHANNEL.metric expected tolerance': EKF_STATE.rmse" "$work/n" ||
      fail "a NaN tolerance: exit $rc: $(cat "$work/n")"
    # a bad '# set:' line names the .expected it is in
    { echo "# set: ekf.nosuch=1"; cat "$ROOT/logs/convergence.expected"; } >"$work/convergence.expected"
    "$R" "$work/convergence.lcm" >"$work/s" 2>&1; rc=$?
    [ "$rc" -eq 2 ] && grep -q "convergence.expected (its '# set:' lines)" "$work/s" ||
      fail "a bad '# set:' line: exit $rc: $(cat "$work/s")"
    ;;
  *) echo "regress_check.sh: unknown mode '$2'" >&2; exit 2 ;;
esac
if [ "$failures" -gt 0 ]; then echo "$failures regression-net check(s) failed"; exit 1; fi
echo "regress $2: ok"

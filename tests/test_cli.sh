#!/usr/bin/env bash
# test_cli.sh BUILD_DIR — every tandem subcommand the way a person runs it: --help prints help
# and starts nothing, a missing argument, a bad flag or a bad value is one line on stderr with
# exit code 2, never a raw shell or library message; outputs never overwrite inputs; an empty or
# failed result is never a zero-error success.
set -uo pipefail
export TANDEM_BUILD="$1"
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
T="$ROOT/tools/tandem"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

# run ARGS...: sets rc, out, err
run() {
  out="$(cd "$work" && "$T" "$@" 2>"$work/stderr" </dev/null)"; rc=$?
  err="$(cat "$work/stderr")"
}
raw_message() {  # a shell error, an uncaught exception or CLI11's own wording
  grep -Eq 'line [0-9]+:|terminate called|Run with --help|At Most|not in range|parameter null or not set' <<<"$1$2"
}
expect_help() {
  run "$@"
  [ "$rc" -eq 0 ] || fail "tandem $* -> exit $rc (want 0): $err"
  [ -n "$out" ] || fail "tandem $* printed no help"
  raw_message "$out" "$err" && fail "tandem $* printed a raw message: $out $err"
  return 0
}
expect_usage_error() {  # one line on stderr, exit 2
  run "$@"
  [ "$rc" -eq 2 ] || fail "tandem $* -> exit $rc (want 2): $err"
  [ "$(wc -l <<<"$err")" -eq 1 ] && [ -n "$err" ] || fail "tandem $* -> not one line on stderr: $err"
  grep -q '^tandem' <<<"$err" || fail "tandem $* -> message does not name the tool: $err"
  raw_message "$out" "$err" && fail "tandem $* printed a raw message: $err"
  return 0
}
expect_failure() {  # a clear error, exit 1
  run "$@"
  [ "$rc" -eq 1 ] || fail "tandem $* -> exit $rc (want 1): $out $err"
  [ -n "$err" ] || fail "tandem $* -> failed silently"
  raw_message "$out" "$err" && fail "tandem $* printed a raw message: $err"
  return 0
}

# --help everywhere, and it starts nothing (demo, up, test would run for minutes)
for c in demo test setup build up down status record spy replay eval info export sim plot detect calibrate interaction \
  bench-ekf bench-bus config experiment regress marvelmind-decode; do
  expect_help "$c" --help
done
expect_help help
expect_help help replay
grep -q -- "--nodes" <<<"$out" || fail "help replay did not print replay's help: $out"
expect_help config describe --help
expect_help config show --help
expect_help --version
grep -q '^tandem [0-9]' <<<"$out" || fail "--version: $out"
# in a checkout, the revision the binaries were built from (a commit since the last build shows
# the older one until the next build)
if git -C "$ROOT" rev-parse HEAD >/dev/null 2>&1; then
  grep -Eq '^tandem [0-9.]+\+g[0-9a-f]{7}' <<<"$out" || fail "--version does not name a git revision: $out"
fi

# missing arguments, bad flags, bad values
for c in record replay eval info export plot detect calibrate interaction config marvelmind-decode; do expect_usage_error "$c"; done
for c in record replay eval info export sim plot detect calibrate interaction bench-ekf config regress marvelmind-decode; do
  expect_usage_error "$c" --frobnicate
done
expect_usage_error info "$ROOT/logs/dynamic_live.lcm" --gap abc
expect_usage_error info "$ROOT/logs/dynamic_live.lcm" --gap 0
expect_usage_error export "$ROOT/logs/dynamic_live.lcm" --channel EKF_STATE --format xml
expect_usage_error export "$ROOT/logs/dynamic_live.lcm"
expect_usage_error info /no/such/log.lcm
expect_usage_error sim --duration abc --out "$work/x.lcm"
expect_usage_error sim --duration -1 --out "$work/x.lcm"
expect_usage_error detect --size -1 "$ROOT/README.md"
photo="$ROOT/tests/data/aruco/tag_01_d7_14cm.png" ost="$ROOT/tests/data/aruco/ost.yaml"
expect_usage_error detect --refine edges "$photo"
expect_usage_error detect --size 0.14 "$photo"
expect_usage_error calibrate --square -1 --images "$work" --out "$work/c.yaml"
expect_usage_error calibrate --squares-x 1 --images "$work" --out "$work/c.yaml"
expect_usage_error calibrate --square 0.04 --marker 0.05 --images "$work" --out "$work/c.yaml"
expect_usage_error calibrate --frames 2 --camera /dev/null --out "$work/c.yaml"
expect_usage_error bench-ekf --count 0
# config: no profile, an unknown section or profile, a bad value in --set
expect_usage_error config show
expect_usage_error config describe --frobnicate
expect_usage_error config describe nosuchsection
expect_usage_error config show nosuchprofile
expect_usage_error config show sim --set ekf.r_sigma=abc
expect_usage_error config show sim --set ekf.r_sigma=\"0.007\"
expect_usage_error config show sim --set ekf.no_such_key=1
run config describe ekf
[ "$rc" -eq 0 ] && grep -q '^| `gate.chi2_threshold` | number |' <<<"$out" || fail "config describe ekf: exit $rc: $err"
run config show sim --set ekf.r_sigma=0.008
[ "$rc" -eq 0 ] && grep -q '^  r_sigma: 0.008' <<<"$out" || fail "config show sim --set: exit $rc: $err"
expect_usage_error eval "$ROOT/logs/dynamic_live.lcm" --from 30 --to 10
run frobnicate
[ "$rc" -eq 2 ] && grep -q "unknown command 'frobnicate'" <<<"$err" || fail "unknown command: exit $rc, $err"

# detect: a calibration made for another image size is refused, not used for a wrong pose; the
# pose says its frame and gives the quaternion in both orders
convert "$photo" -resize 50% "$work/half.png"
expect_failure detect --dict DICT_5X5_1000 --size 0.14 --calib "$ost" "$work/half.png"
grep -q "but the calibration" <<<"$err" || fail "detect with another size's calibration: $err"
run detect --dict DICT_5X5_1000 --size 0.14 --calib "$ost" "$photo"
[ "$rc" -eq 0 ] && grep -q '"orientation_xyzw"' <<<"$out" && grep -q '"frame": "marker in camera' <<<"$out" ||
  fail "detect pose: exit $rc, $out"

# report: any log; a non-log is a usage error naming the file, a truncated log is reported with its damage
expect_help report --help
expect_usage_error report
expect_usage_error report "$ROOT/README.md" --out "$work/rep_readme"
head -c 300000 "$ROOT/logs/dynamic_live.lcm" >"$work/cut.lcm"
run report "$work/cut.lcm" --out "$work/rep_cut"
[ "$rc" -eq 0 ] && grep -q "DAMAGED" "$work/rep_cut/report.md" && [ -s "$work/rep_cut/errors.png" ] ||
  fail "report of a truncated log: exit $rc, $err"
expect_failure report "$work/cut.lcm" --out "$work/rep_cut"

# experiments: help, usage errors, a report that is never written over
expect_help experiment --help
grep -q -- "--live" <<<"$out" || fail "experiment --help does not list --live: $out"
expect_usage_error live-run
expect_usage_error live-run sim sim_world,imu soon "$work/live.lcm"
expect_usage_error experiment
expect_usage_error experiment frobnicate --out "$work/exp"
expect_usage_error experiment convergence --seed 0 --out "$work/exp"
run experiment convergence --out "$work/exp"
[ "$rc" -eq 0 ] && [ -s "$work/exp/convergence/report.md" ] && [ -s "$work/exp/convergence/convergence.png" ] ||
  fail "experiment convergence: exit $rc, $err"
expect_failure experiment convergence --out "$work/exp"

# regress: no arguments checks every log in logs/ (ctest regress_*); a missing log or a bad key is
# a usage error, --update only with the logs' own settings, a log without .expected a failure
expect_usage_error regress /no/such/log.lcm
expect_usage_error regress "$ROOT/logs/static.lcm" --set ekf.no_such_key=1
expect_usage_error regress --update --set ekf.q_sigma_min=0.5
cp "$ROOT/logs/static.lcm" "$work/lonely.lcm"
expect_failure regress "$work/lonely.lcm"
grep -q "lonely.expected" <<<"$err" || fail "regress of a log without .expected does not name the file: $err"
run regress "$ROOT/logs/static.lcm"
[ "$rc" -eq 0 ] && grep -Eq '^  EKF_STATE\.rmse .* ok$' <<<"$out" || fail "regress logs/static.lcm: exit $rc: $out $err"

# outputs never overwrite inputs; empty or failed results are errors
cp "$ROOT/logs/dynamic_live.lcm" "$work/in.lcm"
expect_failure replay --in "$work/in.lcm" --out "$work/in.lcm"
cmp -s "$work/in.lcm" "$ROOT/logs/dynamic_live.lcm" || fail "replay --out = --in changed the input"
expect_failure replay --in "$ROOT/README.md" --out "$work/r.lcm"
expect_failure eval "$ROOT/README.md"
expect_failure eval "$work/in.lcm" --from 100
expect_failure plot "$work/in.lcm" "$work/no/such/folder/x.png"
[ -z "$out" ] || fail "plot into a missing folder wrote to the terminal"
expect_failure plot "$ROOT/README.md" "$work/readme.png"
[ ! -e "$work/readme.png" ] || fail "plot of a non-log left a picture"
touch "$work/taken.lcm"
run record "$work/taken.lcm" 1
[ "$rc" -eq 2 ] && [ ! -s "$work/taken.lcm" ] || fail "record over an existing file: exit $rc"
# progress line: nothing when stderr is not a terminal; on a terminal (TANDEM_PROGRESS_AFTER=0
# instead of ~2 s, as the log replays in milliseconds) events, simulated seconds, rate and ETA
run replay --in "$work/in.lcm" --out "$work/p.lcm"
[ "$rc" -eq 0 ] && ! grep -q 'events,' <<<"$err" && ! grep -q $'\r' "$work/stderr" || fail "replay wrote progress to a non-terminal: $err"
tty_err="$(cd "$work" && TANDEM_PROGRESS_AFTER=0 script -qec "$T replay --in in.lcm --out p2.lcm -q" /dev/null </dev/null)"
grep -q 'tandem replay: [0-9]* events, [0-9.]* s simulated, .*real time.*ETA' <<<"$tty_err" ||
  fail "no progress line on a terminal: $tty_err"

# a node with nothing to work on is said, also with -q: vision over a log without camera frames
run replay --in "$work/in.lcm" --out "$work/v.lcm" --nodes vision,ekf -q
[ "$rc" -eq 0 ] && grep -q 'warning: node vision got no input: .* CAMERA_IMAGE' <<<"$err" ||
  fail "replay --nodes vision on a log without CAMERA_IMAGE: exit $rc, no warning: $err"
grep -q 'node ekf' <<<"$err" && fail "replay warned about ekf, which had input: $err"

# info: a good log, a truncated one, a non-log file (exit 2, the file named)
run info "$work/p.lcm"  # the replay output: inputs, EKF_STATE, WHEEL_ODOMETRY, STATUS
[ "$rc" -eq 0 ] && grep -q '^state: *complete' <<<"$out" && grep -q 'EKF_STATE *ekf_state_t' <<<"$out" ||
  fail "info on a good log: exit $rc: $out $err"
head -c 300000 "$work/in.lcm" >"$work/cut.lcm"
run info "$work/cut.lcm"
[ "$rc" -eq 0 ] && grep -q 'DAMAGED.*truncated' <<<"$out" && grep -q 'damaged: bytes [0-9]*-299999 .*end of the file' <<<"$out" ||
  fail "info on a truncated log: exit $rc: $out $err"
expect_usage_error info "$ROOT/README.md"
grep -q "README.md" <<<"$err" || fail "info on a non-log does not name the file: $err"
: >"$work/empty.lcm"
expect_failure info "$work/empty.lcm"
# export: never over the input, every row, no CSV left by a failure
expect_failure export "$work/in.lcm" --channel EKF_STATE --out "$work/in.lcm"
cmp -s "$work/in.lcm" "$ROOT/logs/dynamic_live.lcm" || fail "export --out = input changed the input"
run export "$work/p.lcm" --channel EKF_STATE --out "$work/ekf.csv"
ekf_count="$(awk '$1 == "EKF_STATE" { print $3 }' <<<"$("$T" info "$work/p.lcm")")"
[ "$rc" -eq 0 ] && [ -n "$ekf_count" ] && head -1 "$work/ekf.csv" | grep -q '^log_timestamp,utime,status,state\[0\],' &&
  [ "$(($(wc -l <"$work/ekf.csv") - 1))" = "$ekf_count" ] || fail "export EKF_STATE: exit $rc, $ekf_count rows expected: $err"
expect_failure export "$work/in.lcm" --channel NO_SUCH --out "$work/none.csv"
[ ! -e "$work/none.csv" ] && [ ! -e "$work/none.csv.partial" ] || fail "a failed export left a file"
run export "$work/p.lcm" --channel STATUS
[ "$rc" -eq 0 ] && grep -q '^log_timestamp,utime,service,state,message,.*,counter_names=counter_values$' <<<"$out" ||
  fail "export STATUS: exit $rc: $(head -2 <<<"$out") $err"

# sim takes another profile (the launcher's default --config is not added twice)
cp "$ROOT/deploy/profiles/sim.yaml" "$work/other.yaml"
run sim --config "$work/other.yaml" --out "$work/s.lcm" --duration 0.5 --nodes sim_world,imu
[ "$rc" -eq 0 ] && [ -s "$work/s.lcm" ] || fail "sim --config F: exit $rc: $err"
run sim --config="$work/other.yaml" --out "$work/s2.lcm" --duration 0.5 --nodes sim_world,imu
[ "$rc" -eq 0 ] && [ -s "$work/s2.lcm" ] || fail "sim --config=F: exit $rc: $err"
# sim --exclude: the channel is still published (the nodes get it) but left out of the log
run sim --config "$work/other.yaml" --out "$work/s3.lcm" --duration 0.5 --nodes sim_world,imu --exclude IMU
[ "$rc" -eq 0 ] && grep -q 'of excluded channels left out' <<<"$out" || fail "sim --exclude: exit $rc: $out $err"
[ "$(stat -c %s "$work/s3.lcm")" -lt "$(stat -c %s "$work/s.lcm")" ] || fail "sim --exclude IMU: the log is not smaller"

# marvelmind-decode: the issue's 0x0011 test vector as a file, and from stdin between noise and a
# copy with a bad CRC (both good ones decoded, the drops counted); no position is a failure
vector='\xff\x47\x11\x00\x16\xe8\x03\x00\x00\xd2\x04\x00\x00\xc9\xfd\xff\xff\x64\x00\x00\x00\x02\x07\x00\x00\x00\x00\x3e\xc4'
bad_crc='\xff\x47\x11\x00\x16\xe8\x03\x00\x00\xd2\x04\x00\x00\xc9\xfd\xff\xff\x64\x00\x00\x00\x02\x07\x00\x00\x00\x00\x3e\xc5'
fix='{"utime_device": 1000000, "x": 1.234, "y": -0.567, "z": 0.100, "address": 7, "code": 17}'
printf "$vector" >"$work/hedgehog.bin"
run marvelmind-decode "$work/hedgehog.bin"
[ "$rc" -eq 0 ] && [ "$out" = "$fix" ] && grep -q '1 positions, .*dropped: garbage_bytes 0 bad_crc 0 ' <<<"$err" ||
  fail "marvelmind-decode of the test vector: exit $rc: $out $err"
out="$(printf "\x00\x13$vector$bad_crc$vector\xff\x47" | "$T" marvelmind-decode - 2>"$work/stderr")"; rc=$?
err="$(cat "$work/stderr")"
[ "$rc" -eq 0 ] && [ "$out" = "$fix"$'\n'"$fix" ] && grep -q 'garbage_bytes 33 bad_crc 1 .* truncated 1$' <<<"$err" ||
  fail "marvelmind-decode - of a noisy stream: exit $rc: $out $err"
expect_failure marvelmind-decode "$ROOT/README.md"
grep -q "no position decoded" <<<"$err" || fail "marvelmind-decode of a text file: $err"
expect_usage_error marvelmind-decode "$work"  # a folder is no byte stream
expect_usage_error marvelmind-decode /no/such/dump.bin

# the services: --help, a missing --config, a bad --lcm-url: exit 0, 2, 2 (no restart loop)
for s in sim_world imu ultrasonic wheel_odometry ekf camera vision switcher arm arm_control; do
  b="$TANDEM_BUILD/bin/tandem_$s"
  "$b" --help >/dev/null 2>&1 || fail "tandem_$s --help: exit $?"
  "$b" >/dev/null 2>&1; rc=$?; [ "$rc" -eq 2 ] || fail "tandem_$s without --config: exit $rc"
  "$b" --config "$ROOT/deploy/profiles/sim.yaml" --lcm-url bogus >/dev/null 2>&1; rc=$?
  [ "$rc" -eq 2 ] || fail "tandem_$s --lcm-url bogus: exit $rc"
done

if [ "$failures" -gt 0 ]; then echo "$failures CLI check(s) failed"; exit 1; fi
echo "CLI: every subcommand's help, usage errors, bad values and data-safety checks hold"

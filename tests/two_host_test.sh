#!/usr/bin/env bash
# two_host_test.sh BUILD_DIR — the two-host cell on a LAN of its own: two network namespaces joined
# by a veth pair, multicast routed over it, LCM with ttl=1. The "robot PC" (this script's own
# namespace) runs the sensors — sim_world, imu, ultrasonic, wheel_odometry — and the "arm PC" (a
# namespace of its own, the veth's other end moved into it) runs ekf, switcher, camera (on the arm,
# as the real eye-in-hand camera is plugged into the arm PC), vision, arm and arm_control. Each host
# is `tandem up PROFILE` with its TANDEM_NODES and its own supervisord and lcm-logger.
#
# Checked: the whole chain across the link (IMU, ULTRASONIC and GROUND_TRUTH reach the arm PC;
# EKF_STATE per IMU sample there; ROBOT_POSITION from VISION and the EKF; ARM_COMMAND at its rate;
# MOBILE_COMMAND and INTERACTION back on the robot PC). Then the link is cut (the robot PC's end set
# down: the arm PC's end loses its carrier as with a pulled cable and its own bus runs on) and the
# arm PC must go to its fail-safe within arm_control.position_timeout_s: INTERACTION FAILSAFE,
# MOBILE_COMMAND stop, ARM_COMMAND holding and ARM_STATE at rest. Then the link comes back and the
# cell resumes. Counts are compared with what arrived, never with what was sent (UDP may drop).
#
# Without root it runs in a user namespace of its own (unshare -rn), as tests/netns.sh.
set -euo pipefail
BUILD="$(cd "${1:?build dir}" && pwd)"
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
T="$ROOT/tools/tandem"
if [ "${TANDEM_TWO_HOST_NS:-0}" != 1 ]; then
  user=()
  [ "$(id -u)" -eq 0 ] || user=(-r)
  exec unshare "${user[@]}" -n env TANDEM_TWO_HOST_NS=1 "$0" "$BUILD"
fi
export TANDEM_BUILD="$BUILD"
RUN_S="${TANDEM_TWO_HOST_RUN_S:-13}"  # cell time before the cut (the robot stands 4 s, then drives)
CUT_S=3                               # link down
BACK_S=6                              # link up again
out="${TANDEM_TEST_OUT:-$BUILD/test_out}/two_host"
rm -rf "$out" && mkdir -p "$out"
fail() { echo "FAIL: $*"; exit 1; }
now_us() { date +%s%6N; }

# the sim profile on a LAN: ttl=1 (ttl=0 never leaves a host)
profile="$out/two_host.yaml"
sed 's|^\(  lcm_url: "udpm://239.255.76.67:7667?\)ttl=0|\1ttl=1|' "$ROOT/deploy/profiles/sim.yaml" >"$profile"
grep -q 'ttl=1&' "$profile" || fail "could not set ttl=1 in $profile"

# the arm PC: a network namespace held by a sleeping process, the veth's other end moved into it
ip link set lo up
unshare -n sleep 600 &
holder=$!
arm() { nsenter --net="/proc/$holder/ns/net" -- "$@"; }
runs="$(mktemp -d "${TMPDIR:-/tmp}/tandem-2h.XXXXXX")"  # supervisord's socket path stays short
cleanup() {
  local h pid
  for h in arm robot; do
    pid="$(cat "$runs/$h/supervisord.pid" 2>/dev/null || true)"
    TANDEM_RUN="$runs/$h" "$T" down >/dev/null 2>&1 || true
    if [ -n "$pid" ]; then
      for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    fi
    cp -r "$runs/$h/logs" "$out/$h.logs" 2>/dev/null || true
  done
  kill "$holder" 2>/dev/null || true
  rm -rf "$runs"
}
trap cleanup EXIT
for _ in $(seq 50); do [ "$(readlink /proc/$holder/ns/net)" != "$(readlink /proc/self/ns/net)" ] && break; sleep 0.02; done
ip link add tr0 type veth peer name ta0
ip link set ta0 netns "$holder"
ip addr add 10.77.0.1/24 dev tr0
ip link set tr0 up multicast on
ip route add 224.0.0.0/4 dev tr0
arm ip link set lo up
arm ip addr add 10.77.0.2/24 dev ta0
arm ip link set ta0 up multicast on
arm ip route add 224.0.0.0/4 dev ta0
echo "robot PC: $(ip -br addr show tr0 | tr -s ' ')"
echo "arm PC:   $(arm ip -br addr show ta0 | tr -s ' ')"

# the arm PC first, so that its subscribers are there when the robot's sensors start
arm env TANDEM_RUN="$runs/arm" TANDEM_LOG_FILE="$out/arm.lcm" \
  TANDEM_NODES=ekf,switcher,camera,vision,arm,arm_control "$T" up "$profile"
TANDEM_RUN="$runs/robot" TANDEM_LOG_FILE="$out/robot.lcm" \
  TANDEM_NODES=sim_world,imu,ultrasonic,wheel_odometry "$T" up "$profile"
sleep 1.5  # sim_world's program waits 1.5 s before it starts
sleep "$RUN_S"
# the robot PC's services as the arm PC sees them, across the link
arm "$BUILD/bin/tandem_status" --lcm-url "$(sed -n 's/^  lcm_url: "\(.*\)".*/\1/p' "$profile")" --listen 1.2 |
  tee "$out/status_before_cut.txt" | sed 's/^/  arm PC sees: /'

t_cut="$(now_us)"
ip link set tr0 down
echo "link cut at $t_cut us"
sleep "$CUT_S"
t_up="$(now_us)"
ip link set tr0 up
ip route add 224.0.0.0/4 dev tr0
t_back="$(now_us)"
echo "link back at $t_back us"
sleep "$BACK_S"
cleanup
trap - EXIT

for h in arm robot; do
  grep -E 'exited: .*\(exit status [^0]|not expected' "$out/$h.logs/supervisord.log" &&
    fail "a service of the $h PC failed (see $out/$h.logs)"
  "$BUILD/bin/tandem_info" "$out/$h.lcm" >"$out/$h.info.txt"
done

PYTHONPATH="$BUILD/lcmtypes/python:$ROOT/python" python3 - "$out" "$t_cut" "$t_up" "$t_back" "$profile" <<'PY' || fail "two-host checks"
import sys, re
import tandem, tandem_lcmlog as L

out, profile = sys.argv[1], sys.argv[5]
t_cut, t_up, t_back = (int(a) for a in sys.argv[2:5])  # link down; link up, route back
text = open(profile).read()
timeout_s = float(re.search(r"^  position_timeout_s: *([0-9.]+)", text, re.M).group(1))
types = {"IMU": tandem.imu_t, "EKF_STATE": tandem.ekf_state_t, "ROBOT_POSITION": tandem.robot_position_t,
         "ARM_STATE": tandem.arm_state_t, "ARM_COMMAND": tandem.arm_command_t, "INTERACTION": tandem.interaction_t,
         "MOBILE_COMMAND": tandem.mobile_command_t, "STATUS": tandem.status_t, "ULTRASONIC": tandem.position_fix_t,
         "GROUND_TRUTH": tandem.pose_t}

def load(path):
    ev = {}
    with L.LogReader(path) as log:
        for e in log:
            if e.channel in types:
                ev.setdefault(e.channel, []).append((e.timestamp, L.decode(e, types[e.channel])))
        assert log.stats.complete, (path, log.stats)
    return ev

def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        check.failed = True
check.failed = False

arm, robot = load(out + "/arm.lcm"), load(out + "/robot.lcm")
def between(ev, ch, a, b):
    return [(t, m) for t, m in ev.get(ch, []) if a <= t < b]

# before the cut: from the first GROUND_TRUTH that reached the arm PC up to the cut
t0 = arm["GROUND_TRUTH"][0][0]
span = (t_cut - t0) / 1e6
imu = between(arm, "IMU", t0, t_cut)
ekf = between(arm, "EKF_STATE", t0, t_cut)
print(f"arm PC, {span:.1f} s before the cut: IMU {len(imu)}, EKF_STATE {len(ekf)}")
check(len(imu) > 150 * span, f"IMU crosses the link at {len(imu) / span:.1f} Hz (of 200)")
check(abs(len(ekf) - len(imu)) <= max(3, 0.01 * len(imu)), f"EKF_STATE {len(ekf)} per IMU sample {len(imu)}")
check(any(m.status == tandem.ekf_state_t.RUNNING for _, m in ekf), "the EKF runs on the arm PC")
us = between(arm, "ULTRASONIC", t0, t_cut)
check(len(us) > 2.5 * span, f"ULTRASONIC crosses the link at {len(us) / span:.2f} Hz (of 3.65)")
rp = between(arm, "ROBOT_POSITION", t0, t_cut)
src = {s: sum(1 for _, m in rp if m.source == s) for s in (0, 1, 2)}
print(f"ROBOT_POSITION {len(rp)}: NONE {src[0]}, VISION {src[1]}, EKF {src[2]}")
check(src[1] > 0.5 * len(rp), "ROBOT_POSITION mostly from VISION (the camera renders GROUND_TRUTH from the robot PC)")
late = [m for t, m in rp if t > t_cut - 3e6]
check(late and all(m.source != 0 for m in late), "ROBOT_POSITION usable through the last 3 s before the cut")
cmd = between(arm, "ARM_COMMAND", t0, t_cut)
check(len(cmd) > 100 * span, f"ARM_COMMAND at {len(cmd) / span:.1f} Hz (of 125)")
modes = [m.mode for _, m in between(arm, "INTERACTION", t0, t_cut)]
check(tandem.interaction_t.APPROACH in modes, "arm_control follows the robot (APPROACH) before the cut")
# the other way: the arm PC's outputs on the robot PC
rmc = between(robot, "MOBILE_COMMAND", t0, t_cut)
check(len(rmc) > 5 * span, f"MOBILE_COMMAND reaches the robot PC ({len(rmc)})")
check(len(between(robot, "INTERACTION", t0, t_cut)) > 5 * span, "INTERACTION reaches the robot PC")
seen = {m.service for _, m in arm.get("STATUS", [])}
check({"sim_world", "imu", "ultrasonic", "wheel_odometry"} <= seen, f"the robot PC's STATUS on the arm PC: {sorted(seen)}")
seen = {m.service for _, m in robot.get("STATUS", [])}
check({"ekf", "switcher", "arm", "arm_control", "camera", "vision"} <= seen, f"the arm PC's STATUS on the robot PC")

# the cut: nothing from the robot PC, and the fail-safe within the timeout
after_imu = between(arm, "IMU", t_cut + 50000, t_up)
check(not after_imu, f"no IMU on the arm PC while the link is down ({len(after_imu)})")
last_in = max(t for t, _ in between(arm, "IMU", t0, t_cut + 50000))
last_rp = max((t for t, m in between(arm, "ROBOT_POSITION", t0, t_up) if m.source != 0), default=0)
fs = [(t, m) for t, m in between(arm, "INTERACTION", t_cut, t_up) if m.mode == tandem.interaction_t.FAILSAFE]
check(bool(fs), "INTERACTION FAILSAFE after the cut")
if fs:
    t_fs, m_fs = fs[0]
    lat, from_last = (t_fs - t_cut) / 1e6, (t_fs - last_in) / 1e6
    print(f"FAILSAFE '{m_fs.reason}' {lat:.3f} s after the cut, {from_last:.3f} s after the last IMU on the arm PC, "
          f"{(t_fs - last_rp) / 1e6:.3f} s after the last usable ROBOT_POSITION")
    check(lat <= timeout_s + 0.1, f"FAILSAFE within position_timeout_s {timeout_s} s (+0.1 s of scheduling)")
    rest = between(arm, "INTERACTION", t_fs, t_up)
    check(all(m.mode == tandem.interaction_t.FAILSAFE for _, m in rest), "FAILSAFE holds until the link is back")
    mc = between(arm, "MOBILE_COMMAND", t_fs, t_up)
    check(mc and all(m.stop for _, m in mc), f"MOBILE_COMMAND stop=true on the arm PC ({len(mc)})")
    sw = [m for t, m in between(arm, "ROBOT_POSITION", t_fs, t_up)]
    check(sw and all(m.source == 0 for m in sw), f"ROBOT_POSITION source NONE (switcher heartbeat, {len(sw)})")
    # the arm: commanded to hold, at rest within a second (its joint acceleration limit)
    st = between(arm, "ARM_STATE", t_fs + 1e6, t_up)
    qd = max((abs(v) for _, m in st for v in m.joint_velocity), default=None)
    check(st and qd < 1e-3, f"ARM_STATE at rest from 1 s after the FAILSAFE: max |qd| {qd} rad/s ({len(st)} states)")
    ac = between(arm, "ARM_COMMAND", t_fs + 1e6, t_up)
    spread = max((abs(a - b) for (_, m) in ac for a, b in zip(m.joint_position, ac[0][1].joint_position)), default=None)
    check(ac and spread < 1e-9, f"ARM_COMMAND holds one joint position ({len(ac)} commands, spread {spread})")
    print(f"measured: link cut -> FAILSAFE {lat * 1000:.0f} ms (last IMU -> FAILSAFE {from_last * 1000:.0f} ms)")

# the robot PC heard no stop while the link was down: where the robot went meanwhile (reported)
gt_a = between(arm, "GROUND_TRUTH", t0, t_cut + 50000)[-1][1]
gt_b = between(arm, "GROUND_TRUTH", t_back, t_back + 10e6)
if gt_b:
    d = sum((a - b) ** 2 for a, b in zip(gt_a.position[:2], gt_b[0][1].position[:2])) ** 0.5
    print(f"the robot drove on {d:.3f} m in the {(gt_b[0][1].utime - gt_a.utime) / 1e6:.2f} s without the link "
          "(sim_world keeps the last MOBILE_COMMAND it heard)")

# the link back: the cell resumes
back = [(t, m) for t, m in between(arm, "ROBOT_POSITION", t_back, t_back + 10e6) if m.source != 0]
check(bool(back), "ROBOT_POSITION usable again after the link is back")
if back:
    print(f"link back -> first usable ROBOT_POSITION {(back[0][0] - t_back) / 1e6:.2f} s")
resumed = [t for t, m in between(arm, "INTERACTION", t_back, t_back + 10e6) if m.mode != tandem.interaction_t.FAILSAFE]
check(bool(resumed), "arm_control leaves FAILSAFE after the link is back")
if resumed:
    print(f"link back -> out of FAILSAFE {(resumed[0] - t_back) / 1e6:.2f} s")
sys.exit(1 if check.failed else 0)
PY
echo "PASS: two hosts over a veth pair (logs in $out)"

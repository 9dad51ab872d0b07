#!/usr/bin/env bash
# hardware_profile_check.sh BUILD_DIR — deploy/profiles/hardware.yaml loads for every service that
# the two hosts' systemd targets start (deploy/systemd/tandem-{arm,robot}-pc.target), each host's
# list as its own check, as `tandem up` checks a profile; it is on the LAN (ttl=1) with the real
# camera; `tandem config show hardware` prints it with the defaults filled in.
set -euo pipefail
BUILD="$(cd "${1:?build dir}" && pwd)"
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
profile="$ROOT/deploy/profiles/hardware.yaml"
fail() { echo "FAIL: $*"; exit 1; }

nodes_of() {  # the tandem@NODE.service instances a target wants, comma-separated
  sed -n 's/^Wants=//p' "$ROOT/deploy/systemd/$1" | tr ' ' '\n' | sed -n 's/^tandem@\(.*\)\.service$/\1/p' | paste -sd,
}
arm="$(nodes_of tandem-arm-pc.target)"
robot="$(nodes_of tandem-robot-pc.target)"
[ "$arm" = ekf,switcher,camera,vision,arm,arm_control ] || fail "tandem-arm-pc.target starts '$arm'"
[ "$robot" = ultrasonic ] || fail "tandem-robot-pc.target starts '$robot'"
for nodes in "$arm" "$robot" wheel_odometry; do
  "$BUILD/bin/tandem_check_config" --config "$profile" --nodes "$nodes" || fail "hardware.yaml does not load for $nodes"
  echo "ok   hardware.yaml loads for $nodes"
done
# nothing of the simulated world in it
grep -q '^sim_world:' "$profile" && fail "hardware.yaml has a sim_world section"

shown="$(TANDEM_BUILD="$BUILD" "$ROOT/tools/tandem" config show hardware)"
grep -Eq '^  lcm_url: "?udpm://[0-9.:]+[?]ttl=1&' <<<"$shown" || fail "the bus is not on the LAN (ttl=1)"
grep -A3 '^camera:' <<<"$shown" | grep -q 'source: device' || fail "the camera is not the real one (source: device)"
echo "ok   tandem config show hardware: ttl=1, camera source device"

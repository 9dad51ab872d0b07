#!/usr/bin/env bash
# bench_bus_latency.sh BUILD_DIR [tandem_bus_latency options…] — the live-bus latency benchmark
# (switcher vs a do-nothing relay, camera frames on the bus) in a private network namespace,
# multicast on loopback only, so nothing leaves the machine. Examples:
#   tools/bench_bus_latency.sh build-bench --switcher build/bin/tandem_switcher
#   tools/bench_bus_latency.sh build-bench --switcher build/bin/tandem_switcher --paired
#   tools/bench_bus_latency.sh build-bench --stand-in     # noise floor: the relay in both roles
# --chain: IMU -> tandem_ekf -> tandem_switcher -> tandem_arm_control -> ARM_COMMAND beside three
# relays (the third on arm_control's 125 Hz timer); the services from BUILD_DIR/bin unless
# --ekf/--switcher/--arm-control say otherwise:
#   tools/bench_bus_latency.sh build-chain --chain [--paired] [--rounds 5]
#   tools/bench_bus_latency.sh build-chain --chain --stand-in   # noise floor: relays in both lanes
# TANDEM_BENCH_PIN=H:T (default 0:1 on 2+ CPUs, empty: off) pins the harness and the processes
# under test: unpinned, where the scheduler puts them moves the p50 by ±30 % between rounds.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
if [ $# -lt 1 ] || [ ! -d "$1" ]; then
  echo "usage: $0 BUILD_DIR [tandem_bus_latency options…]   (--chain: IMU -> ARM_COMMAND through ekf, switcher, arm_control)" >&2
  exit 2
fi
build="$(cd "$1" && pwd)"
shift
harness="$build/bin/tandem_bus_latency"
if [ ! -x "$harness" ]; then
  echo "$harness missing: cmake --build $build --target tandem_bus_latency (builds the services it runs too)" >&2
  exit 2
fi
pin=()
if [ "$(nproc)" -ge 2 ]; then default_pin=0:1; else default_pin=; fi
if [ -n "${TANDEM_BENCH_PIN-$default_pin}" ]; then pin=(--pin "${TANDEM_BENCH_PIN-$default_pin}"); fi
# the harness's bus is the default (cell_defaults.hpp, the sim profile's: a 4 MB receive buffer
# holds several camera frames); tests/netns.sh: unshare -n, lo up with multicast, 224.0.0.0/4 to lo
exec "$root/tests/netns.sh" "$harness" "${pin[@]}" "$@"

#!/usr/bin/env bash
# record_regression_logs.sh OUT_DIR [NAME...] — records the small regression logs of logs/ (one
# per experiment; see logs/README.md) from the simulated cell in simulated time (tandem sim,
# deterministic), keeping only the channels their replay needs. Each is a shortened version of
# its experiment's scenario so that all of logs/ stays a few MB. The expected metrics beside them
# are then written by `tandem regress --update` (tolerances and header kept). dynamic_live.lcm is
# the dynamic experiment's log, recorded live by tools/record_regression_log.sh.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BIN="${TANDEM_BUILD:-$ROOT/build}/bin" PROFILE="$ROOT/deploy/profiles/sim.yaml"
OUT="${1:?usage: record_regression_logs.sh OUT_DIR [NAME...]}"
shift
names=("$@")
[ ${#names[@]} -gt 0 ] || names=(static convergence outliers occlusion interaction feeding)
ALL=(ARM_COMMAND ARM_STATE CAMERA_IMAGE EKF_STATE GROUND_TRUTH IMU INTERACTION MARKER_DETECTION MOBILE_COMMAND
  ROBOT_POSITION STATUS ULTRASONIC WHEEL_ODOMETRY WHEEL_TICKS)
BACKUP=sim_world,imu,ultrasonic
CELL="$("$BIN/tandem_config" defaults cell_nodes)"

# record NAME NODES SECONDS "KEEP CHANNELS" [--set k=v ...]
record() {
  local name="$1" nodes="$2" secs="$3" keep=" $4 " excl=() c
  shift 4
  for c in "${ALL[@]}"; do [[ "$keep" == *" $c "* ]] || excl+=(--exclude "$c"); done
  rm -f "$OUT/$name.lcm"
  "$BIN/tandem_sim" --config "$PROFILE" --nodes "$nodes" --duration "$secs" --out "$OUT/$name.lcm" "${excl[@]}" "$@"
}

mkdir -p "$OUT"
for n in "${names[@]}"; do
  case "$n" in
    # Table 1's P3, standing; the profile's 400-sample calibration instead of the paper's 10 000
    static) record static "$BACKUP" 7 "IMU ULTRASONIC GROUND_TRUTH" \
      --set sim_world.script=static --set 'sim_world.start_pose=[1.55, -0.75, 0.0]' ;;
    # standing, moved 5 cm at 4 s (the experiment: at 10 s)
    convergence) record convergence "$BACKUP" 8 "IMU ULTRASONIC GROUND_TRUTH" \
      --set sim_world.script=static --set 'sim_world.start_pose=[0.8, -0.8, 0.0]' \
      --set 'sim_world.kidnaps=[{time_s: 4.0, dx: 0.05, dy: 0.0}]' ;;
    # the figure-eight with 15 % outliers of 0.2-0.6 m (the experiment: 10 % over 60 s)
    outliers) record outliers "$BACKUP" 12 "IMU ULTRASONIC GROUND_TRUTH" \
      --set ultrasonic.outlier_probability=0.15 --set ultrasonic.outlier_min_m=0.2 \
      --set ultrasonic.outlier_max_m=0.6 --set ultrasonic.stale_probability=0 \
      --set sim_world.script=figure_eight --set 'sim_world.start_pose=[0.8, -0.8, 0.0]' --set sim_world.loop=true \
      --set sim_world.start_delay_s=2.5 ;;
    # the whole cell with the camera; vision's output (MARKER_DETECTION) recorded instead of the
    # 300 KB images, the switch replayed from it: the marker covered at 4 s (1.5 s), again from
    # 6.5 s to 7.53 s but for one clear frame at 7 s (a flicker), the camera frozen at 8 s (the
    # experiment: 13, 20, 28, 37 s)
    occlusion) record occlusion "$CELL" 9.5 "IMU ULTRASONIC GROUND_TRUTH MARKER_DETECTION" \
      --set 'camera.occlusions=[{start_s: 4.0, duration_s: 1.5, kind: full}, {start_s: 6.5, duration_s: 0.5, kind: full}, {start_s: 7.03, duration_s: 0.5, kind: full}]' \
      --set 'camera.freezes=[{start_s: 8.0, duration_s: 0.5}]' ;;
    # the whole cell, stop feeding: APPROACH, both stop at d_rel <= d_stop, the grasp, WITHDRAW;
    # the arm and arm_control replayed from the recorded ROBOT_POSITION
    interaction) record interaction "$CELL" 10 "ROBOT_POSITION" --set arm_control.feeding=stop ;;
    # the same with non-stop feeding: the arm rides along, the robot drives on
    feeding) record feeding "$CELL" 10 "ROBOT_POSITION" --set arm_control.feeding=non_stop ;;
    *) echo "record_regression_logs.sh: unknown log '$n'" >&2; exit 2 ;;
  esac
done
ls -la "$OUT"

# tandem profile "hardware": the real cell of the paper (Sect. 5.1) on two hosts. The robot PC
# (on the TurtleBot3 Burger) runs ultrasonic on its Marvelmind hedgehog (positions and IMU); the arm PC runs
# ekf, switcher, camera (the eye-in-hand USB camera), vision, arm (the UR10e) and arm_control.
# Both PCs use the same copy of this file as /etc/tandem/profile.yaml (README, "Running on the real
# cell"). Every section spells out what the real cell needs; docs/config.md lists every key.
#
# Values marked MEASURE or CALIBRATE are this cell's: replace them with what you measure
# (beacon positions, T_U_B) and what `tandem calibrate` gives (the camera's intrinsics, T_E_C).
bus:
  # ttl=1: over the LAN between the two PCs, not beyond the first router
  lcm_url: "udpm://239.255.76.67:7667?ttl=1&recv_buf_size=4194304"

cell:
  camera:
    calibration_file: ""            # CALIBRATE: tandem calibrate --camera DEV --out F, then F here
    width: 640                      # the camera's mode (camera.device): the calibration's size
    height: 480
    fx: 600.0                       # CALIBRATE (placeholders until calibration_file is set)
    fy: 600.0
    cx: 320.0
    cy: 240.0
    distortion: [0.0, 0.0, 0.0, 0.0, 0.0]
  camera_mount: arm                 # eye-in-hand (the paper's Fig. 4)
  T_U_C:                            # unused with camera_mount: arm
    position: [0.8, -0.8, 2.0]
    orientation: [0.0, 1.0, 0.0, 0.0]
  T_E_C:                            # CALIBRATE: hand-eye, the camera on the tool flange
    position: [0.0, 0.06, 0.03]
    orientation: [0.996917, 0.078459, 0.0, 0.0]
  T_M_A:                            # MEASURE: the marker on the top plate, centred, facing up
    position: [0.0, 0.0, 0.19]
    orientation: [1.0, 0.0, 0.0, 0.0]
  marker:
    dictionary: DICT_5X5_250        # 7x7 cells with a 5x5 code, as in the paper
    id: 1
    side_m: 0.10
    plate_side_m: 0.14

# Not run on the cell: one serial port has one reader, so the hedgehog's IMU packets are published
# on IMU by the ultrasonic service (ultrasonic.marvelmind.publish_imu). For a dry run off the cell.
imu:
  source: sim
  rate_hz: 200
  yaw_offset: 0.0                   # rad: the IMU's yaw reference against U
  gravity: 9.80665

# The hedgehog (the mobile beacon on the robot) over USB serial: its positions on ULTRASONIC at
# its packet rate, its IMU on IMU. The beacon map, set up in the Marvelmind Dashboard, is U
# (README, beacon map): map_origin and map_yaw stay 0 when it is entered in U's coordinates.
ultrasonic:
  source: marvelmind
  marvelmind:
    device: "/dev/ttyACM0"          # better a stable path: /dev/serial/by-id/usb-Marvelmind_...
    baud: 115200                    # the Dashboard's setting for the hedgehog's USB stream
    reopen_s: 0.5                   # an unplugged hedgehog is looked for again this often
    address: 9                      # the hedgehog's address in the Dashboard (0: any)
    map_origin: [0.0, 0.0, 0.0]     # m, the beacon map's origin in U
    map_yaw: 0.0                    # rad
    max_range_m: 5.0                # farther from U's origin than the cell: absurd, dropped
    latency_s: 0.0                  # MEASURE: a known fixed delay of the positions (manual 9.4)
    publish_imu: true               # the hedgehog's IMU on IMU; the imu service is not run
    imu:
      accel_per_count: 0.00980665   # CHECK: m/s^2 per count (1 mg at +-2 g), the hedgehog's IMU datasheet
      gyro_per_count: 0.00015271631 # CHECK: rad/s per count (8.75 mdps at +-250 dps)
      tick_s: 0.001                 # CHECK: the IMU packets' timestamp in ms
      orientation_max_age_s: 0.1

# TurtleBot3 Burger's nominal geometry, for when its base publishes WHEEL_TICKS
wheel_odometry:
  wheel_radius_m: 0.033
  track_m: 0.160
  ticks_per_rev: 4096
  max_wheel_speed_mps: 2.0
  initial_pose_source: config       # no ground truth on the cell
  initial_pose: [0.3, -0.35, 0.0]

ekf:
  calibration:
    samples: 400                    # 2 s of the robot standing still at start-up (eq. 7, 9)
    stationary_accel_std_max: 0.1
    stationary_fix_sigma_max_m: 0.02
    state_file: "/var/lib/tandem/ekf_calibration.yaml"   # an EKF restarted after a crash takes it up
    state_max_age_s: 3600
    timeout_s: 30
    r_source: calibration
  q_sigma_min: 0.01
  r_sigma: 0.007                    # m, the Marvelmind's ~±2 cm ranges give mm-level fixes (Table 1 STD)
  r_sigma_min: 0.0015
  gate:
    kind: mahalanobis
  latency_compensation: true        # Marvelmind delivery ~150 ms (its manual, 9.4)
  history_s: 1.0
  max_imu_gap_s: 0.1
  fix_timeout_s: 2.0
  yaw_offset: 0.0

camera:
  source: device                    # V4L2 through OpenCV, read on its own thread
  device: "/dev/video0"             # better a stable path: /dev/v4l/by-id/usb-...-video-index0
  rate_hz: 30                       # (the device source publishes every frame the camera delivers)
  capture:                          # the camera's mode: calibrate in the same one
    width: 640
    height: 480
    fourcc: MJPG                    # USB 2 carries 640x480 at 30 Hz only compressed on many cameras
    fps: 30
    exposure: -1                    # -1: automatic; a short manual exposure (v4l2-ctl --list-ctrls) blurs less
    reopen_s: 1.0                   # an unplugged camera is looked for again this often
  encoding: mjpeg                   # on the LAN every frame reaches every host: ~10x fewer bytes than gray8
  jpeg_quality: 90

vision:
  roi_tracking: true
  edge_refinement: true
  max_reprojection_px: 2.0
  plane_constraint: true            # the robot on the flat table
  table_z_m: 0.0
  arm_history_s: 2.0

switcher:
  frame_rate_hz: 30
  stale_after_frames: 4             # no MARKER_DETECTION for 0.133 s: vision stale
  reacquire_frames: 3
  ekf_timeout_s: 0.1                # no EKF_STATE for this long (the robot PC gone): vision alone, else NONE
  heartbeat_hz: 10

# the UR10e (Sect. 5.1), shared by arm and arm_control
arm_model:
  model: ur10e
  T_U_B:                            # MEASURE: the arm's base in U (README, T_U_B)
    position: [0.8, -1.1, 1.25]
    orientation: [0.0, 1.0, 0.0, 0.0]
  ur10e:                            # standard DH, Universal Robots' published table
    d: [0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655]
    a: [0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0]
    alpha: [1.5707963267948966, 0.0, 0.0, 1.5707963267948966, -1.5707963267948966, 0.0]
  joint_lower: [-6.283185307179586, -6.283185307179586, -6.283185307179586, -6.283185307179586, -6.283185307179586, -6.283185307179586]
  joint_upper: [6.283185307179586, 6.283185307179586, 6.283185307179586, 6.283185307179586, 6.283185307179586, 6.283185307179586]
  # half the UR10e's joint speeds (120, 120, 180, 180, 180, 180 deg/s) for the first runs
  max_joint_speed: [1.0471975511965976, 1.0471975511965976, 1.5707963267948966, 1.5707963267948966, 1.5707963267948966, 1.5707963267948966]
  max_joint_accel: [1.4, 1.4, 1.4, 1.4, 1.4, 1.4]   # rad/s^2 (URScript's movej default)

# The UR10e over RTDE (docs/ur_rtde.md): ARM_STATE from the controller, ARM_COMMAND as servoj.
arm:
  source: ur_rtde
  rate_hz: 125                      # the simulator's rate (source: sim, for a dry run off the cell)
  sim:
    command_timeout_s: 0.1          # no ARM_COMMAND for this long: brake and hold
    initial_joints: [-1.6220, 2.6285, 1.9158, 0.1681, 1.5708, -3.0904]
  ur_rtde:
    host: "192.168.1.10"            # SET: the controller's address (numeric; Settings > System > Network)
    rtde_port: 30004
    script_port: 30002              # the control program goes to the secondary interface
    frequency_hz: 125               # ARM_STATE rate (e-Series up to 500)
    command_timeout_s: 0.1          # no ARM_COMMAND this long: stopj, hold until commands resume
    script_watchdog_s: 0.2          # the program stops the arm itself when targets stop (lost host or link)
    stop_decel: 2.0                 # rad/s^2
    max_target_error_rad: 0.5       # a target farther than this from actual_q is refused
    ee_pose: tcp                    # ARM_STATE's end-effector from the controller's TCP pose

arm_control:
  feeding: stop                     # both stop for the grasp (the paper)
  rate_hz: 125
  report_hz: 10
  grasp_point_z_m: 0.19             # MEASURE: the part on the top plate, above the robot origin
  hover_height_m: 0.50
  d_stop_m: 0.35
  grasp_dwell_s: 2.0
  cooldown_s: 8.0
  scope_radius_m: 1.0
  scope_min_radius_m: 0.15
  max_speed_mps: 0.25               # end-effector, half the simulated cell's for the first runs
  max_accel_mps2: 0.5
  robot_decel_mps2: 0.2             # the robot's braking
  position_timeout_s: 0.3           # an older ROBOT_POSITION: fail-safe (the arm holds, the robot stops)
  failsafe_min_s: 0.5
  yaw: 0.0

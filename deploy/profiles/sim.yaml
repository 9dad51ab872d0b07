# tandem profile "sim": the simulated cell (Sect. 5.1 of the paper). It spells out every key; a
# key with a default may be left out (docs/config.md lists them all). An unknown, mistyped or
# out-of-range key, or a missing one without a default, stops the service at start-up.
bus:
  # ttl=0: nothing leaves this host; a 4 MB receive buffer holds several raw camera frames
  lcm_url: "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"

# the cell's fixed geometry, shared by camera and vision (frames: README, "Channels")
cell:
  camera:
    calibration_file: ""            # OpenCV or ROS ost.yaml; empty: the values below
    width: 640
    height: 480
    fx: 600.0
    fy: 600.0
    cx: 320.0
    cy: 240.0
    distortion: [-0.12, 0.05, 0.0004, -0.0003, 0.0]   # k1 k2 p1 p2 k3
  camera_mount: arm                 # arm (ARM_STATE end-effector * T_E_C, the paper's eye-in-hand) | fixed (T_U_C)
  T_U_C:                            # fixed overhead camera (camera_mount: fixed), 2 m above the table
    position: [0.8, -0.85, 2.0]
    orientation: [0.0, 1.0, 0.0, 0.0]
  T_E_C:                            # hand-eye: camera on the end-effector, 6 cm beside the tool axis,
    position: [0.0, 0.06, 0.03]     # tilted 9 deg towards it (the axes meet ~0.38 m below the flange)
    orientation: [0.996917, 0.078459, 0.0, 0.0]
  T_M_A:                            # marker on the robot's top plate, centred, facing up
    position: [0.0, 0.0, 0.19]
    orientation: [1.0, 0.0, 0.0, 0.0]
  marker:
    dictionary: DICT_5X5_250        # 7x7 cells with a 5x5 code, as in the paper
    id: 1
    side_m: 0.10
    plate_side_m: 0.14

sim_world:
  script: dynamic              # dynamic (lines + U-turns, Sect. 5.3) | static | figure_eight
  start_pose: [0.3, -0.35, 0.0]   # m, m, rad: path start (dynamic), the point (static), centre (figure_eight)
  figure_eight_radius_m: 0.35
  loop: false
  start_delay_s: 4.0           # stationary at first: the EKF calibrates bias, Q and R
  speed_mps: 0.1
  accel_mps2: 0.2
  rate_hz: 200                 # GROUND_TRUTH
  ticks_rate_hz: 50            # WHEEL_TICKS
  # true geometry; wheel_odometry uses the nominal one, so it drifts
  wheel_radius_left_m: 0.03318
  wheel_radius_right_m: 0.03296
  track_m: 0.1612
  ticks_per_rev: 4096
  kidnaps: []                  # [{time_s, dx, dy}]: the robot is picked up and displaced

imu:
  source: sim
  rate_hz: 200
  accel_bias: [0.05, -0.03, 0.08]   # m/s^2, body
  accel_noise_sigma: 0.02           # m/s^2
  gyro_bias: [0.0, 0.0, 0.002]      # rad/s
  gyro_noise_sigma: 0.002           # rad/s
  yaw_drift_rate: 0.0005            # rad/s
  yaw_noise_sigma: 0.002            # rad
  yaw_offset: 0.0                   # rad
  gravity: 9.80665
  seed: 11

ultrasonic:
  source: sim
  # four stationary beacons at the table corners, x y z (m, U)
  beacons: [0.0, 0.0, 0.35,  1.6, 0.0, 0.35,  1.6, -1.6, 0.35,  0.0, -1.6, 0.35]
  mobile_offset: [0.0, 0.0, 0.19]   # m, mobile beacon on the robot (M)
  rate_hz: 3.65
  period_jitter_s: 0.01
  range_noise_sigma: 0.006          # m (defaults give a raw RMSE of ~0.0095 m on the dynamic path)
  range_bias: [0.002, -0.0015, 0.001, -0.002]   # m, per beacon
  sound_speed_error: 0.0005         # relative
  outlier_probability: 0.006        # multipath: one range too long
  outlier_min_m: 0.1
  outlier_max_m: 0.2
  stale_probability: 0.03           # the previous fix is delivered again
  latency_min_s: 0.10
  latency_max_s: 0.20
  blackouts: []                     # [{start_s, duration_s}]
  address: 9
  seed: 22

wheel_odometry:
  wheel_radius_m: 0.033
  track_m: 0.160
  ticks_per_rev: 4096
  max_wheel_speed_mps: 2.0
  initial_pose_source: ground_truth   # config | ground_truth (aligned at start, as with OptiTrack)
  initial_pose: [0.3, -0.35, 0.0]

ekf:
  calibration:
    samples: 400                    # 2 s of stationary IMU at 200 Hz (eq. 7, 9)
    stationary_accel_std_max: 0.1   # m/s^2
    stationary_fix_sigma_max_m: 0.02    # m, robust spread of the window's fixes when stationary
    state_file: ""                  # where the calibration is kept for a restart ("": nowhere)
    state_max_age_s: 3600           # the paper: the bias changes little within an hour
    timeout_s: 30
    fallback_bias: [0.0, 0.0, 0.0]
    fallback_accel_sigma: 0.05
    r_source: calibration           # calibration | config (eq. 8)
    min_fixes: 5
    min_samples: 40                 # the robot starting early: calibrate from this many still samples
    motion_lookback_s: 0.5          # s, a start of motion seen in the fixes began up to this long before
  gravity: 9.80665
  q_scale: 1.0
  q_sigma_min: 0.01                 # m/s^2, floor of sigma_a (model errors are states now: bias, yaw)
  r_sigma: 0.007                    # m
  r_sigma_min: 0.0015               # m
  initial_velocity_sigma: 0.05      # m/s
  still_velocity_sigma: 0.01        # m/s, when the calibration window ran up to the start (standing)
  start:                            # a known start (a dock): begin there, not at the calibration fixes' median
    known: false
    position: [0.0, 0.0]            # m, x y in U
    sigma_m: 0.05                   # m
  bias:                             # accelerometer bias (body x, y) as filter states
    estimate: true
    walk: 0.0005                    # m/s^2/sqrt(s), bias instability (random walk)
    sigma_min: 0.003                # m/s^2, least uncertainty left by calibration
    sigma_fallback: 0.1             # m/s^2, without a calibration
  yaw_error:                        # error of the IMU's yaw reference, as a filter state
    estimate: true
    walk: 0.003                     # rad/sqrt(s)
    sigma0: 0.02                    # rad, at start
  r_adapt:                          # R from the innovations of good fixes (bounded)
    enabled: true
    window: 40                      # fixes: the running estimate forgets at this rate
    prior_fixes: 8                  # weight of the start-up R, in fixes
    sigma_max: 0.03                 # m
    term_bound: 16                  # S: one fix's term is at most this (an outlier that slipped through)
    rejected_nis_max: 27.6          # rejected fixes up to this NIS count too: the good fixes' tail
  inflation:                        # widen P when good fixes keep being rejected
    window: 6                       # gated fixes
    after_rejections: 3
    max_sigma_m: 0.015              # never beyond this position sigma (decimetre outliers stay out)
  stale_memory: 4                   # fixes: the same coordinates again are a repeat, whatever the stamp
  confirm_fixes: 2                  # a start not borne out (a line of fixes, start_position, < 3 still fixes) is RUNNING once this many fixes
  confirm_m: 0.02                   #   in a row agree with it within this (m)
  gate:
    kind: mahalanobis               # paper (eq. 16-17, mended) | mahalanobis
    rho: 1.5
    speed_floor_mps: 0.05
    min_threshold_m: 0.045
    chi2_threshold: 18.42           # chi^2, 2 dof, p = 0.9999 (good fixes have heavy tails)
    reacquire_after: 3              # rejected fixes in a row that agree on one offset: move to them
    consistency_m: 0.03             # m, how far their innovations may differ
    reacquire_max_drift_mps: 0.1    # m/s, plus this much change of the offset per second
    reacquire_max_rate_mps: 0.5     # m/s, or an offset growing steadily this fast: a wrong velocity, mended too
    reacquire_window_s: 2.0         # s, rejections older than this are not part of a run
    reacquire_velocity_sigma_mps: 0.0   # m/s added to the velocity's uncertainty on an offset (a rate mends it)
    reacquire_reset_s: 0            # s, lost again this soon: velocity and bias uncertain again (0: never; see docs)
  zero_velocity:                    # while the robot stands, a zero velocity is a measurement
    enabled: true
    window: 20                      # IMU samples the stillness is judged over
    speed_max_mps: 0.01             # m/s, filter speed + 2 sigma (a cruising robot has a quiet IMU too)
    accel_max: 0.02                 # m/s^2, mean acceleration over the window (U, bias removed)
    rate_max: 0.02                  # rad/s, mean yaw rate over the window
    sigma_mps: 0.002                # m/s
    release_nis: 9.21               # a fix this far off (not an outlier) ends a stand: a start the IMU missed
    release_s: 1.0                  # s after the last update
    hold_s: 2.0                     # s without updates after a release
  no_side_slip:                     # a wheeled robot does not slide sideways: learned from the fixes, then a measurement
    enabled: true                   # applied once the fixes bear it out; while applied an unconstrained filter runs beside it (twice the EKF's work)
    every: 20                       # IMU samples between two measurements
    sigma_mps: 0.005                # m/s, what the constraint leaves (wheel slip, a bumpy floor)
    check_pairs: 30                 # fix pairs ~1 s apart the check averages
    on_nis: 2.0                     # their mean chi^2 at or below this: applied
    off_nis: 4.0                    # above this: withdrawn for good
  latency_compensation: true
  history_s: 1.0
  max_imu_gap_s: 0.1
  fix_timeout_s: 2.0
  yaw_offset: 0.0

camera:
  source: sim                       # sim | device (V4L2 path) | file (video)
  device: "/dev/video0"
  rate_hz: 30
  encoding: gray8                   # gray8 | mjpeg
  jpeg_quality: 90
  render:
    supersample: 2
    exposure_s: 0.008
    read_noise_dn: 1.5
    shot_noise: 0.04
    vignetting: 0.25
    gradient: 0.15
    ambient: 1.0
    seed: 33
  # the paper's occlusion experiment (Sect. 5.3): the marker covered in two phases, a short
  # cover with one clear frame inside it (a flicker), and the camera freezing (no frames)
  occlusions:                       # [{start_s, duration_s, kind: full | corner}], s after start
    - {start_s: 13.0, duration_s: 4.0, kind: full}
    - {start_s: 20.0, duration_s: 0.50, kind: full}
    - {start_s: 20.53, duration_s: 0.50, kind: full}   # the gap between the two: one frame
    - {start_s: 28.0, duration_s: 4.5, kind: full}
  freezes:                          # [{start_s, duration_s}]: no frames at all
    - {start_s: 37.0, duration_s: 1.0}

vision:
  roi_tracking: true
  edge_refinement: true             # corners from fitted edges after CORNER_REFINE_SUBPIX
  roi_margin: 0.5                   # marker widths around the predicted box
  track_timeout_s: 0.5
  max_reprojection_px: 2.0
  max_normal_deviation_deg: 35      # the marker lies flat: its normal is U's +z (180: off)
  max_rotation_change_deg: 25       # against the previous pose: larger is a flip
  ambiguity_ratio: 1.5
  ambiguity_deg: 4.0
  plane_constraint: true            # robot on the flat table: use the marker's known height
  table_z_m: 0.0
  arm_history_s: 2.0

# the two-stage switch (Sect. 4.3): ROBOT_POSITION from vision while the marker is seen, from
# the EKF (plus the last vision-EKF offset) when not; see services/switcher/position_switch.hpp
switcher:
  frame_rate_hz: 30                 # camera rate: staleness is counted in its frame periods
  stale_after_frames: 4             # no MARKER_DETECTION for 4 frames (0.133 s): vision stale
  reacquire_frames: 3               # consecutive agreeing detections before VISION again
  agree_gate_m: 0.03                # a detection agrees with the estimate within max(gate, ...
  agree_sigmas: 3.0                 # ... this many sigma of the EKF's position)
  override_frames: 15               # consistent detections that disagree: vision wins anyway
  consistency_m: 0.01               # m, detections consistent with each other
  anchor_smoothing_s: 0.1           # s, low-pass of the vision anchor that the offset keeps
  offset_fade_s: 3.0                # s, the offset fades with this time constant while fixes come
  fix_gap_s: 1.0                    # s, older last fix: the EKF coasts and the offset holds
  blend_s: 0.2                      # s, back to vision over this window
  ekf_timeout_s: 0.1                # s, no EKF_STATE for this long: vision alone, else NONE
  history_s: 1.0                    # s, EKF samples kept for image-time look-ups
  table_z_m: 0.0                    # m, robot origin's z before any detection
  heartbeat_hz: 10                  # checks for silence (NONE while both sources are silent)

# the arm (UR10e-class), shared by the arm simulator and arm_control
arm_model:
  model: ur10e                      # ur10e | two_link (the paper's Figs. 2-3)
  T_U_B:                            # base 1.25 m above the table, pointing down, off the paths' lines
    position: [0.8, -1.1, 1.25]     # (with the tool down it cannot reach ~0.12 m around the point below it)
    orientation: [0.0, 1.0, 0.0, 0.0]
  ur10e:                            # standard DH, Universal Robots' published table
    d: [0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655]
    a: [0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0]
    alpha: [1.5707963267948966, 0.0, 0.0, 1.5707963267948966, -1.5707963267948966, 0.0]
  two_link:
    l1_m: 0.6
    l2_m: 0.5
  joint_lower: [-6.283185307179586, -6.283185307179586, -6.283185307179586, -6.283185307179586, -6.283185307179586, -6.283185307179586]
  joint_upper: [6.283185307179586, 6.283185307179586, 6.283185307179586, 6.283185307179586, 6.283185307179586, 6.283185307179586]
  max_joint_speed: [2.0943951023931953, 2.0943951023931953, 3.141592653589793, 3.141592653589793, 3.141592653589793, 3.141592653589793]   # 120, 120, 180 deg/s ...
  max_joint_accel: [1.4, 1.4, 1.4, 1.4, 1.4, 1.4]   # rad/s^2 (URScript's movej default)

arm:
  source: sim                       # sim (joints track ARM_COMMAND) | hover (Cartesian stand-in)
  rate_hz: 125                      # ARM_STATE
  sim:
    gain: 20.0                      # 1/s, joint position error -> velocity (on top of the command's rate)
    command_timeout_s: 0.1          # no ARM_COMMAND for this long: brake and hold
    initial_joints: [-1.6220, 2.6285, 1.9158, 0.1681, 1.5708, -3.0904]   # tool down at (0.6, -0.6, 0.69), elbow up
  hover:
    home: [0.8, -0.8, 0.7]          # m, U: end-effector before any robot position
    height_m: 0.45                  # m, camera above the marker
    lead_s: 0.3                     # s, aim ahead by the robot's velocity times this
    gain: 3.0                       # 1/s
    max_speed_mps: 0.5
    max_accel_mps2: 1.5
    target_timeout_s: 0.5           # s, older ROBOT_POSITION: hold still

# the interaction mode (Sect. 3.1, eq. 1) and the grasp cycle; see services/arm_control/
arm_control:
  feeding: stop                     # stop (both stop for the grasp, the paper) | non_stop (the arm rides along)
  rate_hz: 125                      # ARM_COMMAND
  report_hz: 10                     # INTERACTION and MOBILE_COMMAND besides every change
  grasp_point_z_m: 0.19             # the part on the robot's top plate, above the robot origin
  hover_height_m: 0.50              # end-effector above the grasp point while following
  align_m: 0.03                     # horizontal error under which the arm descends
  descend_speed_mps: 0.08
  d_stop_m: 0.35                    # both stop at d_rel <= d_stop (eq. 1)
  stop_band_m: 0.03                 # hysteresis: the stop is abandoned only above d_stop + band
  grasp_height_m: 0.30              # non_stop: end-effector above the grasp point through the dwell
  grasp_dwell_s: 2.0
  cooldown_s: 8.0                   # after a grasp, before the next descent
  scope_radius_m: 1.0               # workspace: horizontal distance of the grasp point from the base axis
  scope_min_radius_m: 0.15          # closer to the base axis: the tool-down dead zone
  scope_band_m: 0.03                # hysteresis of both radii
  setpoint_min_radius_m: 0.13       # the end-effector goes around the base axis, not through it
  lead_s: 0.02                      # s, aim ahead by the robot's velocity times this (the arm's own lag)
  gain: 3.0                         # 1/s
  max_speed_mps: 0.5                # end-effector setpoint limits
  max_accel_mps2: 1.0
  robot_decel_mps2: 0.2             # the robot's braking (sim_world.accel_mps2)
  position_timeout_s: 0.3           # older ROBOT_POSITION: fail-safe
  failsafe_min_s: 0.5
  yaw: 0.0                          # rad, end-effector yaw in U

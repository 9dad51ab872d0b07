#pragma once
// The service lists and the default bus URL of the C++ programs, in one place (node registry,
// experiments, tandem_status, the tests). The shell launcher and deploy/ keep their own copies
// (tools/tandem DEFAULT_URL, deploy/supervisord.conf's group, tools/record_regression_logs.sh).

namespace tandem {

// The whole simulated cell, in start order (what `tandem sim` and `tandem up` run).
inline constexpr const char* kCellNodes =
    "sim_world,imu,ultrasonic,wheel_odometry,ekf,camera,vision,switcher,arm,arm_control";
// The backup stage (Sect. 4.1) on the simulated cell: what the EKF experiments run.
inline constexpr const char* kBackupNodes = "sim_world,imu,ultrasonic,wheel_odometry,ekf";
// The bus of a program given no profile: the sim profile's (this host only, ttl=0; a 4 MB socket
// buffer for camera frames).
inline constexpr const char* kDefaultBusUrl = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304";

}  // namespace tandem

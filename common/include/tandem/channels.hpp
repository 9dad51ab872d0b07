#pragma once
// Channel names of the design contract.
namespace tandem::channel {
inline constexpr const char* kGroundTruth = "GROUND_TRUTH";
inline constexpr const char* kWheelTicks = "WHEEL_TICKS";
inline constexpr const char* kWheelOdometry = "WHEEL_ODOMETRY";
inline constexpr const char* kImu = "IMU";
inline constexpr const char* kUltrasonic = "ULTRASONIC";
inline constexpr const char* kCameraImage = "CAMERA_IMAGE";
inline constexpr const char* kMarkerDetection = "MARKER_DETECTION";
inline constexpr const char* kEkfState = "EKF_STATE";
inline constexpr const char* kRobotPosition = "ROBOT_POSITION";
inline constexpr const char* kArmState = "ARM_STATE";
inline constexpr const char* kArmCommand = "ARM_COMMAND";
inline constexpr const char* kInteraction = "INTERACTION";
inline constexpr const char* kMobileCommand = "MOBILE_COMMAND";
inline constexpr const char* kStatus = "STATUS";
}  // namespace tandem::channel

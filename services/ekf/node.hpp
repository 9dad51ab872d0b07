#pragma once
#include "filter.hpp"

#include <tandem/imu_t.hpp>
#include <tandem/node.hpp>
#include <tandem/position_fix_t.hpp>

#include <string>

namespace tandem::ekf {

// ekf: IMU and ULTRASONIC in, EKF_STATE out (one per accepted IMU sample).
NodeSpec ekf_spec();
EkfParams parse_ekf_params(const Config& c);

// Input checks (pure): empty string = valid, else the reason for dropping.
std::string check_imu(const imu_t& m, Utime last_utime);
std::string check_fix(const position_fix_t& m, Utime last_utime);

}  // namespace tandem::ekf

#pragma once
#include "filter.hpp"

#include <tandem/imu_t.hpp>
#include <tandem/node.hpp>
#include <tandem/position_fix_t.hpp>

#include <optional>
#include <string>

namespace tandem::ekf {

// ekf: IMU and ULTRASONIC in, EKF_STATE out (one per accepted IMU sample).
NodeSpec ekf_spec();
// Where a calibration is kept across restarts ("" = nowhere) and how old it may be.
struct CalibrationStore {
  std::string path;
  double max_age_s = 3600;
};
EkfParams parse_ekf_params(const Config& c, CalibrationStore* store = nullptr);
// Reads / writes a stored calibration (YAML); read returns nothing for a missing or bad file
// and says why in `error`.
std::optional<Calibration> read_calibration(const std::string& path, std::string* error);
bool write_calibration(const std::string& path, const Calibration& c);

// Input checks (pure): nullptr = valid, else the reason for dropping (a literal: nothing is built
// for the valid message, checked 200 times a second). Time is checked by each stream's UtimeGate.
const char* check_imu(const imu_t& m);
const char* check_fix(const position_fix_t& m);

}  // namespace tandem::ekf

#include "marker_tracker.hpp"

#include "edge_refinement.hpp"
#include "marker_pose.hpp"

#include <tandem/frames.hpp>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace tandem::vision {
namespace {

double rotation_angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180.0 / M_PI;
}

}  // namespace

cv::Ptr<cv::aruco::DetectorParameters> detector_parameters() {
  auto p = cv::aruco::DetectorParameters::create();
  p->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  p->cornerRefinementWinSize = 4;
  p->cornerRefinementMaxIterations = 50;
  p->cornerRefinementMinAccuracy = 0.01;
  return p;
}

MarkerTracker::MarkerTracker(const TrackerParams& p, const CellGeometry& cell)
    : p_(p),
      cell_(cell),
      dict_(cv::aruco::getPredefinedDictionary(cell.marker.dictionary)),
      params_(detector_parameters()),
      roi_params_(detector_parameters()),
      decimated_params_(detector_parameters()) {
  // corners are refined in the full image (detect_decimated), not in the decimated one; two
  // threshold windows (3 and 23 px, i.e. 6 and 46 at full size) instead of three find the same
  // markers on the accuracy grid
  decimated_params_->cornerRefinementMethod = cv::aruco::CORNER_REFINE_NONE;
  decimated_params_->adaptiveThreshWinSizeStep = 20;
  K_ = cv::Mat(cell.camera.K).clone();
  D_ = cv::Mat(cell.camera.distortion).clone();
}

void MarkerTracker::hint(Utime t, const Eigen::Vector3d& robot_U) { hint_ = std::make_pair(t, robot_U); }

bool MarkerTracker::detect(const cv::Mat& gray, const cv::Rect& roi,
                           const cv::Ptr<cv::aruco::DetectorParameters>& params,
                           std::array<cv::Point2f, 4>& out) const {
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::aruco::detectMarkers(gray(roi), dict_, corners, ids, params);
  // A region from a prediction or a hint may cut through the marker or its quiet zone: a marker
  // whose corners come that close to a cut edge (not the image's own edge) is not trusted, so a
  // wrong hint can cost a full-frame search but never a detection that the full frame would not give.
  const float margin = static_cast<float>(params->cornerRefinementWinSize + 3);
  auto near_cut = [&](const cv::Point2f& c) {
    return (roi.x > 0 && c.x < margin) || (roi.y > 0 && c.y < margin) ||
           (roi.x + roi.width < gray.cols && c.x > roi.width - 1 - margin) ||
           (roi.y + roi.height < gray.rows && c.y > roi.height - 1 - margin);
  };
  double best_area = 0;
  bool found = false;
  for (size_t i = 0; i < ids.size(); ++i) {
    if (ids[i] != cell_.marker.id) continue;
    if (std::any_of(corners[i].begin(), corners[i].end(), near_cut)) continue;
    const double area = cv::contourArea(corners[i]);
    if (area <= best_area) continue;
    best_area = area;
    for (int k = 0; k < 4; ++k)
      out[k] = corners[i][k] + cv::Point2f(static_cast<float>(roi.x), static_cast<float>(roi.y));
    found = true;
  }
  return found;
}

bool MarkerTracker::detect_decimated(const cv::Mat& gray, std::array<cv::Point2f, 4>& out) {
  cv::resize(gray, decimated_, cv::Size(gray.cols / p_.cold_decimation, gray.rows / p_.cold_decimation), 0, 0,
             cv::INTER_AREA);
  if (!detect(decimated_, cv::Rect(0, 0, decimated_.cols, decimated_.rows), decimated_params_, out)) return false;
  // a decimated pixel's centre x maps to (x + 0.5) * scale - 0.5 in the full image
  const float sx = static_cast<float>(gray.cols) / static_cast<float>(decimated_.cols);
  const float sy = static_cast<float>(gray.rows) / static_cast<float>(decimated_.rows);
  std::vector<cv::Point2f> full;
  full.reserve(out.size());
  for (const auto& c : out) full.emplace_back((c.x + 0.5f) * sx - 0.5f, (c.y + 0.5f) * sy - 0.5f);
  // then what detectMarkers' CORNER_REFINE_SUBPIX does, in the full image
  const int win = params_->cornerRefinementWinSize;
  cv::cornerSubPix(gray, full, cv::Size(win, win), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::MAX_ITER | cv::TermCriteria::EPS,
                                    params_->cornerRefinementMaxIterations, params_->cornerRefinementMinAccuracy));
  std::copy(full.begin(), full.end(), out.begin());
  return true;
}

std::optional<MarkerTracker::Roi> MarkerTracker::predicted_roi(Utime t, const Eigen::Isometry3d& T_U_C,
                                                               const cv::Size& size) const {
  std::vector<cv::Point2f> pts;
  double width_px = 0;
  if (last_ && to_seconds(t - last_->t) <= p_.track_timeout_s) {
    // constant pixel velocity from the last two detections
    cv::Point2f shift(0, 0);
    if (before_last_ && last_->t > before_last_->t && to_seconds(last_->t - before_last_->t) <= p_.track_timeout_s) {
      const float k = static_cast<float>(to_seconds(t - last_->t) / to_seconds(last_->t - before_last_->t));
      for (int i = 0; i < 4; ++i) shift += (last_->corners[i] - before_last_->corners[i]) * (k / 4.f);
    }
    for (const auto& c : last_->corners) pts.push_back(c + shift);
    width_px = std::sqrt(cv::contourArea(pts));
  } else if (hint_ && to_seconds(t - hint_->first) <= p_.track_timeout_s) {
    // project the expected marker corners from the hinted robot position
    const double h = cell_.marker.plate_side_m / 2;
    const Eigen::Isometry3d T_C_U = T_U_C.inverse();
    // the plate's outline (any yaw fits inside a square of its diagonal)
    std::vector<cv::Point3d> cam;
    const double r = h * std::sqrt(2.0);
    for (const auto& c :
         {Eigen::Vector2d(-r, -r), Eigen::Vector2d(r, -r), Eigen::Vector2d(r, r), Eigen::Vector2d(-r, r)}) {
      const Eigen::Vector3d q = T_C_U * (hint_->second + cell_.T_M_A.translation() + Eigen::Vector3d(c.x(), c.y(), 0));
      if (q.z() <= 0) return std::nullopt;
      cam.emplace_back(q.x(), q.y(), q.z());
    }
    std::vector<cv::Point2d> img;
    cv::projectPoints(cam, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K_, D_, img);
    for (const auto& q : img) pts.emplace_back(static_cast<float>(q.x), static_cast<float>(q.y));
    // expected marker width: the outline's side scaled from 2r to the marker's side
    width_px = std::sqrt(std::max(1.0, cv::contourArea(pts))) * cell_.marker.side_m / (2 * r);
  } else {
    return std::nullopt;
  }
  cv::Rect box = cv::boundingRect(pts);
  const int grow = static_cast<int>(std::ceil(p_.roi_margin * width_px)) + 8;
  box.x -= grow;
  box.y -= grow;
  box.width += 2 * grow;
  box.height += 2 * grow;
  box &= cv::Rect(0, 0, size.width, size.height);
  if (box.width < 16 || box.height < 16) return std::nullopt;
  return Roi{box, width_px};
}

Detection MarkerTracker::process(const cv::Mat& gray, Utime t, const Eigen::Isometry3d& T_U_C) {
  ++c_.frames;
  Detection d;
  std::array<cv::Point2f, 4> corners;
  bool found = false;
  if (p_.roi_tracking) {
    if (auto roi = predicted_roi(t, T_U_C, gray.size())) {
      // the marker's size is known here: look only for candidates of about that size, with one
      // threshold window matched to it (detectMarkers' defaults are made for a whole frame)
      const double dim = std::max(roi->box.width, roi->box.height);
      roi_params_->minMarkerPerimeterRate = std::min(3.9, 0.6 * 4 * roi->marker_px / dim);
      roi_params_->maxMarkerPerimeterRate =
          std::max(roi_params_->minMarkerPerimeterRate + 0.1, 1.7 * 4 * roi->marker_px / dim);
      const int win = (static_cast<int>(std::clamp(roi->marker_px / 3, 3.0, 23.0)) / 2) * 2 + 1;
      roi_params_->adaptiveThreshWinSizeMin = win;
      roi_params_->adaptiveThreshWinSizeMax = win;
      found = detect(gray, roi->box, roi_params_, corners);
      d.used_roi = found;
      ++(found ? c_.roi_hits : c_.roi_misses);
    }
  }
  if (!found) {
    ++c_.full_frame_searches;
    if (p_.cold_decimation > 1) {
      found = d.used_decimated = detect_decimated(gray, corners);
      c_.decimated_hits += found;
    } else {
      found = detect(gray, cv::Rect(0, 0, gray.cols, gray.rows), params_, corners);
    }
  }
  if (!found) {
    d.reason = "absent";
    return d;
  }
  if (p_.edge_refinement) {
    if (refine_corners_by_edges(gray, corners, K_, D_)) ++c_.edge_refined;
  }
  d.id = cell_.marker.id;
  d.corners = corners;

  const std::vector<cv::Point2d> img(corners.begin(), corners.end());
  using Candidate = PoseCandidate;
  const std::vector<Candidate> cands = marker_pose_candidates(corners, cell_.marker.side_m, K_, D_);
  if (cands.empty()) {
    d.reason = "no pose";
    return d;
  }
  const double solutions_apart =
      cands.size() > 1 ? rotation_angle_deg(cands[0].T_C_A.linear(), cands[1].T_C_A.linear()) : 0;
  const bool ambiguous = cands.size() > 1 && cands[1].rms_px < p_.ambiguity_ratio * std::max(cands[0].rms_px, 0.05) &&
                         solutions_apart > p_.ambiguity_deg;
  // the marker lies flat on the robot: its normal points up in U
  std::vector<Candidate> upright;
  for (const auto& c : cands) {
    const Eigen::Vector3d n_U = T_U_C.linear() * c.T_C_A.linear().col(2);
    if (std::acos(std::clamp(n_U.z(), -1.0, 1.0)) * 180.0 / M_PI <= p_.max_normal_deviation_deg) upright.push_back(c);
  }
  if (upright.empty()) {
    ++c_.rejected_normal;
    d.reason = "marker not upright";
    return d;
  }
  const bool have_prev = last_ && to_seconds(t - last_->t) <= p_.track_timeout_s;
  Candidate chosen = upright.front();
  if (have_prev) {
    double best = 1e9;
    for (const auto& c : upright) {
      const double a = rotation_angle_deg(last_->T_U_A.linear(), (T_U_C * c.T_C_A).linear());
      if (a < best) {
        best = a;
        chosen = c;
      }
    }
    if (best > p_.max_rotation_change_deg) {
      ++c_.rejected_flip;
      d.reason = "flip";
      return d;
    }
  } else if (ambiguous && upright.size() > 1) {
    if (p_.max_normal_deviation_deg >= 90) {
      ++c_.rejected_ambiguous;
      d.reason = "ambiguous";
      return d;
    }
    // the marker lies flat: of two equally good fits, the one with the more upright normal
    // (the other is its mirror about the line of sight, tilted by twice the viewing angle)
    auto tilt = [&](const Candidate& c) { return (T_U_C.linear() * c.T_C_A.linear().col(2)).z(); };
    chosen = tilt(upright[0]) >= tilt(upright[1]) ? upright[0] : upright[1];
  }
  refine_pose(chosen, corners, cell_.marker.side_m, K_, D_);
  if (chosen.rms_px > p_.max_reprojection_px) {
    ++c_.rejected_reprojection;
    d.reason = "reprojection error";
    return d;
  }
  d.T_C_A = chosen.T_C_A;
  d.reprojection_px = chosen.rms_px;

  Eigen::Isometry3d T_U_A = T_U_C * chosen.T_C_A;
  if (p_.plane_constraint) {
    // the centre of a square maps to the crossing of the image diagonals under perspective
    std::vector<cv::Point2d> und;
    cv::undistortPoints(img, und, K_, D_);
    const Eigen::Vector3d a0(und[0].x, und[0].y, 1), a2(und[2].x, und[2].y, 1), a1(und[1].x, und[1].y, 1),
        a3(und[3].x, und[3].y, 1);
    const Eigen::Vector3d centre = a0.cross(a2).cross(a1.cross(a3));
    if (std::fabs(centre.z()) > 1e-12) {
      const Eigen::Vector3d ray_U = T_U_C.linear() * (centre / centre.z());
      const double z_A = p_.table_z_m + cell_.T_M_A.translation().z();
      const double lambda = (z_A - T_U_C.translation().z()) / ray_U.z();
      if (lambda > 0 && std::isfinite(lambda)) {
        // upright robot: keep only the yaw of the marker
        const Eigen::Matrix3d R_U_M = T_U_A.linear() * cell_.T_M_A.linear().transpose();
        const Eigen::Vector3d x = R_U_M.col(0);
        const double yaw = std::atan2(x.y(), x.x());
        Eigen::Isometry3d T_U_M = Eigen::Isometry3d::Identity();
        T_U_M.linear() = quat_from_yaw(yaw).toRotationMatrix();
        const Eigen::Vector3d p_A = T_U_C.translation() + lambda * ray_U;
        T_U_M.translation() = p_A - T_U_M.linear() * cell_.T_M_A.translation();
        d.robot_U = T_U_M.translation();
        T_U_A = T_U_M * cell_.T_M_A;
      }
    }
  } else {
    d.robot_U = (T_U_A * cell_.T_M_A.inverse()).translation();
  }
  if (!p_.plane_constraint || d.robot_U.isZero()) d.robot_U = (T_U_A * cell_.T_M_A.inverse()).translation();
  d.detected = true;
  ++c_.detected;
  before_last_ = last_;
  last_ = Track{t, corners, T_U_A};
  return d;
}

}  // namespace tandem::vision

#include "marker_renderer.hpp"

#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>

namespace tandem::camera {
namespace {
constexpr double kTableTexM = 2.0;  // table texture covers [-0.2, 1.8] x [-1.8, 0.2] m
constexpr double kTableTexOrigin = -0.2;
constexpr int kTableTexPx = 2000;
constexpr float kBlack = 25.f, kWhite = 225.f, kOccluder = 70.f;
}  // namespace

MarkerRenderer::MarkerRenderer(const SceneParams& p) : p_(p), rng_(p.seed), noise_rng_(p.seed * 2654435761ULL + 1) {
  const int W = p.camera.width, H = p.camera.height, s = std::max(1, p.supersample);
  // one ray per sub-pixel, through the inverse of the distortion model
  std::vector<cv::Point2d> pix;
  pix.reserve(static_cast<size_t>(W) * H * s * s);
  for (int v = 0; v < H * s; ++v)
    for (int u = 0; u < W * s; ++u) pix.emplace_back((u + 0.5) / s - 0.5, (v + 0.5) / s - 0.5);
  std::vector<cv::Point2d> und;
  cv::undistortPoints(pix, und, cv::Mat(p.camera.K), p.camera.distortion, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 20, 1e-10));
  rays_ = cv::Mat(H * s, W * s, CV_64FC2);
  std::memcpy(rays_.data, und.data(), und.size() * sizeof(cv::Point2d));
  pix.clear();
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) pix.emplace_back(u, v);
  cv::undistortPoints(pix, und, cv::Mat(p.camera.K), p.camera.distortion, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 20, 1e-10));
  rays1_ = cv::Mat(H, W, CV_64FC2);
  std::memcpy(rays1_.data, und.data(), und.size() * sizeof(cv::Point2d));

  auto dict = cv::aruco::getPredefinedDictionary(p.dictionary);
  cv::aruco::drawMarker(dict, p.marker_id, dict->markerSize + 2, marker_img_, 1);

  // table: smooth blotches and grain, seeded
  cv::Mat noise(kTableTexPx / 20, kTableTexPx / 20, CV_32F);
  for (int i = 0; i < noise.rows; ++i)
    for (int j = 0; j < noise.cols; ++j) noise.at<float>(i, j) = static_cast<float>(rng_.uniform(-1, 1));
  cv::resize(noise, table_tex_, cv::Size(kTableTexPx, kTableTexPx), 0, 0, cv::INTER_CUBIC);
  cv::Mat grain(kTableTexPx, kTableTexPx, CV_32F);
  for (int i = 0; i < grain.rows; ++i)
    for (int j = 0; j < grain.cols; ++j) grain.at<float>(i, j) = static_cast<float>(rng_.normal(1.0));
  cv::GaussianBlur(grain, grain, cv::Size(0, 0), 1.5);
  table_tex_ = 120.f + 25.f * table_tex_ + 6.f * grain;
  // wood-like stripes
  for (int i = 0; i < table_tex_.rows; ++i) {
    float* row = table_tex_.ptr<float>(i);
    for (int j = 0; j < table_tex_.cols; ++j)
      row[j] += 8.f * static_cast<float>(std::sin(j * 0.05 + 3 * std::sin(i * 0.004)));
  }

  gain_ = cv::Mat(H, W, CV_32F);
  const double r_max = std::hypot(W / 2.0, H / 2.0);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const double r = std::hypot(u - W / 2.0, v - H / 2.0) / r_max;
      gain_.at<float>(v, u) =
          static_cast<float>(p.ambient * (1 - p.vignetting * r * r) * (1 + p.gradient * (u / double(W) - 0.5)));
    }
}

std::vector<cv::Point3d> MarkerRenderer::marker_corners() const {
  const double h = p_.marker_side_m / 2;
  return {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
}

std::vector<cv::Point2d> MarkerRenderer::project(const Eigen::Isometry3d& T_C_A,
                                                 const std::vector<cv::Point3d>& pts) const {
  cv::Matx33d R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = T_C_A.linear()(i, j);
  cv::Vec3d rvec, tvec(T_C_A.translation().x(), T_C_A.translation().y(), T_C_A.translation().z());
  cv::Rodrigues(R, rvec);
  std::vector<cv::Point2d> out;
  cv::projectPoints(pts, rvec, tvec, cv::Mat(p_.camera.K), p_.camera.distortion, out);
  return out;
}

double MarkerRenderer::table_albedo(double x, double y) const {
  const double u = (x - kTableTexOrigin) / kTableTexM * kTableTexPx,
               v = (-y - kTableTexOrigin) / kTableTexM * kTableTexPx;
  const int iu = static_cast<int>(std::floor(u)), iv = static_cast<int>(std::floor(v));
  if (iu < 0 || iv < 0 || iu + 1 >= table_tex_.cols || iv + 1 >= table_tex_.rows)
    return 60.0;  // floor beyond the table
  const double fu = u - iu, fv = v - iv;
  const float* r0 = table_tex_.ptr<float>(iv);
  const float* r1 = table_tex_.ptr<float>(iv + 1);
  return (1 - fv) * ((1 - fu) * r0[iu] + fu * r0[iu + 1]) + fv * ((1 - fu) * r1[iu] + fu * r1[iu + 1]);
}

namespace {
// Inverse of the plane-to-normalised-image homography [r1 r2 t] of plane z=0 of frame P in C.
Eigen::Matrix3d plane_from_image(const Eigen::Isometry3d& T_C_P) {
  Eigen::Matrix3d H;
  H.col(0) = T_C_P.linear().col(0);
  H.col(1) = T_C_P.linear().col(1);
  H.col(2) = T_C_P.translation();
  return H.inverse();
}
}  // namespace

double MarkerRenderer::plate_value(const Eigen::Matrix3d& Hm, const Eigen::Vector3d& r, Occluder occ) const {
  const Eigen::Vector3d q = Hm * r;
  if (q.z() <= 0) return -1;  // behind the camera
  const double a = q.x() / q.z(), b = q.y() / q.z();
  if (!p_.board.empty()) {
    const double hw = p_.board_width_m / 2, hh = p_.board_height_m / 2;
    if (std::fabs(a) >= hw || std::fabs(b) >= hh) return -1;
    const int col = std::min(p_.board.cols - 1, static_cast<int>((a + hw) / p_.board_width_m * p_.board.cols));
    const int row = std::min(p_.board.rows - 1, static_cast<int>((hh - b) / p_.board_height_m * p_.board.rows));
    return p_.board.at<uint8_t>(row, col) > 127 ? kWhite : kBlack;
  }
  const double half_plate = p_.plate_side_m / 2, half_marker = p_.marker_side_m / 2;
  if (std::fabs(a) > half_plate || std::fabs(b) > half_plate) return -1;
  if (occ == Occluder::Full) return kOccluder;
  // the corner occluder covers the marker's top-right corner: x, y > +0.15 side
  if (occ == Occluder::Corner && a > 0.15 * p_.marker_side_m && b > 0.15 * p_.marker_side_m) return kOccluder;
  if (std::fabs(a) >= half_marker || std::fabs(b) >= half_marker) return kWhite;
  // marker image rows run from the top (+y in A) down
  const int cells = marker_img_.cols;
  const int col = std::min(cells - 1, static_cast<int>((a + half_marker) / p_.marker_side_m * cells));
  const int row = std::min(cells - 1, static_cast<int>((half_marker - b) / p_.marker_side_m * cells));
  return marker_img_.at<uint8_t>(row, col) ? kWhite : kBlack;
}

cv::Rect MarkerRenderer::plate_box(const Eigen::Isometry3d& T_C_A) const {
  const double hx = (p_.board.empty() ? p_.plate_side_m : p_.board_width_m) / 2 * 1.1;
  const double hy = (p_.board.empty() ? p_.plate_side_m : p_.board_height_m) / 2 * 1.1;
  std::vector<cv::Point3d> c = {{-hx, hy, 0}, {hx, hy, 0}, {hx, -hy, 0}, {-hx, -hy, 0}};
  for (const auto& p : c)
    if ((T_C_A * Eigen::Vector3d(p.x, p.y, p.z)).z() <= 0.01) return cv::Rect(0, 0, p_.camera.width, p_.camera.height);
  const auto px = project(T_C_A, c);
  std::vector<cv::Point2f> pf(px.begin(), px.end());
  cv::Rect box = cv::boundingRect(pf);
  box.x -= 3;
  box.y -= 3;
  box.width += 6;
  box.height += 6;
  return box & cv::Rect(0, 0, p_.camera.width, p_.camera.height);
}

void MarkerRenderer::accumulate(const Eigen::Isometry3d& T_C_U, const std::optional<Eigen::Isometry3d>& T_C_A,
                                Occluder occ, const cv::Rect& box, cv::Mat& acc) const {
  // The table is smooth: one sample per pixel. Where the plate can be (box), every sub-pixel
  // is traced against the plate first, for sharp, anti-aliased marker edges.
  const int s = std::max(1, p_.supersample);
  const Eigen::Isometry3d T_C_T = T_C_U * Eigen::Translation3d(0, 0, p_.table_z_m);
  const Eigen::Matrix3d Ht = plane_from_image(T_C_T);
  auto table = [&](const cv::Vec2d& ray) {
    const Eigen::Vector3d q = Ht * Eigen::Vector3d(ray[0], ray[1], 1.0);
    return q.z() > 0 ? table_albedo(q.x() / q.z(), q.y() / q.z()) : 60.0;
  };
  const bool marker_visible =
      T_C_A && T_C_A->translation().z() > 0 && T_C_A->linear().col(2).dot(T_C_A->translation()) < 0;
  const Eigen::Matrix3d Hm = T_C_A ? plane_from_image(*T_C_A) : Eigen::Matrix3d::Zero();
  for (int v = 0; v < acc.rows; ++v) {
    const cv::Vec2d* ray = rays1_.ptr<cv::Vec2d>(v);
    float* out = acc.ptr<float>(v);
    const bool row_in_box = marker_visible && v >= box.y && v < box.y + box.height;
    for (int u = 0; u < acc.cols; ++u) {
      if (row_in_box && u >= box.x && u < box.x + box.width) {
        double sum = 0;
        for (int sv = 0; sv < s; ++sv) {
          const cv::Vec2d* sub = rays_.ptr<cv::Vec2d>(v * s + sv) + u * s;
          for (int su = 0; su < s; ++su) {
            const double pv = plate_value(Hm, Eigen::Vector3d(sub[su][0], sub[su][1], 1.0), occ);
            sum += pv >= 0 ? pv : table(sub[su]);
          }
        }
        out[u] += static_cast<float>(sum / (s * s));
      } else {
        out[u] += static_cast<float>(table(ray[u]));
      }
    }
  }
}

cv::Mat MarkerRenderer::render(const FrameRequest& f) {
  const int W = p_.camera.width, H = p_.camera.height;
  cv::Mat acc = cv::Mat::zeros(H, W, CV_32F);
  int steps = 1;
  if (f.T_C_A && f.T_C_A_start && f.T_C_A_end) {
    // as many sub-exposures as the marker's corners move in pixels (up to 8)
    const auto c = marker_corners();
    const auto a = project(*f.T_C_A_start, c), b = project(*f.T_C_A_end, c);
    double px = 0;
    for (size_t i = 0; i < a.size(); ++i) px = std::max(px, std::hypot(a[i].x - b[i].x, a[i].y - b[i].y));
    steps = std::clamp(static_cast<int>(std::ceil(px)), 1, 8);
  }
  for (int k = 0; k < steps; ++k) {
    std::optional<Eigen::Isometry3d> T = f.T_C_A;
    if (steps > 1) {
      const double w = (k + 0.5) / steps;
      Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
      m.translation() = (1 - w) * f.T_C_A_start->translation() + w * f.T_C_A_end->translation();
      m.linear() = Eigen::Quaterniond(f.T_C_A_start->linear())
                       .slerp(w, Eigen::Quaterniond(f.T_C_A_end->linear()))
                       .toRotationMatrix();
      T = m;
    }
    accumulate(f.T_C_U, T, f.occluder, T ? plate_box(*T) : cv::Rect(), acc);
  }
  acc /= static_cast<float>(steps);
  // illumination, then read noise and shot noise (cv::RNG: fast, and seeded like the rest)
  cv::Mat lit = acc.mul(gain_);
  cv::Mat n1(H, W, CV_32F), n2(H, W, CV_32F), shot;
  noise_rng_.fill(n1, cv::RNG::NORMAL, 0.0, p_.read_noise_dn);
  noise_rng_.fill(n2, cv::RNG::NORMAL, 0.0, p_.shot_noise);
  cv::sqrt(cv::max(lit, 0.0), shot);
  cv::Mat noisy = lit + n1 + shot.mul(n2);
  cv::Mat out;
  noisy.convertTo(out, CV_8U);  // rounds and saturates
  return out;
}

}  // namespace tandem::camera

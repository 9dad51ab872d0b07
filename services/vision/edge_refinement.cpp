#include "edge_refinement.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <vector>

namespace tandem::vision {
namespace {

double sample(const cv::Mat& g, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= g.cols || y0 + 1 >= g.rows) return -1;
  const double fx = x - x0, fy = y - y0;
  const uint8_t* r0 = g.ptr<uint8_t>(y0);
  const uint8_t* r1 = g.ptr<uint8_t>(y0 + 1);
  return (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) + fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]);
}

// Line a*x + b*y = c (a^2 + b^2 = 1) through points, least squares (total).
bool fit_line(const std::vector<cv::Point2d>& pts, cv::Vec3d& line) {
  if (pts.size() < 5) return false;
  cv::Vec4f l;
  std::vector<cv::Point2f> f(pts.begin(), pts.end());
  cv::fitLine(f, l, cv::DIST_L2, 0, 1e-6, 1e-6);
  const double a = -l[1], b = l[0];
  line = cv::Vec3d(a, b, a * l[2] + b * l[3]);
  return true;
}

}  // namespace

bool refine_corners_by_edges(const cv::Mat& gray, std::array<cv::Point2f, 4>& corners, const cv::Mat& K,
                             const cv::Mat& D) {
  const cv::Point2d centre =
      (cv::Point2d(corners[0]) + cv::Point2d(corners[1]) + cv::Point2d(corners[2]) + cv::Point2d(corners[3])) / 4;
  std::array<cv::Vec3d, 4> lines;
  const double fx = K.at<double>(0, 0), fy = K.at<double>(1, 1), cx = K.at<double>(0, 2), cy = K.at<double>(1, 2);
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d a = corners[k], b = corners[(k + 1) % 4];
    const cv::Point2d d = b - a;
    const double len = cv::norm(d);
    if (len < 12) return false;
    cv::Point2d n(-d.y / len, d.x / len);
    if (n.dot((a + b) / 2 - centre) < 0) n = -n;  // pointing out of the marker
    // sample the gradient across the edge, away from the corners (their blur bends the edge)
    const int samples = std::max(8, static_cast<int>(len * 0.7));
    const double reach = std::clamp(len / 14.0, 1.5, 4.0);  // less than half a code cell
    std::vector<cv::Point2d> pts;
    for (int i = 0; i < samples; ++i) {
      const double t = 0.15 + 0.7 * (i + 0.5) / samples;
      const cv::Point2d p = a + t * d;
      constexpr double step = 0.25;
      const int m = static_cast<int>(reach / step);
      std::vector<double> prof;
      for (int j = -m; j <= m; ++j) prof.push_back(sample(gray, p.x + j * step * n.x, p.y + j * step * n.y));
      if (*std::min_element(prof.begin(), prof.end()) < 0) continue;
      int best = -1;
      double best_g = 0;
      for (size_t j = 1; j + 1 < prof.size(); ++j) {
        const double g = prof[j + 1] - prof[j - 1];  // dark inside, bright outside: positive
        if (g > best_g) {
          best_g = g;
          best = static_cast<int>(j);
        }
      }
      if (best <= 1 || best + 2 >= static_cast<int>(prof.size())) continue;
      const double gm = prof[best] - prof[best - 2], g0 = best_g, gp = prof[best + 2] - prof[best];
      const double denom = gm - 2 * g0 + gp;
      const double off = std::fabs(denom) > 1e-9 ? 0.5 * (gm - gp) / denom : 0;
      if (std::fabs(off) > 1) continue;
      const double s = (best - m + off) * step;
      pts.push_back(p + s * n);
    }
    if (static_cast<int>(pts.size()) < samples / 2) return false;
    std::vector<cv::Point2d> und;
    cv::undistortPoints(pts, und, K, D, cv::noArray(), K);  // straight lines again, in pixels
    if (!fit_line(und, lines[k])) return false;
  }
  std::array<cv::Point2f, 4> out;
  for (int k = 0; k < 4; ++k) {
    const cv::Vec3d& l1 = lines[(k + 3) % 4];  // side ending at corner k
    const cv::Vec3d& l2 = lines[k];            // side starting at corner k
    const double det = l1[0] * l2[1] - l1[1] * l2[0];
    if (std::fabs(det) < 1e-6) return false;
    const double x = (l1[2] * l2[1] - l1[1] * l2[2]) / det, y = (l1[0] * l2[2] - l1[2] * l2[0]) / det;
    // back into the distorted image
    std::vector<cv::Point3d> ray = {{(x - cx) / fx, (y - cy) / fy, 1.0}};
    std::vector<cv::Point2d> img;
    cv::projectPoints(ray, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D, img);
    if (cv::norm(img[0] - cv::Point2d(corners[k])) > 1.5) return false;  // implausible: keep sub-pixel corners
    out[k] = cv::Point2f(static_cast<float>(img[0].x), static_cast<float>(img[0].y));
  }
  corners = out;
  return true;
}

}  // namespace tandem::vision

#include "path.hpp"

#include <algorithm>
#include <cmath>

namespace tandem::sim {

PathPose Path::end_pose() const {
  if (segs_.empty()) return {x0_, y0_, yaw0_, 0};
  PathPose p = at(total_);
  return p;
}

Path& Path::line(double length) {
  PathPose e = end_pose();
  segs_.push_back({total_, length, 0, 0, e.x, e.y, e.yaw});
  total_ += length;
  return *this;
}

Path& Path::arc(double radius, double angle) {
  PathPose e = end_pose();
  segs_.push_back({total_, radius * std::fabs(angle), radius, angle, e.x, e.y, e.yaw});
  total_ += radius * std::fabs(angle);
  return *this;
}

PathPose Path::at(double s) const {
  if (segs_.empty()) return {x0_, y0_, yaw0_, 0};
  s = std::clamp(s, 0.0, total_);
  auto it = std::upper_bound(segs_.begin(), segs_.end(), s, [](double v, const Segment& g) { return v < g.s0; });
  const Segment& g = *(it == segs_.begin() ? it : std::prev(it));
  double u = std::min(s - g.s0, g.length);
  if (g.radius == 0) return {g.x + u * std::cos(g.yaw), g.y + u * std::sin(g.yaw), g.yaw, 0};
  double dir = g.angle > 0 ? 1.0 : -1.0;
  double k = dir / g.radius;
  double dyaw = u * k;
  // centre of the circle is to the left (dir>0) or right of the start heading
  double cx = g.x - dir * g.radius * std::sin(g.yaw);
  double cy = g.y + dir * g.radius * std::cos(g.yaw);
  double yaw = g.yaw + dyaw;
  return {cx + dir * g.radius * std::sin(yaw), cy - dir * g.radius * std::cos(yaw), yaw, k};
}

Path Path::paper_dynamic(double x0, double y0) {
  Path p(x0, y0, 0.0);
  p.line(1.0).arc(0.25, -M_PI).line(1.0).arc(0.25, M_PI).line(0.6);
  return p;
}

Path Path::figure_eight(double cx, double cy, double radius) {
  Path p(cx, cy, M_PI / 2);
  p.arc(radius, -2 * M_PI).arc(radius, 2 * M_PI);
  return p;
}

}  // namespace tandem::sim

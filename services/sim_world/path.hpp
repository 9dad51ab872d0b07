#pragma once
// Scripted paths for the simulated robot: chains of straight lines and circular arcs,
// parameterised by arc length s (m). Pure geometry.
#include <vector>

namespace tandem::sim {

struct PathPose {
  double x, y, yaw;  // m, m, rad in U
  double curvature;  // 1/m, positive = turning left
};

class Path {
 public:
  Path(double x0, double y0, double yaw0) : x0_(x0), y0_(y0), yaw0_(yaw0) {}
  Path& line(double length);
  // radius > 0; angle > 0 turns left (counter-clockwise), < 0 right.
  Path& arc(double radius, double angle);

  double length() const { return total_; }
  PathPose at(double s) const;  // s clamped to [0, length()]

  // The paper's dynamic path (Sect. 5.3): lines and U-turns within the 1.6 m table.
  static Path paper_dynamic(double x0, double y0);
  static Path figure_eight(double cx, double cy, double radius);

 private:
  struct Segment {
    double s0, length, radius, angle;  // radius 0: line
    double x, y, yaw;                  // start pose
  };
  PathPose end_pose() const;
  double x0_, y0_, yaw0_;
  double total_ = 0;
  std::vector<Segment> segs_;
};

}  // namespace tandem::sim

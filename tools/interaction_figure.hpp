#pragma once
// The paper's Figs. 2-3: a point (the mobile robot, simplified) moving vertically, then
// horizontally, past the planar two-link arm; the interaction mode from d_rel (eq. 1). The same
// InteractionController as the arm_control service, on the two-link model, with the joint-level
// arm simulator; the point brakes when told to stop, as the robot does.
#include "arm_control/interaction_controller.hpp"

#include <Eigen/Core>

#include <string>
#include <vector>

namespace tandem {

struct InteractionSample {
  double t_s;
  Eigen::Vector2d point, ee;
  arm_control::Mode mode;
  double d_rel;
  bool stop;
};

struct InteractionRun {
  std::string name;
  arm_control::InteractionParams params;
  std::vector<InteractionSample> samples;
};

// direction: "vertical" (x = 0.7 m, y from -1.5 to 1.5 m) or "horizontal" (y = 0.5 m, x from
// -1.5 to 1.5 m), at 0.1 m/s, past a two-link arm (0.6 m + 0.5 m) at the origin.
InteractionRun run_interaction_figure(const std::string& direction);
// t_s,point_x,point_y,ee_x,ee_y,mode,d_rel,stop
void write_csv(const InteractionRun& r, const std::string& path);

}  // namespace tandem

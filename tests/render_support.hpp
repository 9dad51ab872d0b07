#pragma once
// Scenes for tests that render through the camera service's MarkerRenderer.
#include "calibration.hpp"
#include "camera/marker_renderer.hpp"

#include <tandem/camera_model.hpp>

namespace tandem::test {

// The sim profile's camera: 640x480, f = 600 px, mild barrel distortion.
inline CameraIntrinsics sim_camera() {
  CameraIntrinsics c;
  c.K = cv::Matx33d(600, 0, 320, 0, 600, 240, 0, 0, 1);
  c.distortion = {-0.12, 0.05, 0.0004, -0.0003, 0.0};
  return c;
}

// The sim camera looking at a calibration board (instead of the marker) centred on A.
inline camera::SceneParams board_scene(const CalibrationTarget& t) {
  camera::SceneParams sp;
  sp.camera = sim_camera();
  sp.board = draw_target(t, 80);
  sp.board_width_m = t.squares_x * t.square_m;
  sp.board_height_m = t.squares_y * t.square_m;
  return sp;
}

}  // namespace tandem::test

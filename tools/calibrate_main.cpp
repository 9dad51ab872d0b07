// tandem_calibrate: camera intrinsics from ChArUco (preferred) or chessboard views, from a folder
// of images or a live camera; writes OpenCV FileStorage YAML with the reprojection error.
#include "calibration.hpp"

#include <tandem/cell_geometry.hpp>

#include <tandem/cli.hpp>

#include <CLI/CLI.hpp>

#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"Calibrate a camera from ChArUco or chessboard views"};
  tandem::CalibrationTarget target;
  std::string images, camera, out, dict = "DICT_5X5_250", kind = "charuco";
  int frames = 25;
  app.add_option("--target", kind, "charuco | chessboard")
      ->capture_default_str()
      ->check(CLI::IsMember({"charuco", "chessboard"}));
  app.add_option("--squares-x", target.squares_x, "squares along x (>= 3)")
      ->capture_default_str()
      ->check(tandem::cli::integer_in(3, 100));
  app.add_option("--squares-y", target.squares_y, "squares along y (>= 3)")
      ->capture_default_str()
      ->check(tandem::cli::integer_in(3, 100));
  app.add_option("--square", target.square_m, "square side (m)")
      ->capture_default_str()
      ->check(tandem::cli::positive_number());
  app.add_option("--marker", target.marker_m, "ChArUco marker side (m), smaller than --square")
      ->capture_default_str()
      ->check(tandem::cli::positive_number());
  app.add_option("--dict", dict, "ChArUco dictionary")->capture_default_str();
  app.add_option("--images", images, "folder of images");
  app.add_option("--camera", camera, "live camera (V4L2 device or video file)");
  app.add_option("--frames", frames, "views to take from a live camera")
      ->capture_default_str()
      ->check(tandem::cli::integer_in(4, 10000));
  bool force = false;
  app.add_flag("--force", force, "write the calibration even if it looks implausible");
  app.add_option("--out", out, "output calibration YAML")->required();
  tandem::cli::parse(app, argc, argv);
  target.charuco = kind == "charuco";
  if (target.charuco && target.marker_m >= target.square_m) {
    std::cerr << "tandem calibrate: --marker " << target.marker_m << " must be smaller than --square "
              << target.square_m << " (the marker sits inside a white square)\n";
    return 2;
  }
  target.dictionary = tandem::dictionary_by_name(dict);
  if (target.dictionary < 0) {
    std::cerr << "tandem calibrate: unknown dictionary '" << dict << "'\n";
    return 2;
  }
  if (images.empty() == camera.empty()) {
    std::cerr << "tandem calibrate: give exactly one of --images or --camera\n";
    return 2;
  }
  try {
    tandem::CalibrationResult r = images.empty() ? tandem::calibrate_from_camera(camera, frames, target)
                                                 : tandem::calibrate_from_folder(images, target);
    const std::vector<std::string> doubts = tandem::implausible(r);
    for (const auto& d : doubts) std::cerr << "tandem calibrate: implausible result: " << d << "\n";
    if (!doubts.empty() && !force) {
      std::cerr << "tandem calibrate: not written to " << out
                << " (take more views, with the board tilted and filling the image; --force writes it anyway)\n";
      return 1;
    }
    tandem::save_calibration(out, r.camera, r.rms_px, r.views);
    std::printf("calibrated from %d views: fx %.2f fy %.2f cx %.2f cy %.2f, RMS reprojection %.3f px -> %s\n", r.views,
                r.camera.fx(), r.camera.fy(), r.camera.cx(), r.camera.cy(), r.rms_px, out.c_str());
  } catch (const std::exception& e) {
    std::cerr << "tandem calibrate: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

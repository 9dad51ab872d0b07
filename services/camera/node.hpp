#pragma once
#include <tandem/node.hpp>

namespace tandem::camera {
// camera: renders (sim) or grabs (device, file) frames; publishes CAMERA_IMAGE.
NodeSpec camera_spec();
}  // namespace tandem::camera

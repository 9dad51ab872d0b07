#pragma once
// CAMERA_IMAGE <-> cv::Mat, with every size field checked against the data.
#include <tandem/image_t.hpp>

#include <opencv2/core.hpp>

#include <string>

namespace tandem::camera {

// GRAY8 (raw rows) or MJPEG (JPEG stream, quality 1-100).
image_t encode_image(const cv::Mat& gray, int64_t utime, int pixelformat, int jpeg_quality);
// An 8-bit grey image, or empty with `error` set (sizes that disagree, truncated JPEG, …).
cv::Mat decode_image(const image_t& m, std::string* error);

}  // namespace tandem::camera

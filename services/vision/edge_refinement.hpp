#pragma once
// Corner refinement from the marker's edges. cornerSubPix (CORNER_REFINE_SUBPIX) is pulled
// inwards on the L-shaped outer corners of a slightly blurred marker (about 0.12 px on the
// renderer's frames, 0.5 % of scale on a 50 px marker, i.e. 6 mm of depth at 1.2 m). Here each
// side's edge is located to sub-pixel precision along its normal at many points away from the
// corners, the points are undistorted, a line is fitted per side, and the corners are the
// intersections of neighbouring lines, distorted back into the image.
#include <opencv2/core.hpp>

#include <array>

namespace tandem::vision {

// Returns false (corners unchanged) when an edge cannot be measured well enough.
bool refine_corners_by_edges(const cv::Mat& gray, std::array<cv::Point2f, 4>& corners, const cv::Mat& K,
                             const cv::Mat& D);

}  // namespace tandem::vision

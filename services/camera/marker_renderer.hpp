#pragma once
// Renders what a camera sees of an ArUco marker on the robot's top plate over a textured table:
// true perspective through the configured intrinsics and lens distortion (per-pixel rays from
// the distortion model), supersampled edges, motion blur by integrating over the exposure,
// uneven lighting (vignetting, gradient), shot and read noise, and occluders. Pure and seeded;
// the accuracy tests render through this same class.
//
// What a frame costs: the table seen through the camera is traced once per camera pose (a fixed
// camera: once), and each frame re-traces only the region the plate can cover over the exposure,
// then adds noise from a fast generator. Where the CPU has AVX2 (checked at run time) the table's
// trace and the noise's normal deviates run eight pixels at a time. The set-up computes the rays
// of pixel centres; those of sub-pixels are computed for a row when a plate is first traced in it. render_full_frame()
// is the same model traced over every pixel of every sub-exposure with cv::RNG's noise: the reference the tests hold
// render() to and the benchmark's baseline.
#include "fast_normal.hpp"

#include <tandem/camera_model.hpp>
#include <tandem/rng.hpp>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <memory>
#include <optional>
#include <vector>

namespace tandem::camera {

struct SceneParams {
  CameraIntrinsics camera;
  int dictionary = 0;  // cv::aruco::PREDEFINED_DICTIONARY_NAME
  int marker_id = 1;
  double marker_side_m = 0.10;  // black square side
  double plate_side_m = 0.14;   // white top plate around it (quiet zone), square
  double table_z_m = 0.0;       // table plane in U
  int supersample = 2;          // per axis
  double exposure_s = 0.008;
  double read_noise_dn = 1.5;  // grey levels, white noise
  double shot_noise = 0.04;    // sigma = shot_noise * sqrt(intensity)
  double vignetting = 0.25;    // relative darkening at the image corner
  double gradient = 0.15;      // relative left-to-right illumination change
  double ambient = 1.0;        // overall gain
  uint64_t seed = 5;
  // Instead of the marker on its plate: a planar target image (e.g. a calibration board) of
  // board_width_m x board_height_m centred on A, facing +z.
  cv::Mat board;
  double board_width_m = 0, board_height_m = 0;
};

namespace detail {
void* alloc_huge(size_t bytes);
}
// A zeroed array on 2 MB pages where the kernel allows (madvise): for the table's texture and the
// sub-pixel rays, read at places far apart (4 kB pages would make most reads a TLB miss).
template <class T>
class HugeBuffer {
 public:
  HugeBuffer() = default;
  explicit HugeBuffer(size_t n, bool zeroed = true) : p_(static_cast<T*>(detail::alloc_huge(n * sizeof(T)))), n_(n) {
    if (zeroed) std::fill(p_.get(), p_.get() + n, T{});
  }
  T& operator[](size_t i) { return p_.get()[i]; }
  const T& operator[](size_t i) const { return p_.get()[i]; }
  T* data() { return p_.get(); }
  const T* data() const { return p_.get(); }
  size_t size() const { return n_; }

 private:
  struct Free {
    void operator()(T* p) const { std::free(p); }
  };
  std::unique_ptr<T, Free> p_;
  size_t n_ = 0;
};

// The undistorted normalised coordinates of a grid of s x s points per pixel (pixel centres for
// s = 1; sub-pixel centres at (i + 0.5) / s - 0.5): CV_64FC2, (height * s) x (width * s).
cv::Mat undistorted_grid(const CameraIntrinsics& c, int s);
// The same for the grid rows [v0, v1) only, into out's rows 0 to v1 - v0 (the grid's width and type).
void undistort_rows(const CameraIntrinsics& c, int s, int v0, int v1, cv::Mat& out);

enum class Occluder { None, Full, Corner };

// What render() traced: the ctest of the renderer benchmark checks its paths with these.
struct RenderStats {
  int64_t frames = 0;
  int64_t background_renders = 0;  // frames whose table was traced anew (the camera had moved)
  int64_t region_pixels = 0;       // plate-region pixels traced, summed over frames and sub-exposures
  cv::Rect last_region;            // the last frame's plate region (empty: no plate in view)
};

struct FrameRequest {
  Eigen::Isometry3d T_C_U;                                  // world (table) into camera
  std::optional<Eigen::Isometry3d> T_C_A;                   // marker at mid-exposure; nothing: no robot in view
  std::optional<Eigen::Isometry3d> T_C_A_start, T_C_A_end;  // over the exposure, for motion blur
  Occluder occluder = Occluder::None;
};

class MarkerRenderer {
 public:
  explicit MarkerRenderer(const SceneParams& p);
  // An 8-bit grey image of the camera's size.
  cv::Mat render(const FrameRequest& f);
  // The same into out (CV_8U, the camera's size; e.g. over a message's pixels).
  void render_into(const FrameRequest& f, cv::Mat out);
  // The same image model, every pixel traced in every sub-exposure, noise from cv::RNG.
  cv::Mat render_full_frame(const FrameRequest& f);
  const RenderStats& stats() const { return stats_; }
  const SceneParams& params() const { return p_; }
  // The marker's corners in A (m): TL, TR, BR, BL as OpenCV's detector orders them.
  std::vector<cv::Point3d> marker_corners() const;
  // Projects points in C with the camera model (tests' ground truth).
  std::vector<cv::Point2d> project(const Eigen::Isometry3d& T_C_A, const std::vector<cv::Point3d>& pts_A) const;

 private:
  // The marker's pose in each sub-exposure (one: no motion blur; nothing: no robot in view).
  std::vector<std::optional<Eigen::Isometry3d>> exposure_poses(const FrameRequest& f) const;
  // Traces the table at each pixel centre for this camera pose, unless it is the last one's
  // (G: table_homography() of the pose), into background_ and background_lit_.
  void update_background(const Eigen::Isometry3d& T_C_U, const std::array<float, 9>& G);
  // texels_from_image() in float, row-major
  std::array<float, 9> table_homography(const Eigen::Isometry3d& T_C_U) const;
  // The table at the pixel centres u0..u1 of row v for G: albedo (albedo[0] is pixel u0's) and
  // albedo times the illumination (lit).
  void trace_table(const std::array<float, 9>& G, int v, int u0, int u1, float* albedo, float* lit) const;
  void add_plate_region(const Eigen::Isometry3d& T_C_U, const std::optional<Eigen::Isometry3d>& T_C_A, Occluder occ,
                        const cv::Rect& region, cv::Mat& acc) const;
  void accumulate(const Eigen::Isometry3d& T_C_U, const std::optional<Eigen::Isometry3d>& T_C_A, Occluder occ,
                  const cv::Rect& plate_box, cv::Mat& acc) const;
  double plate_value(const Eigen::Matrix3d& Hm, const Eigen::Vector3d& r, Occluder occ) const;
  double plate_value_at(double a, double b, Occluder occ) const;  // at a point of the plate (m, in A)
  cv::Rect plate_box(const Eigen::Isometry3d& T_C_A) const;
  double table_albedo(double x, double y) const;  // at a point of the table plane (m)
  double texel(double u, double v) const;         // bilinear, at texel coordinates
  // texel coordinates from normalised image coordinates, for this camera pose
  Eigen::Matrix3d texels_from_image(const Eigen::Isometry3d& T_C_U) const;
  double table_through(const Eigen::Matrix3d& G, double x, double y) const;  // the table along a ray
  // how far (m, on the plate) a sub-pixel may lie from its pixel's centre, bounded over the plate
  double subsample_reach(const Eigen::Isometry3d& T_C_A) const;
  // 1 where a sub-exposure's plate may cover a pixel of `region` (CV_8U, region-sized)
  cv::Mat plate_mask(const Eigen::Isometry3d& T_C_A, const cv::Rect& region) const;
  // the sub-pixel rays of the pixel rows [v0, v1), computed on first use
  void ensure_subpixel_rays(int v0, int v1);
  const cv::Vec2d* subpixel_rays(int u, int v) const {
    const int s = std::max(1, p_.supersample);
    return rays_.ptr<cv::Vec2d>(v) + static_cast<ptrdiff_t>(u) * s * s;
  }
  SceneParams p_;
  Rng rng_;
  cv::RNG noise_rng_;
  // CV_64FC2, the undistorted normalised coordinates of the sub-pixels, a row per pixel row: pixel
  // u's s x s side by side from u * s * s (for s = 2 one cache line, what a pixel's trace reads)
  cv::Mat rays_;  // over rays_memory_, computed rows as rays_done_ says
  HugeBuffer<cv::Vec2d> rays_memory_;
  std::vector<uint8_t> rays_done_;  // per pixel row: its sub-pixel rows of rays_ are computed
  cv::Mat rays1_;                   // CV_64FC2, one ray per pixel centre
  cv::Mat ray_x_, ray_y_;           // CV_32F, the same as two planes (the background's loop)
  cv::Mat marker_img_;              // CV_8U marker with its black border, one pixel per cell sub-square
  HugeBuffer<uint16_t> table_;      // the table's albedo (1/256 grey), 1 texel = 1 mm, row-major
  cv::Mat gain_;                    // CV_32F illumination per output pixel
  uint64_t noise_seed_;
  RenderStats stats_;
  std::optional<Eigen::Matrix4d> background_pose_;  // T_C_U the background was traced for and kept
  std::optional<Eigen::Matrix4d> last_pose_;        // the last frame's T_C_U
  cv::Mat background_;                              // CV_32F table albedo at each pixel centre
  cv::Mat background_lit_;                          // ... times the illumination
};

}  // namespace tandem::camera

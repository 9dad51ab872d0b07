#include "node.hpp"

#include "frame_grabber.hpp"

#include "image_codec.hpp"
#include "marker_renderer.hpp"

#include <tandem/arm_state_t.hpp>
#include <tandem/cell_geometry.hpp>
#include <tandem/channels.hpp>
#include <tandem/frames.hpp>
#include <tandem/input_checks.hpp>
#include <tandem/pose_history.hpp>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>  // the CAP_ constants only: the capture is media()'s

#include <optional>

namespace tandem::camera {
namespace {

struct Occlusion {
  double start_s, duration_s;
  Occluder kind;
};
struct Window {
  double start_s, duration_s;
  bool contains(double s) const { return s >= start_s && s < start_s + duration_s; }
};

class CameraNode : public Node {
 public:
  CameraNode(const Config& c, const Config& profile) : cell_(parse_cell(profile.section("cell"))) {
    source_ = c.choice("source", {"sim", "device", "file"},
                       "sim: rendered; device: a V4L2 camera read on its own thread; file: a video, frame by frame at "
                       "rate_hz (also in simulated time)");
    device_ = c.string("device", "V4L2 device path or video file (source: device, file)", std::string("/dev/video0"));
    if (source_ == "device" || c.describing()) {
      Config d = c.section("capture", "The real camera's mode (source: device); unset values leave the driver's.");
      grab_.device = device_;
      grab_.width = static_cast<int>(d.integer("width", 0, 16384, {"px", "frame width (0: the driver's)"}, 0));
      grab_.height = static_cast<int>(d.integer("height", 0, 16384, {"px", "frame height (0: the driver's)"}, 0));
      grab_.fourcc =
          d.string("fourcc", "USB pixel format, 4 characters such as MJPG or YUYV (\"\": the driver's)", std::string());
      d.check(grab_.fourcc.empty() || grab_.fourcc.size() == 4, "fourcc", "must be 4 characters or empty");
      grab_.fps = d.number("fps", 0, 1000, {"Hz", "the camera's frame rate (0: the driver's)"}, 0);
      grab_.exposure = d.number("exposure", -1, 1e6,
                                {"1", "manual exposure in the driver's units (V4L2: often 100 µs); -1: automatic"}, -1);
      grab_.reopen_s =
          d.number("reopen_s", 0.05, 60, {"s", "a lost or missing camera is opened again this often"}, 1.0);
      d.finish();
    }
    period_ = from_seconds(
        1.0 / c.number("rate_hz", 0.1, 1000, {"Hz", "frame rate (sim, file; a device's is capture.fps)"}, 30));
    format_ = c.choice("encoding", {"gray8", "mjpeg"}, "CAMERA_IMAGE pixel format", std::string("gray8")) == "mjpeg"
                  ? int{image_t::MJPEG}
                  : int{image_t::GRAY8};
    jpeg_quality_ = static_cast<int>(c.integer("jpeg_quality", 1, 100, {"1", "JPEG quality (encoding: mjpeg)"}, 90));
    Config r = c.section("render", "The simulated camera's image (source: sim).");
    SceneParams sp;
    sp.camera = cell_.camera;
    sp.dictionary = cell_.marker.dictionary;
    sp.marker_id = cell_.marker.id;
    sp.marker_side_m = cell_.marker.side_m;
    sp.plate_side_m = cell_.marker.plate_side_m;
    sp.supersample =
        static_cast<int>(r.integer("supersample", 1, 4, {"1", "samples per pixel along each axis (anti-aliasing)"}, 2));
    sp.exposure_s = r.number("exposure_s", 0, 0.1, {"s", "exposure time (motion blur)"}, 0.008);
    sp.read_noise_dn = r.number("read_noise_dn", 0, 50, {"DN", "read noise sigma, in grey levels"}, 1.5);
    sp.shot_noise = r.number("shot_noise", 0, 5, {"1", "shot noise: sigma = this * sqrt(intensity)"}, 0.04);
    sp.vignetting = r.number("vignetting", 0, 0.9, {"1", "relative darkening at the image corner"}, 0.25);
    sp.gradient = r.number("gradient", -0.9, 0.9, {"1", "relative left-to-right illumination change"}, 0.15);
    sp.ambient = r.number("ambient", 0.05, 2, {"1", "overall gain"}, 1.0);
    sp.seed = static_cast<uint64_t>(r.integer("seed", 0, INT64_MAX, {"1", "random seed of the noise"}, 33));
    r.finish();
    for (const Config& o : c.sections("occlusions", "the marker covered, s after start (Sect. 5.3)")) {
      const auto kind = o.choice("kind", {"full", "corner"}, "the whole marker or one corner covered") == "full"
                            ? Occluder::Full
                            : Occluder::Corner;
      occlusions_.push_back({o.number("start_s", 0, 1e6, {"s", "start, after start"}),
                             o.number("duration_s", 0, 1e6, {"s", "length of the cover"}), kind});
    }
    // the camera freezes: no frames at all (a stuck driver, an unplugged cable)
    for (const Config& f : c.sections("freezes", "windows without any frame, s after start"))
      freezes_.push_back(
          {f.number("start_s", 0, 1e6, {"s", "start, after start"}), f.number("duration_s", 0, 1e6, {"s", "length"})});
    if (source_ == "sim") renderer_.emplace(sp);
  }

  void start(NodeContext& ctx) override {
    ctx.advertise(channel::kCameraImage);
    if (format_ == image_t::MJPEG) {
      // the JPEG encoder is the video and image module's: loaded now, so that its ~0.1 s is not
      // the first frame's (a missing module: ERROR now, then each frame's failure on STATUS)
      try {
        media();
      } catch (const std::exception& e) {
        ctx.status().set_state(status_t::ERROR, e.what());
      }
    }
    if (source_ == "device") {
      // the reader thread blocks on the camera, never the host: frames come in through the fd seam
      grabber_.emplace(grab_);
      ctx.watch_fd(grabber_->fd(), [this, &ctx](Utime) { take_frame(ctx); });
      ctx.every(kMicrosPerSecond / 2, [this, &ctx](Utime) { report_grabber(ctx); });
      return;
    }
    if (source_ == "file") {
      open_file(ctx);
      ctx.every(period_, [this, &ctx](Utime t) { grab(ctx, t); });
      return;
    }
    ctx.subscribe<pose_t>(channel::kGroundTruth, [this, &ctx](const pose_t& m) {
      if (!gt_check_.accept(m, ctx.now(), ctx.status())) return;
      if (!first_gt_) first_gt_ = m.utime;
      gt_ = m;
    });
    ctx.subscribe<arm_state_t>(channel::kArmState, [this, &ctx](const arm_state_t& m) {
      if (!all_finite(m.ee_position) || !all_finite(m.ee_orientation))
        return ctx.status().drop_bad_input("ARM_STATE: non-finite value");
      push_checked(arm_, arm_gate_, m.utime, make_isometry(vec3(m.ee_position), quat_from_wxyz(m.ee_orientation)),
                   ctx.now(), ctx.status());
    });
    ctx.every(period_, [this, &ctx](Utime) { render(ctx); });
  }

 private:
  Occluder occluder_at(Utime t) const {
    const double s = to_seconds(t - *first_gt_);
    for (const auto& o : occlusions_)
      if (Window{o.start_s, o.duration_s}.contains(s)) return o.kind;
    return Occluder::None;
  }
  bool frozen_at(Utime t) const {
    for (const auto& f : freezes_)
      if (f.contains(to_seconds(t - *first_gt_))) return true;
    return false;
  }

  void render(NodeContext& ctx) {
    if (!gt_) return ctx.status().count("waiting_for_ground_truth");
    // The frame's instant: the newest ground truth, or on the arm the newest ARM_STATE before it
    // (the arm's pose is known only up to there, and vision interpolates it at this instant).
    Utime t = gt_->utime;
    if (cell_.camera_on_arm) {
      if (arm_.empty()) return ctx.status().count("waiting_for_arm_state");
      t = std::min(t, arm_.newest());
    }
    // one frame per instant: no new ground truth since the last frame (its clock stalled)
    if (t == last_frame_utime_) return ctx.status().count("no_new_ground_truth");
    last_frame_utime_ = t;
    if (frozen_at(t)) return ctx.status().set("frozen_frames", ++frozen_);
    // camera pose at an instant: fixed, or the arm's end-effector then (relative motion blurs)
    auto camera_at = [&](Utime when) -> std::optional<Eigen::Isometry3d> {
      if (!cell_.camera_on_arm) return cell_.T_U_C;
      const auto T_U_E = arm_.at(when);
      if (!T_U_E) return std::nullopt;
      return *T_U_E * cell_.T_E_C;
    };
    const auto T_U_C = camera_at(t);
    if (!T_U_C) return ctx.status().count("waiting_for_arm_state");
    const Eigen::Isometry3d T_C_U = T_U_C->inverse();
    const double half = renderer_->params().exposure_s / 2;
    const double since_gt = to_seconds(t - gt_->utime);  // <= 0: a few ms before the newest truth
    auto robot_at = [&](double dt) {
      const double d = since_gt + dt;
      const double yaw = yaw_of(quat_from_wxyz(gt_->orientation)) + gt_->angular_velocity[2] * d;
      const Eigen::Vector3d p = vec3(gt_->position) + vec3(gt_->velocity) * d;
      const Eigen::Isometry3d T_C = camera_at(t + from_seconds(dt)).value_or(*T_U_C).inverse();
      return T_C * make_isometry(p, quat_from_yaw(yaw)) * cell_.T_M_A;
    };
    FrameRequest f;
    f.T_C_U = T_C_U;
    f.T_C_A = robot_at(0);
    f.T_C_A_start = robot_at(-half);
    f.T_C_A_end = robot_at(half);
    f.occluder = occluder_at(t);
    // the image refers to the middle of its exposure; raw, rendered into the message
    if (format_ == image_t::GRAY8) {
      image_t m = gray8_image(t, cell_.camera.width, cell_.camera.height);
      renderer_->render_into(f, gray8_pixels(m));
      ctx.publish(channel::kCameraImage, m);
    } else {
      ctx.publish(channel::kCameraImage, encode_image(renderer_->render(f), t, format_, jpeg_quality_));
    }
    ctx.status().set("occluded_frames", occluded_ += (f.occluder != Occluder::None));
  }

  void take_frame(NodeContext& ctx) {
    if (auto f = grabber_->take())
      ctx.publish(channel::kCameraImage, encode_image(f->gray, f->utime, format_, jpeg_quality_));
    report_grabber(ctx);
  }

  void report_grabber(NodeContext& ctx) {
    const FrameGrabber::Health h = grabber_->health();
    ctx.status().set("device_opened", h.opened);
    ctx.status().set("device_lost", h.lost);
    ctx.status().set("frames_overwritten", h.overwritten);  // the host was late for a frame
    const double silent_s = h.last_frame > 0 ? to_seconds(ctx.now() - h.last_frame) : 0;
    std::string fault;
    int8_t state = status_t::DEGRADED;
    if (!h.open && h.opened == 0) {
      state = h.error.empty() ? status_t::DEGRADED : status_t::ERROR;
      fault = h.error.empty() ? "opening " + device_ : h.error;
    } else if (!h.open) {
      fault = h.error;
    } else if (!h.mode_error.empty()) {
      fault = h.mode_error;
    } else if (silent_s > std::max(1.0, 10 * to_seconds(period_)) || (h.last_frame == 0 && h.opened > 0)) {
      fault = h.last_frame == 0 ? "open, no frame yet" : "no frame for " + std::to_string(silent_s) + " s";
    }
    // a handler failure the host reported still shows at the next heartbeat (StatusCounters::fail)
    ctx.status().set_state(fault.empty() ? status_t::OK : state, fault);
  }

  // The video file, read frame by frame (a read returns at once). Without the video and image
  // module there is no capture: grab() asks again (media() looks for the module at most every
  // 5 s), so a module installed meanwhile starts the frames.
  void open_file(NodeContext& ctx) {
    try {
      capture_ = media().video_input();
      if (!capture_->open(device_, cv::CAP_ANY)) ctx.status().set_state(status_t::ERROR, "cannot open " + device_);
    } catch (const std::exception& e) {
      capture_.reset();
      ctx.status().set_state(status_t::ERROR, e.what());
    }
  }

  void grab(NodeContext& ctx, Utime t) {
    cv::Mat frame, gray;
    if (!capture_) open_file(ctx);
    if (!capture_ || !capture_->is_opened() || !capture_->read(frame) || frame.empty())
      return ctx.status().count("grab_failed");
    if (frame.channels() == 3)
      cv::cvtColor(frame, gray, cv::COLOR_BGR2GRAY);
    else
      gray = frame;
    ctx.publish(channel::kCameraImage, encode_image(gray, t, format_, jpeg_quality_));
  }

  CellGeometry cell_;
  std::string source_, device_;
  Utime period_;
  int format_, jpeg_quality_;
  std::vector<Occlusion> occlusions_;
  std::vector<Window> freezes_;
  std::optional<MarkerRenderer> renderer_;
  std::unique_ptr<VideoInput> capture_;  // source: file
  GrabberSettings grab_;                 // source: device
  std::optional<FrameGrabber> grabber_;
  PoseStreamCheck gt_check_{channel::kGroundTruth};
  std::optional<pose_t> gt_;
  PoseHistory arm_{2.0};
  UtimeGate arm_gate_{channel::kArmState};
  std::optional<Utime> first_gt_;
  int64_t occluded_ = 0, frozen_ = 0;
  Utime last_frame_utime_ = 0;
};

}  // namespace

NodeSpec camera_spec() {
  return {"camera", [](const Config& c, const Config& profile) { return std::make_unique<CameraNode>(c, profile); }};
}

}  // namespace tandem::camera

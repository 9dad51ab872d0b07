#pragma once
// A real camera read on its own thread. cv::VideoCapture::read blocks for a frame period (and
// for seconds when a camera hangs or is unplugged), which would stall every timer and message of
// the service's host; here the host's thread only takes the newest frame when the grabber's
// eventfd says one is waiting (NodeContext::watch_fd). A device that fails is closed and opened
// again every `reopen_s`, so a camera plugged back in resumes by itself.
#include <tandem/time.hpp>

#include "media.hpp"

#include <opencv2/core.hpp>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

namespace tandem::camera {

struct GrabberSettings {
  std::string device;    // a V4L2 path (/dev/video0, /dev/v4l/by-id/…) or a video file
  int width = 0;         // px; 0: the mode the driver opens in
  int height = 0;        // px
  std::string fourcc;    // the USB format, e.g. "MJPG" or "YUYV"; empty: the driver's
  double fps = 0;        // the camera's frame rate; 0: the driver's
  double exposure = -1;  // the driver's exposure value (V4L2 units, often 100 µs); < 0: automatic
  double reopen_s = 1.0;
};

class FrameGrabber {
 public:
  struct Frame {
    cv::Mat gray;  // 8-bit, one channel
    Utime utime;   // wall clock when the read returned (the frame's end of transfer)
  };
  struct Health {
    bool open = false;
    std::string error;       // why the device is not delivering ("" while it is)
    std::string mode_error;  // the mode the camera took instead of the configured one ("": as configured)
    Utime last_frame = 0;    // wall clock of the newest frame (0: none since start)
    int64_t opened = 0, lost = 0, frames = 0, overwritten = 0;
  };

  explicit FrameGrabber(GrabberSettings settings);  // starts the thread; throws if no eventfd
  ~FrameGrabber();                                  // stops and joins it
  FrameGrabber(const FrameGrabber&) = delete;
  FrameGrabber& operator=(const FrameGrabber&) = delete;

  // Readable when a frame (or a change of health) waits.
  int fd() const { return event_fd_; }
  // On the host's thread, when fd() is readable: the newest frame, if one waits.
  std::optional<Frame> take();
  Health health() const;

 private:
  void run();
  bool open_device(VideoInput& cap);
  void signal();
  void set_error(const std::string& why, bool lost);

  const GrabberSettings s_;
  int event_fd_ = -1;
  mutable std::mutex mu_;
  std::condition_variable wake_;
  std::optional<Frame> mailbox_;
  Health health_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace tandem::camera

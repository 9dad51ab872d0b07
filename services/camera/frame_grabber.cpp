#include "frame_grabber.hpp"

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>  // the CAP_ constants only: the capture is media()'s

#include <sys/eventfd.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <stdexcept>

namespace tandem::camera {

FrameGrabber::FrameGrabber(GrabberSettings settings) : s_(std::move(settings)) {
  event_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (event_fd_ < 0) throw std::runtime_error(std::string("camera: eventfd: ") + std::strerror(errno));
  thread_ = std::thread([this] { run(); });
}

FrameGrabber::~FrameGrabber() {
  {
    // under the lock: a wake-up between the thread's check of stop_ and its wait is not lost
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  wake_.notify_all();
  // a read in progress returns within a frame period, or the driver's timeout for a hung camera
  if (thread_.joinable()) thread_.join();
  ::close(event_fd_);
}

void FrameGrabber::signal() {
  const uint64_t one = 1;
  // the counter only saturates after 2^64 - 2 frames; EAGAIN then still leaves it readable
  [[maybe_unused]] const ssize_t n = ::write(event_fd_, &one, sizeof one);
}

std::optional<FrameGrabber::Frame> FrameGrabber::take() {
  uint64_t count;
  [[maybe_unused]] const ssize_t n = ::read(event_fd_, &count, sizeof count);  // clears it
  std::lock_guard<std::mutex> lock(mu_);
  std::optional<Frame> f = std::move(mailbox_);
  mailbox_.reset();
  return f;
}

FrameGrabber::Health FrameGrabber::health() const {
  std::lock_guard<std::mutex> lock(mu_);
  return health_;
}

void FrameGrabber::set_error(const std::string& why, bool lost) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    health_.open = false;
    health_.error = why;
    if (lost) ++health_.lost;
  }
  signal();
}

bool FrameGrabber::open_device(VideoInput& cap) {
  // a device path goes to V4L2 directly (OpenCV would try GStreamer first); a file to any backend
  const bool v4l2 = s_.device.rfind("/dev/", 0) == 0;
  // a path that is not there is not handed to OpenCV: for a file it would probe every backend on
  // every retry (GStreamer among them, which leaks a little each time)
  struct stat st {};
  if (::stat(s_.device.c_str(), &st) != 0) return false;
  if (!cap.open(s_.device, v4l2 ? cv::CAP_V4L2 : cv::CAP_ANY)) return false;
  if (!s_.fourcc.empty()) {
    const std::string f = s_.fourcc + "    ";
    cap.set(cv::CAP_PROP_FOURCC, fourcc(f[0], f[1], f[2], f[3]));
  }
  if (s_.width > 0) cap.set(cv::CAP_PROP_FRAME_WIDTH, s_.width);
  if (s_.height > 0) cap.set(cv::CAP_PROP_FRAME_HEIGHT, s_.height);
  if (s_.fps > 0) cap.set(cv::CAP_PROP_FPS, s_.fps);
  // UVC cameras keep their controls across opens: automatic is set, not left as found
  if (s_.exposure >= 0) {
    cap.set(cv::CAP_PROP_AUTO_EXPOSURE, 1);  // V4L2: 1 = manual
    cap.set(cv::CAP_PROP_EXPOSURE, s_.exposure);
  } else if (v4l2) {
    cap.set(cv::CAP_PROP_AUTO_EXPOSURE, 3);  // V4L2: 3 = aperture priority (automatic)
  }
  // a mode the camera refused shows here, not later as every frame dropped by vision
  const int w = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_WIDTH)),
            h = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_HEIGHT));
  std::lock_guard<std::mutex> lock(mu_);
  health_.mode_error.clear();
  if ((s_.width > 0 && w != s_.width) || (s_.height > 0 && h != s_.height))
    health_.mode_error = "camera took " + std::to_string(w) + "x" + std::to_string(h) + ", not the configured " +
                         std::to_string(s_.width) + "x" + std::to_string(s_.height);
  return true;
}

void FrameGrabber::run() {
  std::unique_ptr<VideoInput> input;  // from the video and image module, once it is loaded
  cv::Mat frame, gray;
  while (!stop_) {
    if (!input || !input->is_opened()) {
      std::string why = "cannot open " + s_.device;
      bool opened = false;
      try {
        if (!input) input = media().video_input();
        opened = open_device(*input);
      } catch (const std::exception& e) {
        why = e.what();  // no module: said on STATUS, tried again like a device that is not there
      }
      if (!opened) {
        set_error(why, false);
        std::unique_lock<std::mutex> lock(mu_);
        wake_.wait_for(lock, std::chrono::duration<double>(s_.reopen_s), [this] { return stop_.load(); });
        continue;
      }
      std::lock_guard<std::mutex> lock(mu_);
      health_.open = true;
      health_.error.clear();
      ++health_.opened;
    }
    VideoInput& cap = *input;
    if (!cap.read(frame) || frame.empty()) {
      // unplugged, a driver error, or a video file at its end: closed, opened again later
      cap.release();
      set_error("lost " + s_.device + " (read failed); opening it again every " + std::to_string(s_.reopen_s) + " s",
                true);
      std::unique_lock<std::mutex> lock(mu_);
      wake_.wait_for(lock, std::chrono::duration<double>(s_.reopen_s), [this] { return stop_.load(); });
      continue;
    }
    const Utime t = wall_utime();
    if (frame.channels() == 3)
      cv::cvtColor(frame, gray, cv::COLOR_BGR2GRAY);
    else if (frame.channels() == 4)
      cv::cvtColor(frame, gray, cv::COLOR_BGRA2GRAY);
    else
      frame.copyTo(gray);
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (mailbox_) ++health_.overwritten;  // the host did not take the previous one in time
      mailbox_ = Frame{gray.clone(), t};
      ++health_.frames;
      health_.last_frame = t;
    }
    signal();
    // a video file reads as fast as it decodes: pace it at its own rate, as a camera would be
    if (s_.device.rfind("/dev/", 0) != 0) {
      const double fps = s_.fps > 0 ? s_.fps : 30.0;
      std::unique_lock<std::mutex> lock(mu_);
      wake_.wait_for(lock, std::chrono::duration<double>(1.0 / fps), [this] { return stop_.load(); });
    }
  }
}

}  // namespace tandem::camera

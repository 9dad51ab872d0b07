#pragma once
// OpenCV's video capture and image codecs (videoio, imgcodecs) behind a module that is loaded on
// first use. Debian's builds of those two libraries pull in GStreamer, FFmpeg and GDAL, ~240
// shared libraries that cost every program linking them ~0.1 s at each start (tandem replay,
// sim, config, report, vision, …), while only a camera reading a device or a video file, and
// JPEG images, use them. The module, tandem_media.so, sits beside the executables (build/bin,
// libexec/tandem); the environment variable TANDEM_MEDIA_MODULE names another file.
#include <opencv2/core.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace tandem::camera {

// The part of cv::VideoCapture tandem uses; properties are cv::CAP_PROP_*, api a cv::CAP_* backend.
class VideoInput {
 public:
  virtual ~VideoInput() = default;
  virtual bool open(const std::string& source, int api) = 0;
  virtual bool is_opened() const = 0;
  virtual bool read(cv::Mat& frame) = 0;
  virtual bool set(int property, double value) = 0;
  virtual double get(int property) const = 0;
  virtual void release() = 0;
};

class Media {
 public:
  virtual ~Media() = default;
  virtual std::unique_ptr<VideoInput> video_input() const = 0;
  // cv::imencode and cv::imdecode (either may throw cv::Exception)
  virtual bool encode(const std::string& ext, const cv::Mat& image, std::vector<uint8_t>& out,
                      const std::vector<int>& params) const = 0;
  virtual cv::Mat decode(const std::vector<uint8_t>& data, int flags) const = 0;
};

// The module, loaded by the first call (thread-safe; it stays loaded). Throws std::runtime_error
// naming the file and the loader's reason when it cannot be loaded; calls within 5 s of a failure
// throw the same, later ones look for the module again.
const Media& media();
// Where media() looks: $TANDEM_MEDIA_MODULE (a path: a bare name would be searched for on the
// library path), else tandem_media.so in the executable's folder.
std::string media_module_path();
// The module at `path` (what media() does, without keeping it or a failure); throws as media() does.
// Changing the interface above means renaming the module's entry (tandem_media_instance_v1).
const Media& load_media_module(const std::string& path);

// The four characters of a video format as OpenCV's int (cv::VideoWriter::fourcc, without videoio).
constexpr int fourcc(char c1, char c2, char c3, char c4) {
  return (c1 & 255) + ((c2 & 255) << 8) + ((c3 & 255) << 16) + ((c4 & 255) << 24);
}

}  // namespace tandem::camera

// tandem_media.so: OpenCV's videoio and imgcodecs behind media.hpp's interface, loaded by
// camera::media() on first use so that programs which never read a video or a JPEG do not load
// them (and their ~240 libraries) at start.
#include "media.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

namespace tandem::camera {
namespace {

class CvVideoInput final : public VideoInput {
 public:
  bool open(const std::string& source, int api) override { return cap_.open(source, api); }
  bool is_opened() const override { return cap_.isOpened(); }
  bool read(cv::Mat& frame) override { return cap_.read(frame); }
  bool set(int property, double value) override { return cap_.set(property, value); }
  double get(int property) const override { return cap_.get(property); }
  void release() override { cap_.release(); }

 private:
  cv::VideoCapture cap_;
};

class CvMedia final : public Media {
 public:
  std::unique_ptr<VideoInput> video_input() const override { return std::make_unique<CvVideoInput>(); }
  bool encode(const std::string& ext, const cv::Mat& image, std::vector<uint8_t>& out,
              const std::vector<int>& params) const override {
    return cv::imencode(ext, image, out, params);
  }
  cv::Mat decode(const std::vector<uint8_t>& data, int flags) const override { return cv::imdecode(data, flags); }
};

}  // namespace
}  // namespace tandem::camera

// _v1: media.hpp's interface; a change to it changes the name (media.cpp looks for this one)
extern "C" __attribute__((visibility("default"))) const tandem::camera::Media* tandem_media_instance_v1() {
  static const tandem::camera::CvMedia instance;
  return &instance;
}

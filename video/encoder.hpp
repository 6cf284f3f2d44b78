// H.264 MP4 through the Debian ffmpeg binary: raw BGR frames piped into
// `ffmpeg -f rawvideo ... -c:v libx264 -pix_fmt yuv420p`. The file is written as PATH.part.mp4
// and renamed into place by close(), so a half-written video never carries the final name.
#pragma once

#include <cstdio>
#include <opencv2/core.hpp>
#include <string>

namespace vhmmt::video {

struct EncoderConfig {
  double fps = 30.0;
  int crf = 20;                       ///< x264 quality (lower = better; 18-28 sensible)
  std::string preset = "veryfast";    ///< x264 speed preset
  std::string ffmpeg = "ffmpeg";      ///< the binary (PATH lookup)
};

class FfmpegWriter {
 public:
  /// Starts ffmpeg for width x height frames (both even). @throws std::invalid_argument for odd
  /// or non-positive sizes, std::runtime_error if ffmpeg cannot be started.
  FfmpegWriter(const std::string& path, int width, int height, const EncoderConfig& cfg = {});
  ~FfmpegWriter();  ///< not closed: ffmpeg is stopped and the partial file removed
  FfmpegWriter(const FfmpegWriter&) = delete;
  FfmpegWriter& operator=(const FfmpegWriter&) = delete;

  /// Appends a CV_8UC3 BGR frame of the configured size. @throws std::runtime_error if the
  /// size is wrong or the pipe broke (ffmpeg died).
  void write(const cv::Mat& bgr);
  /// Waits for ffmpeg and renames the file into place. @throws std::runtime_error naming the
  /// file and ffmpeg's exit status on failure.
  void close();
  int64_t frames() const { return frames_; }

 private:
  std::string path_, part_;
  int width_, height_;
  FILE* pipe_ = nullptr;
  int64_t frames_ = 0;
};

}  // namespace vhmmt::video

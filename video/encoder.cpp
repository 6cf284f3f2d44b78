#include "video/encoder.hpp"

#include <sys/wait.h>

#include <csignal>
#include <filesystem>
#include <stdexcept>

namespace vhmmt::video {
namespace fs = std::filesystem;

FfmpegWriter::FfmpegWriter(const std::string& path, int width, int height, const EncoderConfig& cfg)
    : path_(path), part_(path + ".part.mp4"), width_(width), height_(height) {
  if (width <= 0 || height <= 0 || width % 2 || height % 2)
    throw std::invalid_argument("video size " + std::to_string(width) + "x" + std::to_string(height) +
                                ": H.264 (yuv420p) needs positive even sizes");
  std::signal(SIGPIPE, SIG_IGN);  // a dead ffmpeg must show as a write error, not kill us
  const std::string cmd = cfg.ffmpeg + " -y -loglevel error -f rawvideo -pix_fmt bgr24 -s " + std::to_string(width) +
                          "x" + std::to_string(height) + " -r " + std::to_string(cfg.fps) +
                          " -i - -c:v libx264 -preset " + cfg.preset + " -crf " + std::to_string(cfg.crf) +
                          " -pix_fmt yuv420p -movflags +faststart '" + part_ + "'";
  pipe_ = popen(cmd.c_str(), "w");
  if (!pipe_) throw std::runtime_error("cannot start ffmpeg: " + cmd);
}

FfmpegWriter::~FfmpegWriter() {
  if (!pipe_) return;
  pclose(pipe_);
  std::error_code ec;
  fs::remove(part_, ec);
}

void FfmpegWriter::write(const cv::Mat& bgr) {
  if (!pipe_) throw std::runtime_error(path_ + ": write after close");
  if (bgr.type() != CV_8UC3 || bgr.cols != width_ || bgr.rows != height_)
    throw std::runtime_error(path_ + ": frame " + std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows) +
                             " does not match the video's " + std::to_string(width_) + "x" + std::to_string(height_));
  const cv::Mat c = bgr.isContinuous() ? bgr : bgr.clone();
  const size_t n = c.total() * 3;
  if (std::fwrite(c.data, 1, n, pipe_) != n) throw std::runtime_error(path_ + ": ffmpeg stopped accepting frames");
  ++frames_;
}

void FfmpegWriter::close() {
  if (!pipe_) return;
  const int st = pclose(pipe_);
  pipe_ = nullptr;
  if (!WIFEXITED(st) || WEXITSTATUS(st) != 0 || !fs::exists(part_))
    throw std::runtime_error(path_ + ": ffmpeg failed (status " + std::to_string(st) + ")");
  fs::rename(part_, path_);
}

}  // namespace vhmmt::video

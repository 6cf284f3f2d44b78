// The expert console: one composited BGR image per frame, after the paper's Fig. 1/2 setup —
// (a) the re-sliced preview (VH-MMT only; covered in conventional MMT like the paper's obscured
// laptop), (b) the delayed live ultrasound, (c) the delayed RGB stream, (d) a 3D view of the
// patient point cloud, the sweep box, the robot (commanded ghost and delayed measured) and the
// predicted probe plane. Overlays: red centring guides on the US images, delay, mode, force,
// follower/teleop state, time. Pure OpenCV software drawing (no GL).
//
// ConsoleRecorder writes the frames: a PNG every k-th frame and an MP4 via cv::VideoWriter
// (FFMPEG backend; 'avc1' = H.264 by default, 'mp4v' = MPEG-4 part 2 as fallback), both
// atomically (temp file + rename; the MP4 appears under its final name when close() returns).
#pragma once

#include "expert/sweep_volume.hpp"

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace vhmmt::expert {

enum class ConsoleMode { kMMT, kVHMMT };

/// Simple pinhole camera for the 3D panel, looking from eye_s at target_s (frame s, m), with s.z
/// as the up direction.
struct ConsoleCamera {
  Eigen::Vector3d eye_s{1.35, -0.85, 0.85};
  Eigen::Vector3d target_s{0.5, 0.0, 0.15};
  double vertical_fov_rad = 0.75;
  /// If true, target_s is replaced each frame by the centroid of the point cloud (or the robot).
  bool auto_target = false;
};

struct ConsoleConfig {
  int width = 1280, height = 720;
  /// Lateral offset (m) of the two red centring guides from the image centre line.
  double guide_half_spacing_m = 0.005;
  bool draw_centre_guides = true;
  cv::Scalar empty_colour{70, 45, 30};      ///< BGR of preview pixels outside the sweep (dark blue)
  cv::Scalar hatch_colour{110, 80, 60};     ///< hatching over the empty region
  int max_points_drawn = 20000;             ///< point cloud subsampling budget in the 3D panel
  ConsoleCamera camera;
};

/// Everything the console shows in one frame. Pointers may be null (panel shows "no signal").
/// Images: US as CV_8UC1 (or BGR), RGB as CV_8UC3 BGR; any size (letterboxed into the panel).
struct ConsoleInput {
  ConsoleMode mode = ConsoleMode::kVHMMT;
  bool mode_badge = true;       ///< the MMT / VH-MMT badge in the status bar (false: a run without a mode)
  double time_s = 0.0;          ///< simulated time
  double delay_e2f_s = 0.0;     ///< one-way communication delay, expert to follower
  double delay_f2e_s = 0.0;     ///< follower to expert
  double force_n = 0.0;         ///< force magnitude shown to the operator (haptic or measured)
  double measured_force_n = -1; ///< delayed measured probe force; < 0 = not shown
  std::string state;            ///< state machine state (e.g. "TELEOP", "INDEXING")
  std::string note;             ///< free text in the status bar

  const cv::Mat* preview = nullptr;       ///< re-sliced image (CV_8UC1)
  const cv::Mat* preview_mask = nullptr;  ///< 255 = covered, 0 = empty (same size)
  double preview_coverage = -1;           ///< fraction; < 0 = not shown
  const cv::Mat* live_us = nullptr;       ///< delayed live ultrasound
  double live_us_age_s = -1;              ///< age of the shown live frame; < 0 = not shown
  const cv::Mat* rgb = nullptr;           ///< delayed RGB stream
  /// Lateral pixel spacing of the US images (m), for the guides and the true aspect; 0 =
  /// guides at +-10 % width, square pixels.
  double us_spacing_lateral_m = 0.038 / 256;
  /// Axial pixel spacing of the US images (m): images are drawn at their true aspect
  /// (dz / dx = 0.88 for the default probe); 0 = square pixels.
  double us_spacing_axial_m = 0.050 / 384;

  const std::vector<Eigen::Vector3d>* points_s = nullptr;  ///< patient point cloud (s, m)
  std::vector<Eigen::Vector3d> robot_commanded_s;  ///< joint positions base..flange (s), ghost
  std::vector<Eigen::Vector3d> robot_measured_s;   ///< delayed measured joint positions (s)
  bool has_probe = false;
  Eigen::Isometry3d probe_sTu = Eigen::Isometry3d::Identity();  ///< predicted/commanded US plane
  ImageGeometry probe_geometry = ImageGeometry::defaultProbe();
  const VolumeGrid* sweep_box = nullptr;  ///< drawn as a wireframe if given
};

class ExpertConsole {
 public:
  /// Throws std::invalid_argument for sizes below 320 x 180.
  explicit ExpertConsole(const ConsoleConfig& config = {});
  /// Composes the console image (reused buffer; valid until the next call).
  const cv::Mat3b& compose(const ConsoleInput& in);
  const ConsoleConfig& config() const { return cfg_; }

  /// Panel rectangles in the console image (for tests and overlays).
  cv::Rect previewRect() const { return preview_rect_; }
  cv::Rect liveRect() const { return live_rect_; }
  cv::Rect rgbRect() const { return rgb_rect_; }
  cv::Rect viewRect() const { return view_rect_; }
  cv::Rect statusRect() const { return status_rect_; }

  /// Projects a point in s into 3D-panel pixel coordinates (relative to the console image);
  /// returns false if it is behind the camera.
  bool project(const Eigen::Vector3d& p_s, cv::Point2f* px) const;

 private:
  void drawUsPanel(const cv::Rect& r, const char* title, const cv::Mat* img, const cv::Mat* mask,
                   const ConsoleInput& in, bool is_preview);
  void drawRgbPanel(const ConsoleInput& in);
  void draw3dPanel(const ConsoleInput& in);
  void drawStatus(const ConsoleInput& in);
  void setCamera(const ConsoleInput& in);

  ConsoleConfig cfg_;
  cv::Mat3b canvas_;
  cv::Rect status_rect_, preview_rect_, live_rect_, rgb_rect_, view_rect_;
  // 3D camera (s -> camera), intrinsics
  Eigen::Matrix3d cRs_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d eye_s_ = Eigen::Vector3d::Zero();
  double focal_px_ = 1.0;
  cv::Mat3b scratch_;
};

struct RecorderConfig {
  std::string dir = "console";          ///< created if missing
  std::string video_name = "console.mp4";  ///< empty = no video
  std::string png_prefix = "console_";  ///< PNG files: <prefix><frame, 6 digits>.png
  int png_every = 30;                   ///< write a PNG every k-th frame (0 = none)
  double fps = 30.0;
  std::string fourcc = "avc1";          ///< tried first; falls back to "mp4v"
};

class ConsoleRecorder {
 public:
  /// Throws std::runtime_error naming the directory if it cannot be created.
  explicit ConsoleRecorder(const RecorderConfig& config);
  ~ConsoleRecorder();
  ConsoleRecorder(const ConsoleRecorder&) = delete;
  ConsoleRecorder& operator=(const ConsoleRecorder&) = delete;

  /// Appends one BGR frame (all frames must have the size of the first). Throws
  /// std::runtime_error naming the file on a write/rename failure or size change.
  void write(const cv::Mat& bgr);
  /// Finalises the video (rename into place). Idempotent.
  void close();

  int64_t frames() const { return frames_; }
  std::string videoPath() const;
  const std::vector<std::string>& pngPaths() const { return pngs_; }
  /// FourCC actually used ("" until the first frame).
  const std::string& fourccUsed() const { return fourcc_used_; }

 private:
  RecorderConfig cfg_;
  cv::VideoWriter writer_;
  std::string video_tmp_;
  std::string fourcc_used_;
  cv::Size size_;
  int64_t frames_ = 0;
  bool closed_ = false;
  std::vector<std::string> pngs_;
};

/// Writes an image atomically (imwrite to "<path>.tmp<pid>.<ext>" then rename). Throws
/// std::runtime_error naming the path.
void writeImageAtomic(const std::string& path, const cv::Mat& img);

}  // namespace vhmmt::expert

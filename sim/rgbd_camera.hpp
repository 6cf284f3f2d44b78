// RealSense-like RGB-D camera rendered offscreen from a MuJoCo model camera.
//
// Frames and conventions:
//  - r: the RGB-D camera frame, OpenCV convention: x right, y down, z forward (optical axis).
//    MuJoCo cameras look along their -z with y up, so wTr = wTc_mujoco * diag(1, -1, -1).
//  - Images are top-down (row 0 at the top), pixel centres at integer (u, v); intrinsics
//    fx = fy = (H/2) / tan(fovy/2), cx = W/2 - 1/2, cy = H/2 - 1/2 (MuJoCo's symmetric frustum).
//  - depth: metric distance along the optical axis z_r (m), 0 where there is no return.
//  - Depth noise (RealSense D400-like, seeded, deterministic): sigma(Z) = sigma0 + Z^2 s / (f B)
//    (stereo disparity error s at focal length f, baseline B), dropouts at grazing incidence,
//    beyond the range limits, and a small random fraction. Off switch: DepthNoiseConfig::enabled.
#pragma once

#include <mujoco/mujoco.h>

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "comm/time.hpp"
#include "sim/offscreen_renderer.hpp"

namespace vhmmt::sim {

struct CameraIntrinsics {
  int width = 0, height = 0;  ///< pixels
  double fx = 0, fy = 0;      ///< focal lengths (pixels)
  double cx = 0, cy = 0;      ///< principal point (pixels, pixel centres at integers)
  cv::Matx33d K() const { return {fx, 0, cx, 0, fy, cy, 0, 0, 1}; }
  /// Intrinsics of a MuJoCo camera with vertical field of view fovy_deg at width x height.
  static CameraIntrinsics fromFovy(double fovy_deg, int width, int height);
};

struct DepthNoiseConfig {
  bool enabled = true;
  uint64_t seed = 1;
  double sigma0_m = 0.0005;            ///< range-independent part
  double baseline_m = 0.050;           ///< stereo baseline (D435: 50 mm)
  double subpixel_disparity_px = 0.08; ///< RMS disparity error
  double sensor_focal_px = 385.0;      ///< stereo focal length of the real sensor (848 px wide IR ~ 425)
  double min_range_m = 0.105;          ///< closer: no return
  double max_range_m = 3.0;            ///< farther: no return; dropouts ramp up from 80 % of it
  double grazing_angle_deg = 75.0;     ///< incidence beyond this drops out, certainly at 90 deg
  double random_dropout = 0.002;       ///< fraction of pixels lost anyway
};

struct RgbdCameraConfig {
  std::string camera_name = "rgbd";  ///< MuJoCo camera in the model
  int width = 320, height = 240;     ///< software rendering: 320 x 240 by default
  /// Draw every geom opaque: MuJoCo writes no depth for transparent geoms (the gel block is
  /// translucent in the scene), while a real depth camera sees the phantom's surface.
  bool opaque = true;
  DepthNoiseConfig noise;
};

struct RgbdFrame {
  cv::Mat rgb;    ///< CV_8UC3, RGB byte order, top-down
  cv::Mat depth;  ///< CV_32F, metres along z_r, 0 = no return
  CameraIntrinsics intrinsics;
  Eigen::Isometry3d wTr = Eigen::Isometry3d::Identity();  ///< camera (OpenCV frame r) in world
  utime_t time_us = 0;
};

/// Ground-truth extrinsics wTr (OpenCV frame r in world) of MuJoCo camera `cam_id` for the
/// state in d, without a renderer.
Eigen::Isometry3d cameraWTr(const mjData* d, int cam_id);

class RgbdCamera {
 public:
  /// @throws std::invalid_argument if the model has no camera `cfg.camera_name`;
  ///         std::runtime_error if the GL context cannot be created.
  RgbdCamera(const mjModel* m, const RgbdCameraConfig& cfg = {});

  /// Renders RGB and depth of the current state (d must be forwarded: mj_forward / mj_step).
  /// The depth noise realisation is a function of (noise.seed, time_us): repeatable.
  void capture(const mjModel* m, mjData* d, utime_t time_us, RgbdFrame* out, bool want_rgb = true,
               bool want_depth = true);

  const CameraIntrinsics& intrinsics() const { return K_; }
  /// Ground-truth extrinsics: wTr of the camera (OpenCV frame) for the state in d.
  Eigen::Isometry3d wTr(const mjData* d) const;
  int cameraId() const { return cam_id_; }
  const RgbdCameraConfig& config() const { return cfg_; }
  OffscreenRenderer& renderer() { return renderer_; }

 private:
  RgbdCameraConfig cfg_;
  int cam_id_ = -1;
  CameraIntrinsics K_;
  OffscreenRenderer renderer_;
  std::vector<float> raw_depth_;
};

/// Applies the depth noise model in place to a metric depth image seen with intrinsics K.
void applyDepthNoise(cv::Mat& depth, const CameraIntrinsics& K, const DepthNoiseConfig& cfg, uint64_t key);

/// Back-projects a depth image to points in the camera frame r (m); pixels with depth 0 or above
/// max_depth_m are skipped. Every `stride`-th pixel in u and v. If rgb is given (CV_8UC3) and
/// colors non-null, the colours of the kept pixels are returned too.
std::vector<Eigen::Vector3f> depthToPointCloud(const cv::Mat& depth, const CameraIntrinsics& K, int stride = 1,
                                               double max_depth_m = 1e9, const cv::Mat* rgb = nullptr,
                                               std::vector<std::array<uint8_t, 3>>* colors = nullptr);

/// Writes points (and optional per-point colours, same count) as PLY, ASCII or binary little
/// endian; the header names `frame`, the frame the points are expressed in (and metres).
/// Atomic (temp file + rename). @throws std::runtime_error naming the path.
void savePly(const std::string& path, const std::vector<Eigen::Vector3f>& points,
             const std::vector<std::array<uint8_t, 3>>& colors = {}, bool binary = true,
             const std::string& frame = "camera frame r (x right, y down, z forward)");

}  // namespace vhmmt::sim

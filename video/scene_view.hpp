// The follower scene rendered offscreen (MuJoCo + OSMesa) from joint angles, through a camera
// preset, a model camera, or a camera path that moves between presets over time.
#pragma once

#include <mujoco/mujoco.h>

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "controllers/robot_api.hpp"
#include "sim/offscreen_renderer.hpp"

namespace vhmmt::video {

/// A free camera looking at `lookat_w` (world, m) from `distance_m`, azimuth and elevation in
/// degrees (MuJoCo's mjvCamera convention: elevation < 0 looks down).
struct CameraPose {
  Eigen::Vector3d lookat_w{0.35, 0.0, 0.25};
  double distance_m = 1.6;
  double azimuth_deg = 135.0;
  double elevation_deg = -25.0;
  std::string model_camera;  ///< non-empty: render through this MuJoCo camera instead (e.g. "rgbd")
};

/// Presets: overview, side, front, top, probe (close to the phantom: looks at `phantom_top_w`,
/// its top-face centre in the world), rgbd (the scene's RGB-D camera). @throws
/// vhmmt::ConfigError naming the preset and the known ones.
CameraPose cameraPreset(const std::string& name, const Eigen::Vector3d& phantom_top_w);
std::vector<std::string> cameraPresetNames();

/// Key frames "T:PRESET,T:PRESET,..." (T in s from the video start, increasing); the camera
/// moves linearly in lookat, distance, azimuth and elevation between them.
struct CameraPath {
  std::vector<std::pair<double, CameraPose>> keys;
  /// @throws vhmmt::ConfigError naming the option and the bad text.
  static CameraPath parse(const std::string& text, const Eigen::Vector3d& phantom_top_w);
  CameraPose at(double t_s) const;
};

class SceneView {
 public:
  /// Loads the scene MJCF (the scene.xml a run wrote next to its log). @throws
  /// std::runtime_error naming the file with MuJoCo's message.
  SceneView(const std::string& scene_xml, int width, int height);
  ~SceneView();
  SceneView(const SceneView&) = delete;
  SceneView& operator=(const SceneView&) = delete;

  /// Renders the scene with the arm at joint angles q (rad) as BGR (CV_8UC3, width x height).
  const cv::Mat& render(const ctrl::Vec7& q, const CameraPose& cam);
  int width() const { return renderer_->width(); }
  /// The phantom's top-face centre in the world (its body "phantom"), if the scene has one.
  std::optional<Eigen::Vector3d> phantomTop() const;
  int height() const { return renderer_->height(); }

 private:
  mjModel* m_ = nullptr;
  mjData* d_ = nullptr;
  std::unique_ptr<sim::OffscreenRenderer> renderer_;
  int qpos_adr_[7] = {};
  cv::Mat rgb_, bgr_;
};

}  // namespace vhmmt::video

// Headless offscreen rendering of a MuJoCo scene: an OSMesa context (no X, software GL) plus
// MuJoCo's mjvScene/mjrContext drawing into the offscreen framebuffer (mjFB_OFFSCREEN).
//
// One renderer per thread: the OSMesa context is made current on the calling thread by every
// render/read call. Movable, not copyable (it owns the GL context and MuJoCo's GL resources).
#pragma once

#include <mujoco/mujoco.h>

#include <cstdint>
#include <memory>
#include <vector>

namespace vhmmt::sim {

class OffscreenRenderer {
 public:
  /// Creates the GL context and MuJoCo rendering context for `m` at width x height pixels.
  /// If the model's offscreen buffer (<visual><global offwidth offheight>) is smaller, a copy of
  /// the model with a large enough buffer is used to create the context.
  /// @throws std::runtime_error if OSMesa or MuJoCo cannot provide the context.
  OffscreenRenderer(const mjModel* m, int width, int height, int max_geom = 2000);
  ~OffscreenRenderer();
  OffscreenRenderer(OffscreenRenderer&& o) noexcept;
  OffscreenRenderer& operator=(OffscreenRenderer&& o) noexcept;
  OffscreenRenderer(const OffscreenRenderer&) = delete;
  OffscreenRenderer& operator=(const OffscreenRenderer&) = delete;

  /// Updates the scene from (m, d) seen by `cam` and renders it into the offscreen buffer.
  void render(const mjModel* m, mjData* d, mjvCamera* cam);
  /// Renders through the model camera `cam_id` (mjCAMERA_FIXED). If opaque, every geom is drawn
  /// with alpha 1 (MuJoCo writes no depth for transparent geoms: a depth camera would see through).
  void renderCamera(const mjModel* m, mjData* d, int cam_id, bool opaque = false);
  /// The two halves of render(): update the abstract scene (edit scene() in between), then draw.
  void updateScene(const mjModel* m, mjData* d, mjvCamera* cam);
  void draw();

  /// Reads the last render: rgb (3 bytes per pixel, RGB, rows top-down) and/or the raw depth
  /// buffer (values in [0, 1], rows top-down). Null pointers skip that channel.
  void read(uint8_t* rgb, float* depth);

  /// Makes this renderer's GL context current on the calling thread.
  void makeCurrent();

  int width() const { return width_; }
  int height() const { return height_; }
  mjvOption& option() { return opt_; }
  mjvScene& scene() { return scn_; }

 private:
  void release();

  struct Gl;  // OSMesa context and its colour buffer
  std::unique_ptr<Gl> gl_;
  int width_ = 0, height_ = 0;
  bool valid_ = false;
  mjvScene scn_;
  mjrContext con_;
  mjvOption opt_;
  std::vector<uint8_t> rgb_tmp_;
  std::vector<float> depth_tmp_;
};

/// Metric depth (m, along the camera's optical axis) from a depth-buffer value z in [0, 1]:
/// n / (1 - z (1 - n/f)) with n = znear * extent, f = zfar * extent (MuJoCo 2.2.2, standard z).
inline double depthBufferToMetric(double z, double znear_m, double zfar_m) {
  return znear_m / (1.0 - z * (1.0 - znear_m / zfar_m));
}

}  // namespace vhmmt::sim

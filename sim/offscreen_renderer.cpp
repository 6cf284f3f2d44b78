#include "sim/offscreen_renderer.hpp"

#include <GL/osmesa.h>

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>

namespace vhmmt::sim {

struct OffscreenRenderer::Gl {
  OSMesaContext ctx = nullptr;
  std::vector<uint8_t> buffer;  // the context's default framebuffer (unused: we draw offscreen)
  int w = 0, h = 0;
  ~Gl() {
    if (ctx) OSMesaDestroyContext(ctx);
  }
  void makeCurrent() {
    if (!OSMesaMakeCurrent(ctx, buffer.data(), GL_UNSIGNED_BYTE, w, h))
      throw std::runtime_error("OffscreenRenderer: OSMesaMakeCurrent failed");
  }
};

OffscreenRenderer::OffscreenRenderer(const mjModel* m, int width, int height, int max_geom)
    : width_(width), height_(height) {
  if (!m) throw std::invalid_argument("OffscreenRenderer: null model");
  if (width < 1 || height < 1 || width > 8192 || height > 8192)
    throw std::invalid_argument("OffscreenRenderer: size " + std::to_string(width) + "x" +
                                std::to_string(height) + " must be in [1, 8192]");
  gl_ = std::make_unique<Gl>();
  // RGBA colour, 24-bit depth, 8-bit stencil; the context must be current before mjr_makeContext
  gl_->ctx = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
  if (!gl_->ctx) throw std::runtime_error("OffscreenRenderer: OSMesaCreateContextExt failed");
  gl_->w = width;
  gl_->h = height;
  gl_->buffer.assign(static_cast<size_t>(width) * height * 4, 0);
  gl_->makeCurrent();

  mjv_defaultScene(&scn_);
  mjv_defaultOption(&opt_);
  mjr_defaultContext(&con_);
  mjv_makeScene(m, &scn_, max_geom);
  // the offscreen buffer is sized from the model: enlarge a copy if needed
  if (m->vis.global.offwidth < width || m->vis.global.offheight < height) {
    mjModel* mc = mj_copyModel(nullptr, m);
    if (!mc) throw std::runtime_error("OffscreenRenderer: mj_copyModel failed");
    mc->vis.global.offwidth = std::max(width, m->vis.global.offwidth);
    mc->vis.global.offheight = std::max(height, m->vis.global.offheight);
    mjr_makeContext(mc, &con_, mjFONTSCALE_100);
    mj_deleteModel(mc);
  } else {
    mjr_makeContext(m, &con_, mjFONTSCALE_100);
  }
  mjr_setBuffer(mjFB_OFFSCREEN, &con_);
  if (con_.currentBuffer != mjFB_OFFSCREEN) {
    mjr_freeContext(&con_);
    mjv_freeScene(&scn_);
    throw std::runtime_error("OffscreenRenderer: MuJoCo offscreen framebuffer is not available");
  }
  rgb_tmp_.resize(static_cast<size_t>(width) * height * 3);
  depth_tmp_.resize(static_cast<size_t>(width) * height);
  valid_ = true;
}

void OffscreenRenderer::release() {
  if (valid_) {
    if (gl_) gl_->makeCurrent();
    mjr_freeContext(&con_);
    mjv_freeScene(&scn_);
    valid_ = false;
  }
  gl_.reset();
}

OffscreenRenderer::~OffscreenRenderer() {
  try {
    release();
  } catch (...) {
  }
}

OffscreenRenderer::OffscreenRenderer(OffscreenRenderer&& o) noexcept
    : gl_(std::move(o.gl_)), width_(o.width_), height_(o.height_), valid_(o.valid_), scn_(o.scn_),
      con_(o.con_), opt_(o.opt_), rgb_tmp_(std::move(o.rgb_tmp_)), depth_tmp_(std::move(o.depth_tmp_)) {
  o.valid_ = false;
}

OffscreenRenderer& OffscreenRenderer::operator=(OffscreenRenderer&& o) noexcept {
  if (this != &o) {
    try {
      release();
    } catch (...) {
    }
    gl_ = std::move(o.gl_);
    width_ = o.width_;
    height_ = o.height_;
    valid_ = o.valid_;
    scn_ = o.scn_;
    con_ = o.con_;
    opt_ = o.opt_;
    rgb_tmp_ = std::move(o.rgb_tmp_);
    depth_tmp_ = std::move(o.depth_tmp_);
    o.valid_ = false;
  }
  return *this;
}

void OffscreenRenderer::makeCurrent() {
  if (!valid_) throw std::logic_error("OffscreenRenderer: used after move");
  gl_->makeCurrent();
}

void OffscreenRenderer::updateScene(const mjModel* m, mjData* d, mjvCamera* cam) {
  if (!valid_) throw std::logic_error("OffscreenRenderer: used after move");
  mjv_updateScene(m, d, &opt_, nullptr, cam, mjCAT_ALL, &scn_);
}

void OffscreenRenderer::draw() {
  makeCurrent();
  mjr_setBuffer(mjFB_OFFSCREEN, &con_);
  const mjrRect vp = {0, 0, width_, height_};
  mjr_render(vp, &scn_, &con_);
}

void OffscreenRenderer::render(const mjModel* m, mjData* d, mjvCamera* cam) {
  updateScene(m, d, cam);
  draw();
}

void OffscreenRenderer::renderCamera(const mjModel* m, mjData* d, int cam_id, bool opaque) {
  if (cam_id < 0 || cam_id >= m->ncam)
    throw std::invalid_argument("OffscreenRenderer: camera id " + std::to_string(cam_id) + " out of range");
  mjvCamera cam;
  mjv_defaultCamera(&cam);
  cam.type = mjCAMERA_FIXED;
  cam.fixedcamid = cam_id;
  updateScene(m, d, &cam);
  if (opaque)
    for (int i = 0; i < scn_.ngeom; ++i) scn_.geoms[i].rgba[3] = 1.0f;
  draw();
}

void OffscreenRenderer::read(uint8_t* rgb, float* depth) {
  makeCurrent();
  const mjrRect vp = {0, 0, width_, height_};
  mjr_readPixels(rgb ? rgb_tmp_.data() : nullptr, depth ? depth_tmp_.data() : nullptr, vp, &con_);
  // OpenGL rows are bottom-up: flip to top-down
  const size_t W = static_cast<size_t>(width_);
  for (int r = 0; r < height_; ++r) {
    const size_t src = static_cast<size_t>(height_ - 1 - r) * W;
    const size_t dst = static_cast<size_t>(r) * W;
    if (rgb) std::memcpy(rgb + 3 * dst, rgb_tmp_.data() + 3 * src, 3 * W);
    if (depth) std::memcpy(depth + dst, depth_tmp_.data() + src, W * sizeof(float));
  }
}

}  // namespace vhmmt::sim

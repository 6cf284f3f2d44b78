#include "sim/rgbd_camera.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>

namespace vhmmt::sim {

namespace {

int findCamera(const mjModel* m, const std::string& name) {
  if (!m) throw std::invalid_argument("RgbdCamera: null model");
  const int id = mj_name2id(m, mjOBJ_CAMERA, name.c_str());
  if (id < 0) throw std::invalid_argument("RgbdCamera: the model has no camera named '" + name + "'");
  return id;
}

inline uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}


}  // namespace

CameraIntrinsics CameraIntrinsics::fromFovy(double fovy_deg, int width, int height) {
  if (!(fovy_deg > 0 && fovy_deg < 180) || width < 1 || height < 1)
    throw std::invalid_argument("CameraIntrinsics::fromFovy: fovy " + std::to_string(fovy_deg) + " deg, size " +
                                std::to_string(width) + "x" + std::to_string(height));
  CameraIntrinsics K;
  K.width = width;
  K.height = height;
  K.fy = 0.5 * height / std::tan(0.5 * fovy_deg * M_PI / 180.0);
  K.fx = K.fy;  // square pixels: MuJoCo widens the horizontal field with the aspect ratio
  K.cx = 0.5 * width - 0.5;
  K.cy = 0.5 * height - 0.5;
  return K;
}

RgbdCamera::RgbdCamera(const mjModel* m, const RgbdCameraConfig& cfg)
    : cfg_(cfg),
      cam_id_(findCamera(m, cfg.camera_name)),
      K_(CameraIntrinsics::fromFovy(m->cam_fovy[cam_id_], cfg.width, cfg.height)),
      renderer_(m, cfg.width, cfg.height) {
  raw_depth_.resize(static_cast<size_t>(cfg.width) * cfg.height);
}

Eigen::Isometry3d RgbdCamera::wTr(const mjData* d) const { return cameraWTr(d, cam_id_); }

Eigen::Isometry3d cameraWTr(const mjData* d, int cam_id) {
  Eigen::Isometry3d wTc = Eigen::Isometry3d::Identity();
  const mjtNum* R = d->cam_xmat + 9 * cam_id;  // row-major, columns = camera axes in world
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) wTc.linear()(r, c) = R[3 * r + c];
  wTc.translation() = Eigen::Vector3d(d->cam_xpos[3 * cam_id], d->cam_xpos[3 * cam_id + 1],
                                      d->cam_xpos[3 * cam_id + 2]);
  // MuJoCo camera (x right, y up, looks along -z) -> OpenCV (x right, y down, z forward)
  Eigen::Isometry3d cTr = Eigen::Isometry3d::Identity();
  cTr.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
  return wTc * cTr;
}

void RgbdCamera::capture(const mjModel* m, mjData* d, utime_t time_us, RgbdFrame* out, bool want_rgb,
                         bool want_depth) {
  if (!out) throw std::invalid_argument("RgbdCamera::capture: null frame");
  renderer_.renderCamera(m, d, cam_id_, cfg_.opaque);
  const int W = cfg_.width, H = cfg_.height;
  if (want_rgb) out->rgb.create(H, W, CV_8UC3);
  renderer_.read(want_rgb ? out->rgb.ptr<uint8_t>() : nullptr, want_depth ? raw_depth_.data() : nullptr);
  if (want_depth) {
    const double n = m->vis.map.znear * m->stat.extent;
    const double f = m->vis.map.zfar * m->stat.extent;
    const float a = static_cast<float>(1.0 - n / f), nf = static_cast<float>(n);
    out->depth.create(H, W, CV_32F);
    float* dst = out->depth.ptr<float>();
    const size_t N = raw_depth_.size();
    for (size_t k = 0; k < N; ++k) {
      const float z = raw_depth_[k];
      // the far plane (nothing drawn) gives no return
      dst[k] = z >= 1.0f ? 0.0f : nf / (1.0f - z * a);
    }
    if (cfg_.noise.enabled) applyDepthNoise(out->depth, K_, cfg_.noise, static_cast<uint64_t>(time_us));
  }
  out->intrinsics = K_;
  out->wTr = wTr(d);
  out->time_us = time_us;
}

namespace {

/// Standard normal table (deterministic, built once): a hash picks an entry per pixel.
const std::vector<float>& gaussTable() {
  static const std::vector<float> kGauss = [] {
    std::vector<float> g(1 << 16);
    for (size_t i = 0; i < g.size(); ++i) {
      const double u1 = (static_cast<double>(splitmix64(2 * i) >> 11) + 0.5) / 9007199254740992.0;
      const double u2 = (static_cast<double>(splitmix64(2 * i + 1) >> 11) + 0.5) / 9007199254740992.0;
      g[i] = static_cast<float>(std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2));
    }
    return g;
  }();
  return kGauss;
}

/// The noise model's constants in float: ranges (m), sigma0 (m), the quadratic range term (1/m)
/// and the drop-out rates.
struct DepthNoiseParams {
  float k_quad, sigma0, cos_graze, inv_cg, zmin, zmax, zfar0, far_slope, p_rand;
};

DepthNoiseParams depthNoiseParams(const DepthNoiseConfig& cfg) {
  DepthNoiseParams p;
  p.k_quad = static_cast<float>(cfg.subpixel_disparity_px / (cfg.sensor_focal_px * cfg.baseline_m));
  p.sigma0 = static_cast<float>(cfg.sigma0_m);
  p.cos_graze = static_cast<float>(std::cos(cfg.grazing_angle_deg * M_PI / 180.0));
  p.inv_cg = 1.0f / std::max(p.cos_graze, 1e-6f);
  p.zmin = static_cast<float>(cfg.min_range_m), p.zmax = static_cast<float>(cfg.max_range_m);
  p.zfar0 = 0.8f * p.zmax, p.far_slope = 0.5f / (0.2f * p.zmax);
  p.p_rand = static_cast<float>(cfg.random_dropout);
  return p;
}

/// Drop-out probability of pixel u of row c (clean depth Z = c[u] > 0, m) in row v of a W x H
/// image: range limits, grazing incidence, depth edges, random; xn/yn: normalised coordinates.
inline float dropProbability(const float* c, int u, int v, int W, int H, const float* xn,
                             const float* yn, const DepthNoiseParams& p) {
  const float Z = c[u];
  float p_drop = p.p_rand;
  if (Z < p.zmin || Z > p.zmax) p_drop = 1.0f;
  else if (Z > p.zfar0) p_drop += p.far_slope * (Z - p.zfar0);
  if (u > 0 && u + 1 < W && v > 0 && v + 1 < H) {
    const float zl = c[u - 1], zr = c[u + 1], zu = c[u - W], zd = c[u + W];
    if (zl > 0 && zr > 0 && zu > 0 && zd > 0) {
      // tangents from the neighbours' back-projections; normal = du x dv; ray = (xn, yn, 1)
      const float du0 = xn[u + 1] * zr - xn[u - 1] * zl, du1 = yn[v] * (zr - zl), du2 = zr - zl;
      const float dv0 = xn[u] * (zd - zu), dv1 = yn[v + 1] * zd - yn[v - 1] * zu, dv2 = zd - zu;
      const float n0 = du1 * dv2 - du2 * dv1, n1 = du2 * dv0 - du0 * dv2, n2 = du0 * dv1 - du1 * dv0;
      const float r0 = xn[u], r1 = yn[v];
      const float nn = n0 * n0 + n1 * n1 + n2 * n2, rr = r0 * r0 + r1 * r1 + 1.0f;
      if (nn > 0.0f) {
        const float cosi = std::abs(n0 * r0 + n1 * r1 + n2) / std::sqrt(nn * rr);
        if (cosi < p.cos_graze) p_drop += (p.cos_graze - cosi) * p.inv_cg;
      }
    } else {
      p_drop += 0.5f;  // depth edge: stereo matching fails next to holes and silhouettes
    }
  }
  return p_drop;
}

}  // namespace

void applyDepthNoise(cv::Mat& depth, const CameraIntrinsics& K, const DepthNoiseConfig& cfg, uint64_t key) {
  if (depth.type() != CV_32F) throw std::invalid_argument("applyDepthNoise: depth must be CV_32F");
  const int W = depth.cols, H = depth.rows;
  const std::vector<float>& kGauss = gaussTable();
  thread_local std::vector<float> clean;
  clean.assign(depth.ptr<float>(), depth.ptr<float>() + depth.total());
  thread_local std::vector<float> xn, yn;  // normalised image coordinates per column / row
  xn.resize(W);
  yn.resize(H);
  for (int u = 0; u < W; ++u) xn[u] = static_cast<float>((u - K.cx) / K.fx);
  for (int v = 0; v < H; ++v) yn[v] = static_cast<float>((v - K.cy) / K.fy);
  const DepthNoiseParams p = depthNoiseParams(cfg);
  const uint64_t base = splitmix64(cfg.seed ^ splitmix64(key));
  for (int v = 0; v < H; ++v) {
    const float* c = clean.data() + static_cast<size_t>(v) * W;
    float* o = depth.ptr<float>(v);
    for (int u = 0; u < W; ++u) {
      const float Z = c[u];
      if (Z <= 0.0f) continue;
      const uint64_t h = splitmix64(base + static_cast<uint64_t>(v) * W + u);
      // drop-out probability: range limits, grazing incidence, depth edges, random
      const float p_drop = dropProbability(c, u, v, W, H, xn.data(), yn.data(), p);
      if (static_cast<float>(h >> 40) * (1.0f / 16777216.0f) < p_drop) {
        o[u] = 0.0f;
        continue;
      }
      // Gaussian range error, sigma growing quadratically with range
      o[u] = Z + (p.sigma0 + p.k_quad * Z * Z) * kGauss[h & 0xFFFF];
    }
  }
}

std::vector<Eigen::Vector3f> depthToPointCloud(const cv::Mat& depth, const CameraIntrinsics& K, int stride,
                                               double max_depth_m, const cv::Mat* rgb,
                                               std::vector<std::array<uint8_t, 3>>* colors) {
  if (depth.type() != CV_32F) throw std::invalid_argument("depthToPointCloud: depth must be CV_32F");
  if (stride < 1) throw std::invalid_argument("depthToPointCloud: stride must be >= 1");
  const bool want_col = rgb && colors && !rgb->empty();
  if (want_col && (rgb->type() != CV_8UC3 || rgb->size() != depth.size()))
    throw std::invalid_argument("depthToPointCloud: rgb must be CV_8UC3 of the depth's size");
  std::vector<Eigen::Vector3f> pts;
  pts.reserve(static_cast<size_t>(depth.total() / (stride * stride)));
  if (want_col) colors->clear();
  const float ifx = static_cast<float>(1.0 / K.fx), ify = static_cast<float>(1.0 / K.fy);
  for (int v = 0; v < depth.rows; v += stride) {
    const float* row = depth.ptr<float>(v);
    for (int u = 0; u < depth.cols; u += stride) {
      const float z = row[u];
      if (!(z > 0.0f) || z > max_depth_m) continue;
      pts.emplace_back((u - static_cast<float>(K.cx)) * ifx * z, (v - static_cast<float>(K.cy)) * ify * z, z);
      if (want_col) {
        const uint8_t* c = rgb->ptr<uint8_t>(v) + 3 * u;
        colors->push_back({c[0], c[1], c[2]});
      }
    }
  }
  return pts;
}

void savePly(const std::string& path, const std::vector<Eigen::Vector3f>& points,
             const std::vector<std::array<uint8_t, 3>>& colors, bool binary, const std::string& frame) {
  const bool col = !colors.empty();
  if (col && colors.size() != points.size())
    throw std::invalid_argument("savePly(" + path + "): " + std::to_string(colors.size()) + " colours for " +
                                std::to_string(points.size()) + " points");
  const std::string tmp = path + ".tmp";
  {
    std::ofstream o(tmp, std::ios::binary);
    if (!o) throw std::runtime_error("savePly: cannot write " + path);
    o << "ply\nformat " << (binary ? "binary_little_endian" : "ascii") << " 1.0\n";
    o << "comment vhmmt point cloud, metres\n";
    o << "comment frame " << frame << "\n";
    o << "element vertex " << points.size() << "\n";
    o << "property float x\nproperty float y\nproperty float z\n";
    if (col) o << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    o << "end_header\n";
    for (size_t i = 0; i < points.size(); ++i) {
      if (binary) {
        // x86 and ARM hosts are little endian
        o.write(reinterpret_cast<const char*>(points[i].data()), 3 * sizeof(float));
        if (col) o.write(reinterpret_cast<const char*>(colors[i].data()), 3);
      } else {
        o << points[i].x() << " " << points[i].y() << " " << points[i].z();
        if (col) o << " " << int(colors[i][0]) << " " << int(colors[i][1]) << " " << int(colors[i][2]);
        o << "\n";
      }
    }
    if (!o) throw std::runtime_error("savePly: cannot write " + path);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error("savePly: cannot rename to " + path);
  }
}

}  // namespace vhmmt::sim

#include "expert/sweep_volume.hpp"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

namespace vhmmt::expert {
namespace {

double nowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// max(1, round(v)) clamped to 255, for v >= 0 (a mean intensity). v is a float quotient, so
/// v + 0.5 is exact in double and truncation rounds half away from zero, as std::round does.
uint8_t toDisplay(double v) {
  return static_cast<uint8_t>(std::clamp(int(std::min(v, 255.0) + 0.5), 1, 255));
}

/// Reserves n elements mapped in at once (transparent huge pages, populated by one call): a
/// restored volume's quads cost no page fault per 4 kB.
template <class T>
void reserveMapped(std::vector<T>& v, size_t n) {
  v.reserve(n);
  constexpr uintptr_t kHuge = uintptr_t(2) << 20;
  const uintptr_t lo = (reinterpret_cast<uintptr_t>(v.data()) + kHuge - 1) & ~(kHuge - 1);
  const uintptr_t hi = reinterpret_cast<uintptr_t>(v.data() + n) & ~(kHuge - 1);
  if (hi <= lo) return;
  ::madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);
#ifdef MADV_POPULATE_WRITE
  ::madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_POPULATE_WRITE);
#endif
}

/// Tent-kernel weights w[d + R] = R + 1 - |d|, d in [-R, R].
std::vector<float> tent(int R) {
  std::vector<float> w(2 * R + 1);
  for (int d = -R; d <= R; ++d) w[d + R] = float(R + 1 - std::abs(d));
  return w;
}

/// Separable filter of a dense box buffer (dims n[0] x n[1] x n[2], x fastest) along `axis`,
/// zero padding outside the box. `tmp` is scratch of the same size.
void filterAxis(std::vector<float>& buf, std::vector<float>& tmp, const int n[3], int axis,
                const std::vector<float>& w) {
  const int R = int(w.size() / 2);
  const size_t sx = 1, sy = size_t(n[0]), sz = size_t(n[0]) * size_t(n[1]);
  const size_t stride = axis == 0 ? sx : (axis == 1 ? sy : sz);
  const int len = n[axis];
  std::fill(tmp.begin(), tmp.end(), 0.0f);
  if (axis == 0) {
    for (int k = 0; k < n[2]; ++k)
      for (int j = 0; j < n[1]; ++j) {
        const float* in = buf.data() + j * sy + k * sz;
        float* out = tmp.data() + j * sy + k * sz;
        for (int i = 0; i < n[0]; ++i) {
          float acc = 0;
          const int lo = std::max(-R, -i), hi = std::min(R, n[0] - 1 - i);
          for (int d = lo; d <= hi; ++d) acc += w[d + R] * in[i + d];
          out[i] = acc;
        }
      }
  } else {
    // rows along x are contiguous: accumulate whole rows (vectorisable)
    const int other = axis == 1 ? n[2] : n[1];
    for (int o = 0; o < other; ++o)
      for (int t = 0; t < len; ++t) {
        const size_t base_out = axis == 1 ? (size_t(t) * sy + size_t(o) * sz)
                                          : (size_t(o) * sy + size_t(t) * sz);
        float* out = tmp.data() + base_out;
        const int lo = std::max(-R, -t), hi = std::min(R, len - 1 - t);
        for (int d = lo; d <= hi; ++d) {
          const float* in = buf.data() + base_out + ptrdiff_t(d) * ptrdiff_t(stride);
          const float wd = w[d + R];
          for (int i = 0; i < n[0]; ++i) out[i] += wd * in[i];
        }
      }
  }
  buf.swap(tmp);
}

std::string tmpName(const std::string& path) {
  return path + ".tmp" + std::to_string(::getpid());
}

}  // namespace

// ---------------------------------------------------------------- ImageGeometry
ImageGeometry ImageGeometry::centred(int width, int height, double sl, double sa) {
  ImageGeometry g;
  g.width = width;
  g.height = height;
  g.spacing_lateral_m = sl;
  g.spacing_axial_m = sa;
  g.x0_m = -(width - 1) / 2.0 * sl;
  g.z0_m = 0.5 * sa;
  return g;
}

void ImageGeometry::validate() const {
  if (width <= 0 || height <= 0)
    throw std::invalid_argument("ImageGeometry: width/height must be > 0, got " +
                                std::to_string(width) + "x" + std::to_string(height));
  if (!(spacing_lateral_m > 0) || !(spacing_axial_m > 0))
    throw std::invalid_argument("ImageGeometry: pixel spacing must be > 0 m, got lateral=" +
                                std::to_string(spacing_lateral_m) +
                                " axial=" + std::to_string(spacing_axial_m));
}

// ---------------------------------------------------------------- VolumeGrid
VolumeGrid VolumeGrid::fromSweep(const std::vector<PosedImage>& frames, double spacing_m,
                                 double margin_m, const Eigen::Matrix3d& sRv, size_t max_voxels,
                                 double spacing_z_m) {
  if (frames.empty()) throw std::invalid_argument("VolumeGrid::fromSweep: empty sweep");
  if (!(spacing_m > 0))
    throw std::invalid_argument("VolumeGrid::fromSweep: spacing_m must be > 0, got " +
                                std::to_string(spacing_m));
  if (!(spacing_z_m >= 0))
    throw std::invalid_argument("VolumeGrid::fromSweep: spacing_z_m must be >= 0 (0 = spacing_m), got " +
                                std::to_string(spacing_z_m));
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
  const Eigen::Matrix3d vRs = sRv.transpose();
  for (const auto& f : frames) {
    if (f.image.empty()) continue;
    const ImageGeometry g = f.geometry();
    for (int cc : {0, g.width - 1})
      for (int rr : {0, g.height - 1}) {
        const Eigen::Vector3d p_v = vRs * (f.sTu * g.pixelToProbe(cc, rr));
        lo = lo.cwiseMin(p_v);
        hi = hi.cwiseMax(p_v);
      }
  }
  if (lo.x() > hi.x()) throw std::invalid_argument("VolumeGrid::fromSweep: all frames are empty");
  lo.array() -= margin_m;
  hi.array() += margin_m;
  VolumeGrid g;
  g.spacing_m = spacing_m;
  g.spacing_z_m = spacing_z_m;
  const Eigen::Vector3d ext = (hi - lo).cwiseQuotient(g.spacing());
  g.nx = int(std::ceil(ext.x())) + 1;
  g.ny = int(std::ceil(ext.y())) + 1;
  g.nz = int(std::ceil(ext.z())) + 1;
  if (g.voxelCount() > max_voxels)
    throw std::invalid_argument("VolumeGrid::fromSweep: " + std::to_string(g.nx) + "x" +
                                std::to_string(g.ny) + "x" + std::to_string(g.nz) +
                                " voxels exceed max_voxels=" + std::to_string(max_voxels) +
                                " (coarser spacing or smaller sweep)");
  g.sTv.linear() = sRv;
  g.sTv.translation() = sRv * lo;
  return g;
}

// ---------------------------------------------------------------- SweepVolume
SweepVolume::SweepVolume(const VolumeGrid& grid, const SweepVolumeConfig& config)
    : SweepVolume(grid, config, NoAlloc{}) {
  const size_t n = grid.voxelCount();
  acc_.assign(n, VoxelAccum{});
  display_.assign(n, 0);
  quad_.assign(quad_layer_ * size_t(grid.nz), 0);
  if (config.latest_weight > 0) stamp_.assign(n, 0);
}

SweepVolume::SweepVolume(const VolumeGrid& grid, const SweepVolumeConfig& config, NoAlloc)
    : grid_(grid), config_(config) {
  if (grid.nx < 2 || grid.ny < 2 || grid.nz < 2 || !(grid.spacing_m > 0) || !(grid.spacing_z_m >= 0))
    throw std::invalid_argument("SweepVolume: grid must be at least 2x2x2 with spacing > 0, got " +
                                std::to_string(grid.nx) + "x" + std::to_string(grid.ny) + "x" +
                                std::to_string(grid.nz) + " spacing " +
                                std::to_string(grid.spacing_m) + " spacing_z " +
                                std::to_string(grid.spacing_z_m));
  if (config.latest_weight < 0 || config.latest_weight > 1)
    throw std::invalid_argument("SweepVolume: latest_weight must be in [0,1], got " +
                                std::to_string(config.latest_weight));
  if (config.fill_radius_vox < 0 || config.fill_radius_vox > 8)
    throw std::invalid_argument("SweepVolume: fill_radius_vox must be in [0,8], got " +
                                std::to_string(config.fill_radius_vox));
  if (config.live_pixel_bin < 1 || config.live_pixel_bin > 8)
    throw std::invalid_argument("SweepVolume: live_pixel_bin must be in [1,8], got " +
                                std::to_string(config.live_pixel_bin));
  if (config.live_fill_radius_vox < 0 || config.live_fill_radius_vox > 8)
    throw std::invalid_argument("SweepVolume: live_fill_radius_vox must be in [0,8], got " +
                                std::to_string(config.live_fill_radius_vox));
  config.compression.validate();
  const size_t n = grid.voxelCount();
  touched_bits_.assign((n + 63) / 64, 0);
  const size_t nxb = size_t(grid.nx + 3) / 4, nyb = size_t(grid.ny + 3) / 4;
  quad_row_ = nxb * 16;
  quad_layer_ = nxb * nyb * 16;
  if (quad_layer_ * size_t(grid.nz) + quad_layer_ >= (size_t(1) << 31) || n >= (size_t(1) << 31))
    throw std::invalid_argument("SweepVolume: grid " + std::to_string(grid.nx) + "x" +
                                std::to_string(grid.ny) + "x" + std::to_string(grid.nz) +
                                " too large for 32-bit voxel indices");
}

SweepVolume SweepVolume::fromState(SweepVolumeState&& st) {
  SweepVolume v(st.grid, st.config, NoAlloc{});
  const size_t n = st.grid.voxelCount();
  const size_t n_stamp = st.config.latest_weight > 0 ? n : 0;
  auto check = [](const char* what, size_t got, size_t want) {
    if (got != want)
      throw std::invalid_argument(std::string("SweepVolume::fromState: ") + what + " has " + std::to_string(got) +
                                  " entries, the grid needs " + std::to_string(want));
  };
  check("acc", st.acc.size(), n);
  check("display", st.display.size(), n);
  check("stamp", st.stamp.size(), n_stamp);
  v.acc_ = std::move(st.acc);
  v.display_ = std::move(st.display);
  v.stamp_ = std::move(st.stamp);
  v.frame_id_ = st.frame_id;
  v.stats_ = st.stats;
  reserveMapped(v.quad_, v.quad_layer_ * size_t(st.grid.nz));
  v.quad_.resize(v.quad_layer_ * size_t(st.grid.nz));
  const int lo[3] = {0, 0, 0}, hi[3] = {st.grid.nx - 1, st.grid.ny - 1, st.grid.nz - 1};
  v.updateQuads(lo, hi);
  return v;
}

SweepVolume SweepVolume::fromSweep(const std::vector<PosedImage>& frames, double spacing_m,
                                   double margin_m, const SweepVolumeConfig& config, double spacing_z_m) {
  SweepVolume vol(VolumeGrid::fromSweep(frames, spacing_m, margin_m, Eigen::Matrix3d::Identity(),
                                        size_t(1) << 27, spacing_z_m),
                  config);
  for (const auto& f : frames) vol.integrate(f);
  vol.refresh();
  return vol;
}

inline void SweepVolume::fade(size_t v) {
  if (stamp_[v] == frame_id_) return;
  const float keep = float(1.0 - config_.latest_weight);
  acc_[v].sum *= keep;
  acc_[v].weight *= keep;
  stamp_[v] = frame_id_;
}

inline void SweepVolume::add(size_t v, float value, float w) {
  mark(v);
  if (!stamp_.empty()) fade(v);
  acc_[v].sum += w * value;
  acc_[v].weight += w;
}

inline void SweepVolume::addPair(size_t v, float value, float w0, float w1) {
  mark(v);
  mark(v + 1);
  if (!stamp_.empty()) {
    fade(v);
    fade(v + 1);
  }
  typedef float v4f __attribute__((vector_size(16)));
  static_assert(sizeof(VoxelAccum) == 2 * sizeof(float));
  v4f a;
  std::memcpy(&a, &acc_[v], sizeof(a));  // sum(v), weight(v), sum(v+1), weight(v+1)
  a += v4f{w0 * value, w0, w1 * value, w1};
  std::memcpy(static_cast<void*>(&acc_[v]), &a, sizeof(a));
}

bool SweepVolume::splat(const Eigen::Vector3d& q, float val, float w) {
  const int n[3] = {grid_.nx, grid_.ny, grid_.nz};
  const size_t sy = size_t(grid_.nx), sz = size_t(grid_.nx) * size_t(grid_.ny);
  if (config_.splatting != Splatting::kTrilinear) {
    const long i = std::lround(q.x()), j = std::lround(q.y()), k = std::lround(q.z());
    if (i < 0 || j < 0 || k < 0 || i >= n[0] || j >= n[1] || k >= n[2]) return false;
    add(size_t(i) + sy * size_t(j) + sz * size_t(k), val, w);
    return true;
  }
  const double fx = std::floor(q.x()), fy = std::floor(q.y()), fz = std::floor(q.z());
  const int i = int(fx), j = int(fy), k = int(fz);
  if (i < 0 || j < 0 || k < 0 || i + 1 >= n[0] || j + 1 >= n[1] || k + 1 >= n[2]) return false;
  const float ax = float(q.x() - fx), ay = float(q.y() - fy), az = float(q.z() - fz);
  const size_t v = size_t(i) + sy * size_t(j) + sz * size_t(k);
  const float wx[2] = {(1 - ax) * w, ax * w}, wy[2] = {1 - ay, ay}, wz[2] = {1 - az, az};
  for (int dz = 0; dz < 2; ++dz)
    for (int dy = 0; dy < 2; ++dy) {
      const float wyz = wy[dy] * wz[dz];
      addPair(v + dy * sy + dz * sz, val, wx[0] * wyz, wx[1] * wyz);
    }
  return true;
}

void SweepVolume::integrate(const PosedImage& frame, double slice_sigma_m) { integrateRows(frame, slice_sigma_m, 0); }

namespace {

/// One frame's pixels in voxel coordinates (v frame, voxel units): pixel (r, c) lies at
/// q00 + row[r] dr + c dc.
struct FrameInVoxels {
  Eigen::Isometry3d vTu;
  Eigen::Vector3d q00, dc, dr;
  std::vector<double> row;  // each row's position in rows: r, or moved by the compression
};

/// Places the frame (image geometry g) in the grid, rows shifted by the config's compression.
FrameInVoxels frameInVoxels(const VolumeGrid& grid, const SweepVolumeConfig& config,
                            const PosedImage& frame, const ImageGeometry& g) {
  FrameInVoxels f;
  const Eigen::Vector3d inv_h = grid.spacing().cwiseInverse();  // per v axis
  f.vTu = grid.sTv.inverse() * frame.sTu;
  const Eigen::Isometry3d& vTu = f.vTu;
  f.q00 = (vTu * g.pixelToProbe(0, 0)).cwiseProduct(inv_h);
  f.dc = (vTu.linear().col(0) * g.spacing_lateral_m).cwiseProduct(inv_h);
  f.dr = (vTu.linear().col(2) * g.spacing_axial_m).cwiseProduct(inv_h);
  // each row's position in rows: r, or moved to where its tissue lies undeformed (compression)
  std::vector<float> shift;
  config.compression.rowShifts(g.height, g.z0_m, g.spacing_axial_m, frame.indentation_m, shift);
  f.row.resize(size_t(g.height));
  for (int r = 0; r < g.height; ++r) f.row[size_t(r)] = r + double(shift[size_t(r)]) / g.spacing_axial_m;
  return f;
}

/// The voxel box [blo, bhi] the frame's plane touches, from its four corners (the mapping is
/// affine along each row), +1 for the trilinear neighbours; false if it misses the grid.
bool frameBox(const VolumeGrid& grid, const FrameInVoxels& f, const ImageGeometry& g, int blo[3],
              int bhi[3]) {
  const std::vector<double>& row = f.row;
  Eigen::Vector3d lo = f.q00, hi = f.q00;
  for (int cc : {0, g.width - 1})
    for (double rr : {std::min(0.0, row.front()), std::max(double(g.height - 1), row.back())}) {
      const Eigen::Vector3d q = f.q00 + cc * f.dc + rr * f.dr;
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    }
  const int n[3] = {grid.nx, grid.ny, grid.nz};
  bool any = true;
  for (int a = 0; a < 3; ++a) {
    blo[a] = std::max(0, int(std::floor(lo[a])) - 1);
    bhi[a] = std::min(n[a] - 1, int(std::ceil(hi[a])) + 1);
    if (blo[a] > bhi[a]) any = false;
  }
  return any;
}

/// The elevational samples of the slice profile (Gaussian of slice_sigma_m, to 2.5 sigma),
/// spacing_m apart: offsets m de (voxels, along u y) for m in [-M, M], weights we (sum 1).
struct SliceProfile {
  int M = 0;
  Eigen::Vector3d de;
  std::vector<float> we;
};

/// The slice profile of a frame at vTu (voxel frame v from probe frame u).
SliceProfile sliceProfile(const VolumeGrid& grid, const Eigen::Isometry3d& vTu, double slice_sigma_m) {
  SliceProfile p;
  const double sig = std::max(0.0, slice_sigma_m) / grid.spacing_m;  // samples
  const int M = p.M = sig > 0.0 ? int(std::floor(2.5 * sig)) : 0;
  const Eigen::Vector3d ez(1.0, 1.0, grid.spacing_m / grid.spacing().z());  // 1 for cubic voxels
  p.de = vTu.linear().col(1).cwiseProduct(ez);  // one sample along u y, in voxels
  std::vector<float>& we = p.we;
  we.assign(2 * M + 1, 1.0f);
  double wsum = 0.0;
  for (int m = -M; m <= M; ++m) wsum += we[m + M] = float(sig > 0.0 ? std::exp(-0.5 * m * m / (sig * sig)) : 1.0);
  for (float& w : we) w = float(w / wsum);
  return p;
}

}  // namespace

void SweepVolume::integrateRows(const PosedImage& frame, double slice_sigma_m, int refresh_rows) {
  if (frame.image.empty()) throw std::invalid_argument("SweepVolume::integrate: empty image");
  const ImageGeometry g = frame.geometry();
  g.validate();
  const double t0 = nowS();
  ++frame_id_;
  const FrameInVoxels f = frameInVoxels(grid_, config_, frame, g);
  const Eigen::Vector3d q00 = f.q00, dc = f.dc, dr = f.dr;
  const std::vector<double>& row = f.row;
  // dirty box from the four corners, widened by the slice profile's reach
  int blo[3], bhi[3];
  const bool any = frameBox(grid_, f, g, blo, bhi);
  const SliceProfile prof = sliceProfile(grid_, f.vTu, slice_sigma_m);
  const int M = prof.M;
  const Eigen::Vector3d de = prof.de;
  const std::vector<float>& we = prof.we;
  const int n[3] = {grid_.nx, grid_.ny, grid_.nz};
  for (int a = 0; a < 3; ++a) {
    blo[a] = std::max(0, blo[a] - M - 1);
    bhi[a] = std::min(n[a] - 1, bhi[a] + M + 1);
  }
  size_t in = 0, out = 0;
  if (any) {
    for (int r = 0; r < g.height; ++r) {
      const uint8_t* px = frame.image.ptr<uint8_t>(r);
      Eigen::Vector3d q = q00 + row[size_t(r)] * dr;
      for (int c = 0; c < g.width; ++c, q += dc) {
        bool inside = false;
        for (int m = -M; m <= M; ++m) inside |= splat(q + double(m) * de, float(px[c]), we[m + M]);
        ++(inside ? in : out);
      }
      if (refresh_rows > 0 && (r + 1) % refresh_rows == 0) refreshTouched();  // while they are in cache
    }
    if (in > 0) {
      for (int a = 0; a < 3; ++a) {
        dirty_lo_[a] = dirty_ ? std::min(dirty_lo_[a], blo[a]) : blo[a];
        dirty_hi_[a] = dirty_ ? std::max(dirty_hi_[a], bhi[a]) : bhi[a];
      }
      dirty_ = true;
    }
  } else {
    out = size_t(g.width) * size_t(g.height);
  }
  stats_.frames += 1;
  stats_.pixels_in += in;
  stats_.pixels_out += out;
  stats_.integrate_s += nowS() - t0;
}

void SweepVolume::integrateLive(const PosedImage& frame) {
  // without hole filling, the voxels a frame touched are refreshed every kLiveRefreshRows rows of
  // it, while they are still in cache (the same display values and quads as one refresh at the
  // end: each voxel's last refresh follows its last update)
  const int refresh_rows = config_.live_fill_radius_vox == 0 ? kLiveRefreshRows : 0;
  // per image axis, the largest bin <= live_pixel_bin that divides the image and keeps pixels
  // within the pitch of the voxel axes it runs along (coarser pixels would leave holes in the
  // frame's plane; voxels finer along the beam keep the axial pixels)
  const Eigen::Matrix3d vRu = grid_.sTv.linear().transpose() * frame.sTu.linear();
  auto bin = [&](int n, double px, const Eigen::Vector3d& dir) {
    double pitch = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a)
      if (std::abs(dir[a]) > 0.2) pitch = std::min(pitch, grid_.spacing()[a] * (1.0 + 1e-9));
    int b = config_.live_pixel_bin;
    while (b > 1 && (b * px > pitch || n % b != 0)) --b;
    return b;
  };
  const int bl = bin(frame.image.cols, frame.spacing_lateral_m, vRu.col(0));
  const int ba = bin(frame.image.rows, frame.spacing_axial_m, vRu.col(2));
  if ((bl > 1 || ba > 1) && !frame.image.empty()) {
    PosedImage binned;  // pixel (0,0) of the centred geometry stays centred: same u frame
    cv::resize(frame.image, binned.image, cv::Size(frame.image.cols / bl, frame.image.rows / ba), 0, 0, cv::INTER_AREA);
    binned.sTu = frame.sTu;
    binned.spacing_lateral_m = frame.spacing_lateral_m * bl;
    binned.spacing_axial_m = frame.spacing_axial_m * ba;
    binned.utime = frame.utime;
    binned.indentation_m = frame.indentation_m;
    integrateRows(binned, config_.live_slice_sigma_m, refresh_rows);
  } else {
    integrateRows(frame, config_.live_slice_sigma_m, refresh_rows);
  }
  refresh(config_.live_fill_radius_vox);
}

void SweepVolume::refresh(int fill_radius_vox) {
  if (!dirty_) return;
  if (fill_radius_vox < 0 || fill_radius_vox > 8)
    throw std::invalid_argument("SweepVolume::refresh: fill radius must be in [0,8], got " +
                                std::to_string(fill_radius_vox));
  const double t0 = nowS();
  const int R = fill_radius_vox;
  const int n[3] = {grid_.nx, grid_.ny, grid_.nz};
  int dlo[3], dhi[3], alo[3], ahi[3], an[3];
  for (int a = 0; a < 3; ++a) {
    dlo[a] = std::max(0, dirty_lo_[a] - R);
    dhi[a] = std::min(n[a] - 1, dirty_hi_[a] + R);
    alo[a] = std::max(0, dlo[a] - R);
    ahi[a] = std::min(n[a] - 1, dhi[a] + R);
    an[a] = ahi[a] - alo[a] + 1;
  }
  const double box = double(dhi[0] - dlo[0] + 1) * double(dhi[1] - dlo[1] + 1) * double(dhi[2] - dlo[2] + 1);
  // radius 0 and touched voxels much fewer than the box: walk their words (it refreshes the quads)
  const bool by_list = R == 0 && double(touched_count_) * 4.0 < box;
  if (by_list) {
    refreshTouched();
  } else if (R == 0) {
    refreshMeasured(dlo, dhi);
  } else {
    refreshFilled(R, dlo, dhi, alo, an);
  }
  if (!by_list) updateQuads(dlo, dhi);
  clearTouched();
  dirty_ = false;
  stats_.refresh_s += nowS() - t0;
}

void SweepVolume::refreshMeasured(const int lo[3], const int hi[3]) {
  for (int k = lo[2]; k <= hi[2]; ++k)
    for (int j = lo[1]; j <= hi[1]; ++j)
      for (int i = lo[0]; i <= hi[0]; ++i) {
        const size_t v = idx(i, j, k);
        if (acc_[v].weight > 0) display_[v] = toDisplay(acc_[v].sum / acc_[v].weight);
      }
}

void SweepVolume::refreshFilled(int R, const int dlo[3], const int dhi[3], const int alo[3],
                                const int an[3]) {
  // normalised convolution: num = K * (mean * measured), den = K * measured
  const size_t na = size_t(an[0]) * size_t(an[1]) * size_t(an[2]);
  std::vector<float> num(na), den(na), tmp(na);
  for (int k = 0; k < an[2]; ++k)
    for (int j = 0; j < an[1]; ++j)
      for (int i = 0; i < an[0]; ++i) {
        const size_t v = idx(alo[0] + i, alo[1] + j, alo[2] + k);
        const size_t a = size_t(i) + size_t(an[0]) * (size_t(j) + size_t(an[1]) * size_t(k));
        const bool m = acc_[v].weight > 0;
        num[a] = m ? acc_[v].sum / acc_[v].weight : 0.0f;
        den[a] = m ? 1.0f : 0.0f;
      }
  const std::vector<float> w = tent(R);
  for (int axis = 0; axis < 3; ++axis) {
    filterAxis(num, tmp, an, axis, w);
    filterAxis(den, tmp, an, axis, w);
  }
  const float full = float(std::pow(double(R + 1) * double(R + 1), 3));
  const float thr = float(config_.fill_min_fraction) * full;
  for (int k = dlo[2]; k <= dhi[2]; ++k)
    for (int j = dlo[1]; j <= dhi[1]; ++j)
      for (int i = dlo[0]; i <= dhi[0]; ++i) {
        const size_t v = idx(i, j, k);
        if (acc_[v].weight > 0) {
          display_[v] = toDisplay(acc_[v].sum / acc_[v].weight);
          continue;
        }
        const size_t a = size_t(i - alo[0]) +
                         size_t(an[0]) * (size_t(j - alo[1]) + size_t(an[1]) * size_t(k - alo[2]));
        display_[v] = (den[a] >= thr && den[a] > 0) ? toDisplay(num[a] / den[a]) : 0;
      }
}

uint32_t SweepVolume::quadOf(int i, int j, int k) const {
  const size_t v = idx(i, j, k);
  const bool xi = i + 1 < grid_.nx, yj = j + 1 < grid_.ny;
  const uint32_t b0 = display_[v];
  const uint32_t b1 = xi ? display_[v + 1] : 0;
  const uint32_t b2 = yj ? display_[v + size_t(grid_.nx)] : 0;
  const uint32_t b3 = (xi && yj) ? display_[v + size_t(grid_.nx) + 1] : 0;
  return b0 | (b1 << 8) | (b2 << 16) | (b3 << 24);
}

void SweepVolume::updateQuads(const int lo[3], const int hi[3]) {
  for (int k = lo[2]; k <= hi[2]; ++k)
    for (int j = std::max(0, lo[1] - 1); j <= hi[1]; ++j)
      for (int i = std::max(0, lo[0] - 1); i <= hi[0]; ++i) quad_[quadIndex(i, j, k)] = quadOf(i, j, k);
}

void SweepVolume::refreshTouched() {
  // a voxel whose display value did not change leaves its quads as they are; the touched bits
  // are cleared on the way
  const uint32_t nx = uint32_t(grid_.nx), ny = uint32_t(grid_.ny), nxy = nx * ny;
  for (uint32_t w : touched_words_) {
    uint64_t bits = touched_bits_[w];
    touched_bits_[w] = 0;
    // the word's first voxel (i0, j0, k0); the others follow along x, wrapping into the next rows
    const uint32_t v0 = w << 6, k0 = v0 / nxy, j0 = (v0 - k0 * nxy) / nx, i0 = v0 - k0 * nxy - j0 * nx;
    for (; bits != 0; bits &= bits - 1) {
      const uint32_t b = uint32_t(__builtin_ctzll(bits)), v = v0 | b;
      const VoxelAccum a = acc_[v];
      if (!(a.weight > 0)) continue;
      const uint8_t d = toDisplay(a.sum / a.weight);
      if (d == display_[v]) continue;
      display_[v] = d;
      uint32_t i = i0 + b, j = j0, k = k0;
      for (; i >= nx; i -= nx)
        if (++j == ny) j = 0, ++k;
      setQuadBytes(int(i), int(j), int(k), d);
    }
  }
  touched_words_.clear();  // bits already cleared: clearTouched() has nothing left to do
  touched_count_ = 0;
}

void SweepVolume::setQuadBytes(int i, int j, int k, uint8_t d) {
  static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "quads() are little-endian bytes");
  uint8_t* q = reinterpret_cast<uint8_t*>(quad_.data());
  // v is byte 0 of its own quad, byte 1 of the quad on its -x side, 2 on -y, 3 on -x-y
  q[4 * quadIndex(i, j, k)] = d;
  if (i > 0) q[4 * quadIndex(i - 1, j, k) + 1] = d;
  if (j == 0) return;
  q[4 * quadIndex(i, j - 1, k) + 2] = d;
  if (i > 0) q[4 * quadIndex(i - 1, j - 1, k) + 3] = d;
}

void SweepVolume::clearTouched() {
  for (uint32_t w : touched_words_) touched_bits_[w] = 0;
  touched_words_.clear();
  touched_count_ = 0;
}

size_t SweepVolume::nonEmptyVoxels() const {
  return size_t(std::count_if(display_.begin(), display_.end(), [](uint8_t v) { return v != 0; }));
}

void SweepVolume::saveNrrd(const std::string& path) const {
  const std::string tmp = tmpName(path);
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error("SweepVolume::saveNrrd: cannot open " + tmp + " for writing");
    const Eigen::Matrix3d D = grid_.sTv.linear() * (grid_.spacing() * 1000.0).asDiagonal();
    const Eigen::Vector3d o = grid_.sTv.translation() * 1000.0;
    char buf[512];
    f << "NRRD0004\n";
    f << "# vhmmt sweep volume. Space = follower base frame s in mm, written as RAS.\n";
    f << "# 0 = empty (not swept), 1..255 = compounded B-mode intensity.\n";
    f << "type: uint8\ndimension: 3\nspace: right-anterior-superior\n";
    f << "space units: \"mm\" \"mm\" \"mm\"\n";
    f << "sizes: " << grid_.nx << " " << grid_.ny << " " << grid_.nz << "\n";
    std::snprintf(buf, sizeof(buf),
                  "space directions: (%.12g,%.12g,%.12g) (%.12g,%.12g,%.12g) (%.12g,%.12g,%.12g)\n",
                  D(0, 0), D(1, 0), D(2, 0), D(0, 1), D(1, 1), D(2, 1), D(0, 2), D(1, 2), D(2, 2));
    f << buf;
    f << "kinds: domain domain domain\nendian: little\nencoding: raw\n";
    std::snprintf(buf, sizeof(buf), "space origin: (%.12g,%.12g,%.12g)\n", o.x(), o.y(), o.z());
    f << buf << "\n";
    f.write(reinterpret_cast<const char*>(display_.data()), std::streamsize(display_.size()));
    f.flush();
    if (!f) throw std::runtime_error("SweepVolume::saveNrrd: write failed for " + tmp);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error("SweepVolume::saveNrrd: cannot rename " + tmp + " to " + path);
  }
}

// ---------------------------------------------------------------- NRRD reader
namespace {

Eigen::Vector3d parseTuple(const std::string& s, const std::string& path, const std::string& field) {
  double x, y, z;
  if (std::sscanf(s.c_str(), " (%lf,%lf,%lf)", &x, &y, &z) != 3)
    throw std::runtime_error("readNrrd: " + path + ": cannot parse '" + field + "' value '" + s + "'");
  return {x, y, z};
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  const auto e = s.find_last_not_of(" \t\r");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

/// One header field key: val into v; dimension and have_dirs record the two fields v lacks.
void parseNrrdField(const std::string& key, const std::string& val, const std::string& path,
                    NrrdVolume& v, int& dimension, bool& have_dirs) {
  if (key == "type") v.type = val;
  else if (key == "dimension") {
    std::istringstream ss(val);
    if (!(ss >> dimension)) throw std::runtime_error("readNrrd: " + path + ": bad 'dimension' value '" + val + "'");
  }
  else if (key == "space") v.space = val;
  else if (key == "encoding") v.encoding = val;
  else if (key == "endian") v.endian = val;
  else if (key == "sizes") {
    std::istringstream ss(val);
    if (!(ss >> v.sizes[0] >> v.sizes[1] >> v.sizes[2]) || v.sizes[0] <= 0 || v.sizes[1] <= 0 || v.sizes[2] <= 0)
      throw std::runtime_error("readNrrd: " + path + ": bad 'sizes' value '" + val + "' (three positive integers)");
  } else if (key == "space origin") {
    v.space_origin_mm = parseTuple(val, path, key);
  } else if (key == "space directions") {
    std::istringstream ss(val);
    for (int a = 0; a < 3; ++a) {
      std::string tok;
      if (!(ss >> tok)) throw std::runtime_error("readNrrd: " + path + ": bad 'space directions'");
      v.space_directions_mm.col(a) = parseTuple(tok, path, key);
    }
    have_dirs = true;
  }
}

/// Throws unless the header describes what readNrrd supports: 3-D, uint8, raw, with directions.
void checkNrrdHeader(const NrrdVolume& v, int dimension, bool have_dirs, const std::string& path) {
  if (dimension != 3) throw std::runtime_error("readNrrd: " + path + ": dimension must be 3, got " + std::to_string(dimension));
  if (v.type != "uint8" && v.type != "uchar" && v.type != "unsigned char")
    throw std::runtime_error("readNrrd: " + path + ": only uint8 supported, got type '" + v.type + "'");
  if (v.encoding != "raw")
    throw std::runtime_error("readNrrd: " + path + ": only raw encoding supported, got '" + v.encoding + "'");
  if (!have_dirs) throw std::runtime_error("readNrrd: " + path + ": missing 'space directions'");
}

}  // namespace

NrrdVolume readNrrd(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error("readNrrd: cannot open " + path);
  std::string line;
  std::getline(f, line);
  if (line.rfind("NRRD000", 0) != 0)
    throw std::runtime_error("readNrrd: " + path + ": not a NRRD file (magic '" + line + "')");
  NrrdVolume v;
  int dimension = 0;
  bool have_dirs = false;
  while (std::getline(f, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) break;
    if (line[0] == '#') continue;
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    const std::string key = trim(line.substr(0, colon));
    std::string val = trim(line.substr(colon + 1));
    if (!val.empty() && val[0] == '=') val = trim(val.substr(1));  // key:=value
    parseNrrdField(key, val, path, v, dimension, have_dirs);
  }
  checkNrrdHeader(v, dimension, have_dirs, path);
  const size_t n = size_t(v.sizes[0]) * size_t(v.sizes[1]) * size_t(v.sizes[2]);
  // the data's size from the file, before allocating what a corrupt header asks for
  const std::streamoff here = f.tellg();
  f.seekg(0, std::ios::end);
  const std::streamoff left = f.tellg() - here;
  f.seekg(here);
  if (left < 0 || size_t(left) < n)
    throw std::runtime_error("readNrrd: " + path + ": 'sizes' asks for " + std::to_string(n) + " data bytes, the file has " +
                             std::to_string(left));
  v.data.resize(n);
  f.read(reinterpret_cast<char*>(v.data.data()), std::streamsize(n));
  if (size_t(f.gcount()) != n)
    throw std::runtime_error("readNrrd: " + path + ": expected " + std::to_string(n) +
                             " data bytes, got " + std::to_string(f.gcount()));
  return v;
}

}  // namespace vhmmt::expert

#include "expert/reslice.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define VHMMT_RESLICE_AVX2 1
#endif

namespace vhmmt::expert {
namespace {

constexpr int kFrac = 16;
constexpr int64_t kOne = int64_t(1) << kFrac;

/// floor(a / b) for b > 0
inline int64_t floorDiv(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

/// Restricts [lo, hi] to the c where 0 <= S + c * D <= U (integers, exact).
inline void clipAxis(int64_t S, int64_t D, int64_t U, int64_t& lo, int64_t& hi) {
  if (D == 0) {
    if (S < 0 || S > U) hi = lo - 1;
    return;
  }
  if (D > 0) {
    // c >= ceil(-S / D), c <= floor((U - S) / D)
    lo = std::max(lo, -floorDiv(S, D));
    hi = std::min(hi, floorDiv(U - S, D));
  } else {
    const int64_t nd = -D;
    // S - c*nd >= 0  -> c <= floor(S / nd);  S - c*nd <= U -> c >= ceil((S - U) / nd)
    hi = std::min(hi, floorDiv(S, nd));
    lo = std::max(lo, -floorDiv(U - S, nd));
  }
}

/// Partial-neighbourhood sample: weighted mean of the non-empty neighbours, or 0 (empty) when
/// they carry less than half of the weight. Weights are 8-bit fractions fx, fy, fz.
inline int partialSample(const uint8_t* p, size_t sy, size_t sz, int fx, int fy, int fz) {
  const int wx[2] = {256 - fx, fx}, wy[2] = {256 - fy, fy}, wz[2] = {256 - fz, fz};
  int64_t acc = 0, wsum = 0;
  for (int dz = 0; dz < 2; ++dz)
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) {
        const uint8_t v = p[dx + dy * sy + dz * sz];
        if (!v) continue;
        const int64_t w = int64_t(wx[dx]) * wy[dy] * wz[dz];
        acc += w * v;
        wsum += w;
      }
  if (wsum * 2 < (int64_t(1) << 24)) return 0;
  return int((acc + wsum / 2) / wsum);
}

/// Scalar fixed-point sampling of pixels [lo, hi] of one row; returns the covered count.
struct VolumeView {
  const uint8_t* vox;    // display volume, linear
  const uint32_t* quad;  // tiled quads
  size_t sy, sz;         // linear strides
  size_t qrow, qlayer;   // quad strides per 4 rows / per slice
};

inline size_t sampleRowScalar(const VolumeView& V, int64_t lo, int64_t hi, int32_t x, int32_t y,
                              int32_t z, int32_t ddx, int32_t ddy, int32_t ddz, uint8_t* out,
                              uint8_t* m) {
  const size_t sy = V.sy, sz = V.sz;
  size_t row_cov = 0;
  for (int64_t c = lo; c <= hi; ++c, x += ddx, y += ddy, z += ddz) {
    const uint32_t fx = uint32_t(x >> 8) & 0xFF, fy = uint32_t(y >> 8) & 0xFF,
                   fz = uint32_t(z >> 8) & 0xFF;
    const int32_t ix = x >> kFrac, iy = y >> kFrac, iz = z >> kFrac;
    const size_t q = size_t(iz) * V.qlayer + size_t(iy >> 2) * V.qrow + (size_t(ix >> 2) << 4) +
                     (size_t(iy & 3) << 2) + size_t(ix & 3);
    // W bytes: (i,j,k) (i+1,j,k) (i,j+1,k) (i+1,j+1,k) then the same at k+1
    const uint64_t W = uint64_t(V.quad[q]) | (uint64_t(V.quad[q + V.qlayer]) << 32);
    int val;
    if (W == 0) {  // all 8 neighbours empty (sweep margins): no work
      val = 0;
    } else if ((W - 0x0101010101010101ULL) & ~W & 0x8080808080808080ULL) {  // some byte is 0
      const size_t v = size_t(ix) + size_t(iy) * sy + size_t(iz) * sz;
      val = partialSample(V.vox + v, sy, sz, int(fx), int(fy), int(fz));
    } else {
      constexpr uint64_t kB = 0x00FF00FF00FF00FFULL, kW = 0x0000FFFF0000FFFFULL;
      // x: 16-bit lanes (c00, c10, c01, c11), scale 2^8
      const uint64_t X = (W & kB) * (256 - fx) + ((W >> 8) & kB) * fx;
      // y: 32-bit lanes (c0 at k, c1 at k+1), scale 2^16
      const uint64_t Y = (X & kW) * (256 - fy) + ((X >> 16) & kW) * fy;
      // z: back to scale 2^8 first (as the SIMD path does), result scale 2^16, rounded
      val = int((((Y & 0xFFFFFFFFULL) >> 8) * (256 - fz) + (Y >> 40) * fz + (1ULL << 15)) >> 16);
    }
    out[c] = uint8_t(val);
    m[c] = val ? 255 : 0;
    row_cov += val != 0;
  }
  return row_cov;
}

#ifdef VHMMT_RESLICE_AVX2
/// AVX2 version of sampleRowScalar: 8 pixels per step with two dword gathers of the packed
/// quads; groups that touch an empty voxel fall back to the scalar path.
__attribute__((target("avx2"))) size_t sampleRowAvx2(const VolumeView& V, int64_t lo, int64_t hi,
                                                     int32_t x, int32_t y, int32_t z, int32_t ddx,
                                                     int32_t ddy, int32_t ddz, uint8_t* out,
                                                     uint8_t* m) {
  const uint32_t* quad = V.quad;
  size_t cov = 0;
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  __m256i vx = _mm256_add_epi32(_mm256_set1_epi32(x), _mm256_mullo_epi32(lane, _mm256_set1_epi32(ddx)));
  __m256i vy = _mm256_add_epi32(_mm256_set1_epi32(y), _mm256_mullo_epi32(lane, _mm256_set1_epi32(ddy)));
  __m256i vz = _mm256_add_epi32(_mm256_set1_epi32(z), _mm256_mullo_epi32(lane, _mm256_set1_epi32(ddz)));
  const __m256i stepx = _mm256_set1_epi32(ddx * 8), stepy = _mm256_set1_epi32(ddy * 8),
                stepz = _mm256_set1_epi32(ddz * 8);
  const __m256i vqrow = _mm256_set1_epi32(int32_t(V.qrow)), vqlayer = _mm256_set1_epi32(int32_t(V.qlayer));
  const __m256i three = _mm256_set1_epi32(3);
  const __m256i ff = _mm256_set1_epi32(0xFF), b16 = _mm256_set1_epi32(0x00FF00FF),
                one8 = _mm256_set1_epi32(0x01010101), hi8 = _mm256_set1_epi32(int32_t(0x80808080u)),
                w256 = _mm256_set1_epi32(256), lo16 = _mm256_set1_epi32(0xFFFF),
                round16 = _mm256_set1_epi32(1 << 15);
  const __m256i pack = _mm256_setr_epi8(0, 4, 8, 12, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1,
                                        0, 4, 8, 12, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1);
  int64_t c = lo;
  for (; c + 7 <= hi; c += 8) {
    const __m256i fx = _mm256_and_si256(_mm256_srli_epi32(vx, 8), ff);
    const __m256i fy = _mm256_and_si256(_mm256_srli_epi32(vy, 8), ff);
    const __m256i fz = _mm256_and_si256(_mm256_srli_epi32(vz, 8), ff);
    const __m256i ix = _mm256_srli_epi32(vx, kFrac), iy = _mm256_srli_epi32(vy, kFrac),
                  iz = _mm256_srli_epi32(vz, kFrac);
    // tiled quad index: iz*qlayer + (iy>>2)*qrow + (ix>>2)<<4 + (iy&3)<<2 + (ix&3)
    const __m256i idx = _mm256_add_epi32(
        _mm256_add_epi32(_mm256_mullo_epi32(iz, vqlayer), _mm256_mullo_epi32(_mm256_srli_epi32(iy, 2), vqrow)),
        _mm256_add_epi32(_mm256_slli_epi32(_mm256_srli_epi32(ix, 2), 4),
                         _mm256_add_epi32(_mm256_slli_epi32(_mm256_and_si256(iy, three), 2),
                                          _mm256_and_si256(ix, three))));
    const __m256i W0 = _mm256_i32gather_epi32(reinterpret_cast<const int*>(quad), idx, 4);
    const __m256i W1 = _mm256_i32gather_epi32(reinterpret_cast<const int*>(quad), _mm256_add_epi32(idx, vqlayer), 4);
    const __m256i z0 = _mm256_andnot_si256(W0, _mm256_and_si256(_mm256_sub_epi32(W0, one8), hi8));
    const __m256i z1 = _mm256_andnot_si256(W1, _mm256_and_si256(_mm256_sub_epi32(W1, one8), hi8));
    const __m256i any = _mm256_or_si256(W0, W1);
    if (_mm256_testz_si256(any, any)) {  // the whole group lies in empty space
      std::memset(out + c, 0, 8);
      std::memset(m + c, 0, 8);
    } else if (!_mm256_testz_si256(_mm256_or_si256(z0, z1), _mm256_or_si256(z0, z1))) {
      const int32_t xs = _mm256_extract_epi32(vx, 0), ys = _mm256_extract_epi32(vy, 0),
                    zs = _mm256_extract_epi32(vz, 0);
      cov += sampleRowScalar(V, c, c + 7, xs, ys, zs, ddx, ddy, ddz, out, m);
    } else {
      // x: 16-bit halves (value at y=j, value at y=j+1), scale 2^8
      const __m256i fx16 = _mm256_or_si256(fx, _mm256_slli_epi32(fx, 16));
      const __m256i gx16 = _mm256_sub_epi16(_mm256_set1_epi16(256), fx16);
      const __m256i X0 = _mm256_add_epi16(_mm256_mullo_epi16(_mm256_and_si256(W0, b16), gx16),
                                          _mm256_mullo_epi16(_mm256_and_si256(_mm256_srli_epi32(W0, 8), b16), fx16));
      const __m256i X1 = _mm256_add_epi16(_mm256_mullo_epi16(_mm256_and_si256(W1, b16), gx16),
                                          _mm256_mullo_epi16(_mm256_and_si256(_mm256_srli_epi32(W1, 8), b16), fx16));
      // y: 32-bit, scale 2^16, then back to 2^8
      const __m256i gy = _mm256_sub_epi32(w256, fy);
      const __m256i C0 = _mm256_srli_epi32(
          _mm256_add_epi32(_mm256_mullo_epi32(_mm256_and_si256(X0, lo16), gy),
                           _mm256_mullo_epi32(_mm256_srli_epi32(X0, 16), fy)), 8);
      const __m256i C1 = _mm256_srli_epi32(
          _mm256_add_epi32(_mm256_mullo_epi32(_mm256_and_si256(X1, lo16), gy),
                           _mm256_mullo_epi32(_mm256_srli_epi32(X1, 16), fy)), 8);
      // z: scale 2^16, rounded
      const __m256i gz = _mm256_sub_epi32(w256, fz);
      const __m256i V = _mm256_srli_epi32(
          _mm256_add_epi32(_mm256_add_epi32(_mm256_mullo_epi32(C0, gz), _mm256_mullo_epi32(C1, fz)), round16), 16);
      const __m256i P = _mm256_shuffle_epi8(V, pack);  // bytes 0..3 and 16..19
      const uint32_t a = uint32_t(_mm256_extract_epi32(P, 0)), b = uint32_t(_mm256_extract_epi32(P, 4));
      const uint64_t eight = uint64_t(a) | (uint64_t(b) << 32);
      std::memcpy(out + c, &eight, 8);
      std::memset(m + c, 255, 8);
      cov += 8;
    }
    vx = _mm256_add_epi32(vx, stepx);
    vy = _mm256_add_epi32(vy, stepy);
    vz = _mm256_add_epi32(vz, stepz);
  }
  if (c <= hi) {
    const int32_t xs = _mm256_extract_epi32(vx, 0), ys = _mm256_extract_epi32(vy, 0),
                  zs = _mm256_extract_epi32(vz, 0);
    cov += sampleRowScalar(V, c, hi, xs, ys, zs, ddx, ddy, ddz, out, m);
  }
  return cov;
}

bool g_simd_enabled = true;

bool haveAvx2() {
  static const bool ok = __builtin_cpu_supports("avx2");
  return ok && g_simd_enabled;
}
#endif

}  // namespace

void setResliceSimd(bool enabled) {
#ifdef VHMMT_RESLICE_AVX2
  g_simd_enabled = enabled;
#else
  (void)enabled;
#endif
}

bool resliceUsesSimd() {
#ifdef VHMMT_RESLICE_AVX2
  return haveAvx2();
#else
  return false;
#endif
}

namespace {

/// The slice plane in v voxel units: q00 pixel (0, 0) and dr one image row (continuous), D one
/// image column and U the last valid coordinate per v axis (fixed point, kOne per voxel).
struct FixedPlane {
  Eigen::Vector3d q00, dr;
  int64_t D[3], U[3];
};

FixedPlane fixedPlane(const VolumeGrid& g, const Eigen::Isometry3d& sTu, const ImageGeometry& geom) {
  FixedPlane P;
  const Eigen::Vector3d inv_h = g.spacing().cwiseInverse();  // per v axis
  const Eigen::Isometry3d vTu = g.sTv.inverse() * sTu;
  P.q00 = (vTu * geom.pixelToProbe(0, 0)).cwiseProduct(inv_h);
  const Eigen::Vector3d dc = (vTu.linear().col(0) * geom.spacing_lateral_m).cwiseProduct(inv_h);
  P.dr = (vTu.linear().col(2) * geom.spacing_axial_m).cwiseProduct(inv_h);
  P.D[0] = std::llround(dc.x() * kOne), P.D[1] = std::llround(dc.y() * kOne);
  P.D[2] = std::llround(dc.z() * kOne);
  // valid fixed-point range per axis: [0, (n - 1) * kOne - 1] so that index + 1 <= n - 1
  P.U[0] = int64_t(g.nx - 1) * kOne - 1, P.U[1] = int64_t(g.ny - 1) * kOne - 1;
  P.U[2] = int64_t(g.nz - 1) * kOne - 1;
  return P;
}

/// The pixels [lo, hi] of a row starting at s (fixed point) that sample inside the volume, and
/// S, s rounded; hi < lo if none does.
inline void rowSpan(const Eigen::Vector3d& s, const FixedPlane& P, int width, int64_t S[3],
                    int64_t& lo, int64_t& hi) {
  const double big = double(std::numeric_limits<int32_t>::max()) / 4;
  lo = 0, hi = width - 1;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(s[a]) > big) {  // far outside: avoid overflow, whole row empty
      hi = lo - 1;
      S[a] = 0;
      continue;
    }
    S[a] = std::llround(s[a]);
    clipAxis(S[a], P.D[a], P.U[a], lo, hi);
  }
}

/// Zeroes the row's image and mask pixels before lo and after hi.
inline void clearOutside(uint8_t* out, uint8_t* m, int width, int64_t lo, int64_t hi) {
  std::fill(out, out + lo, uint8_t(0));
  std::fill(m, m + lo, uint8_t(0));
  std::fill(out + hi + 1, out + width, uint8_t(0));
  std::fill(m + hi + 1, m + width, uint8_t(0));
}

}  // namespace

double reslice(const SweepVolume& volume, const Eigen::Isometry3d& sTu, const ImageGeometry& geom,
               cv::Mat1b& image, cv::Mat1b& mask, double indentation_m) {
  geom.validate();
  if (image.rows != geom.height || image.cols != geom.width) image.create(geom.height, geom.width);
  if (mask.rows != geom.height || mask.cols != geom.width) mask.create(geom.height, geom.width);
  const VolumeGrid& g = volume.grid();
  const FixedPlane P = fixedPlane(g, sTu, geom);
  const int64_t* D = P.D;
  const size_t sy = size_t(g.nx), sz = size_t(g.nx) * size_t(g.ny);
  const VolumeView V{volume.data(), volume.quads(), sy, sz, volume.quadRowStride(),
                     volume.quadLayerStride()};
  size_t covered = 0;
  thread_local std::vector<float> shift;
  volume.config().compression.rowShifts(geom.height, geom.z0_m, geom.spacing_axial_m, indentation_m, shift);

  for (int r = 0; r < geom.height; ++r) {
    uint8_t* out = image.ptr<uint8_t>(r);
    uint8_t* m = mask.ptr<uint8_t>(r);
    const Eigen::Vector3d s = (P.q00 + (r + double(shift[size_t(r)]) / geom.spacing_axial_m) * P.dr) * double(kOne);
    int64_t lo, hi;
    int64_t S[3];
    rowSpan(s, P, geom.width, S, lo, hi);
    if (hi < lo) {
      std::fill(out, out + geom.width, uint8_t(0));
      std::fill(m, m + geom.width, uint8_t(0));
      continue;
    }
    clearOutside(out, m, geom.width, lo, hi);
    // fixed-point coordinates fit in int32 inside the box
    int32_t x = int32_t(S[0] + lo * D[0]), y = int32_t(S[1] + lo * D[1]), z = int32_t(S[2] + lo * D[2]);
    const int32_t ddx = int32_t(D[0]), ddy = int32_t(D[1]), ddz = int32_t(D[2]);
    size_t row_cov;
#ifdef VHMMT_RESLICE_AVX2
    if (haveAvx2())
      row_cov = sampleRowAvx2(V, lo, hi, x, y, z, ddx, ddy, ddz, out, m);
    else
#endif
      row_cov = sampleRowScalar(V, lo, hi, x, y, z, ddx, ddy, ddz, out, m);
    covered += row_cov;
  }
  return double(covered) / (double(geom.width) * double(geom.height));
}

ResliceResult reslice(const SweepVolume& volume, const Eigen::Isometry3d& sTu,
                      const ImageGeometry& geom, double indentation_m) {
  ResliceResult r;
  r.coverage = reslice(volume, sTu, geom, r.image, r.mask, indentation_m);
  return r;
}

double resliceReference(const SweepVolume& volume, const Eigen::Isometry3d& sTu,
                        const ImageGeometry& geom, cv::Mat1b& image, cv::Mat1b& mask, double indentation_m) {
  geom.validate();
  image.create(geom.height, geom.width);
  mask.create(geom.height, geom.width);
  const VolumeGrid& g = volume.grid();
  std::vector<float> shift;
  volume.config().compression.rowShifts(geom.height, geom.z0_m, geom.spacing_axial_m, indentation_m, shift);
  size_t covered = 0;
  for (int r = 0; r < geom.height; ++r)
    for (int c = 0; c < geom.width; ++c) {
      const Eigen::Vector3d q = g.sToIndex(sTu * (geom.pixelToProbe(c, r) + Eigen::Vector3d(0, 0, shift[size_t(r)])));
      const double fx = std::floor(q.x()), fy = std::floor(q.y()), fz = std::floor(q.z());
      const int i = int(fx), j = int(fy), k = int(fz);
      double val = 0;
      if (i >= 0 && j >= 0 && k >= 0 && i + 1 < g.nx && j + 1 < g.ny && k + 1 < g.nz) {
        const double ax = q.x() - fx, ay = q.y() - fy, az = q.z() - fz;
        double acc = 0, wsum = 0;
        for (int dz = 0; dz < 2; ++dz)
          for (int dy = 0; dy < 2; ++dy)
            for (int dx = 0; dx < 2; ++dx) {
              const uint8_t v = volume.at(i + dx, j + dy, k + dz);
              if (!v) continue;
              const double w = (dx ? ax : 1 - ax) * (dy ? ay : 1 - ay) * (dz ? az : 1 - az);
              acc += w * v;
              wsum += w;
            }
        if (wsum >= 0.5) val = std::max(1.0, std::round(acc / wsum));
      }
      image(r, c) = uint8_t(val);
      mask(r, c) = val > 0 ? 255 : 0;
      covered += val > 0;
    }
  return double(covered) / (double(geom.width) * double(geom.height));
}

}  // namespace vhmmt::expert

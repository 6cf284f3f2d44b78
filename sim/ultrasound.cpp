#include "sim/ultrasound.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <random>
#include <sstream>
#include <stdexcept>
#include <opencv2/imgcodecs.hpp>

// The per-scatterer loops are cloned per instruction set; the machine picks the clone at load
// time. VHMMT_NO_TARGET_CLONES builds baseline x86-64 code only (tests/sensors/
// ultrasound_isa_test.sh: the clones and the baseline must render the same bytes).
#ifdef VHMMT_NO_TARGET_CLONES
#define VHMMT_CLONES
#else
#define VHMMT_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#endif

namespace vhmmt::sim {

namespace {

constexpr int kGaussTableBits = 12;  // 4096 complex Gaussian scatterer amplitudes
constexpr int kLutShift = 17;        // power LUT: float bits >> 17 (1/64 octave of power)
constexpr int kNoisePad = 8192;
constexpr int kBandImageRows = 32;  // image rows per depth band of the fine grid (renderBands)

void check(bool ok, const std::string& field, double value, const std::string& what) {
  if (!ok) {
    std::ostringstream s;
    s << "UltrasoundConfig." << field << " = " << value << ": " << what;
    throw std::invalid_argument(s.str());
  }
}

// gaussian kernel sampled at integer offsets, unit L2 norm (keeps speckle power constant)
std::vector<float> gaussKernel(double sigma_px, int half) {
  std::vector<float> k(2 * half + 1);
  double s2 = 0.0;
  for (int i = -half; i <= half; ++i) {
    const double v = std::exp(-0.5 * i * i / (sigma_px * sigma_px));
    k[i + half] = static_cast<float>(v);
    s2 += v * v;
  }
  const double n = 1.0 / std::sqrt(s2);
  for (float& v : k) v = static_cast<float>(v * n);
  return k;
}

constexpr int kHashBits = 11;  // tabulation hash period: 2048 cells (0.6 m at 0.3 mm) per axis
constexpr uint32_t kHashMask = (1u << kHashBits) - 1;

struct SplatGrid {
  float* c;  // window of the fine complex grid from fine row org, (re, im) interleaved, `stride`
             // complex samples per row
  int stride, ncol, nrow, nz;
  int org;          // fine row of the window's first row
  float r_lo, r_hi;  // the window's fine rows: a cell's block must start in [r_lo, r_hi)
  float fx0, inv_dx, pad, z0, zinv;
  const float* zlut;   // undeformed depth -> fine row
  const float* gauss;  // complex Gaussian amplitudes
};

/// Two-way elevational beam at image row i (z = (i + 1/2) dz), as buildElevation tabulates it:
/// sigma^2 = s2_focus + s2_slope (z - z_focus)^2; weight amplitude amp_k sigma^(-1/2) x
/// exp(-gauss_k y^2 / (2 sigma^2)) for y^2 / (2 sigma^2) <= q_max. One cell thick (profile off):
/// constant sigma with sigma^2 2 q_max = (h/2)^2 and gauss_k = 0 (uniform weight for |y| <= h/2).
struct ElevBeam {
  float s2_focus = 0, s2_slope = 0, z_focus = 0, dz = 0;
  float amp_k = 0, q_max = 0, gauss_k = 1;
};

/// What the lattice cells of one frame share: hash bit shifts per p axis, the jitter offsets and
/// the beam.
struct SplatRun {
  int sha, shb, shk;
  float ja[3], jb[3], jk[3];  // u offset of a full-cell jitter along p axes a, b, k
  ElevBeam beam;
  int rows, os;
};

constexpr int kRunMax = 256;  // cells per splat batch

/// Lattice cells gathered from one or more runs, splatted together (an oblique plane's runs are
/// only ~10 cells long: batching them keeps the vectorised passes full).
struct SplatBatch {
  int n = 0;
  float zmin = 0, zmax = 0;  // u z range of the cell centres
  alignas(64) uint32_t hs[kRunMax];  // the cell's hash
  alignas(64) float bx[kRunMax], by[kRunMax], bz[kRunMax];  // u position of the cell centre
};

// exp(-q) for q in [0, 8]: Taylor polynomial of exp(-q/16), squared four times (rel. error < 1e-4)
inline float expNeg(float q) {
  const float x = q * (1.0f / 16.0f);
  float p = 1.0f - x * (1.0f - x * (0.5f - x * (1.0f / 6 - x * (1.0f / 24 - x * (1.0f / 120 - x * (1.0f / 720))))));
  p *= p;
  p *= p;
  p *= p;
  return p * p;
}

// pass 1 of a batch (auto-vectorised): jittered scatterer position -> fine-grid column fc, depth
// table coordinate zi, elevation y, and the index of its complex amplitude
VHMMT_CLONES void runPositions(
    const SplatRun& c, const SplatGrid& g, const SplatBatch& b, float* __restrict fc_out, float* __restrict zi_out,
    float* __restrict y_out, int* __restrict gi_out) {
  constexpr float kj = 1.0f / 1024.0f, kj0 = 0.5f - 0.5f / 1024.0f;
  const int sha = c.sha, shb = c.shb, shk = c.shk, n = b.n;
  const float a0 = c.ja[0], a1 = c.ja[1], a2 = c.ja[2], j0 = c.jb[0], j1 = c.jb[1], j2 = c.jb[2];
  const float k0 = c.jk[0], k1 = c.jk[1], k2 = c.jk[2];
  const float inv_dx = g.inv_dx, fx0 = g.fx0, z0 = g.z0, zinv = g.zinv;
  const uint32_t* __restrict hsv = b.hs;
  const float* __restrict bx = b.bx;
  const float* __restrict by = b.by;
  const float* __restrict bz = b.bz;
  for (int t = 0; t < n; ++t) {
    const uint32_t hs = hsv[t];
    const float ja = float(int((hs >> sha) & 1023u)) * kj - kj0;
    const float jb = float(int((hs >> shb) & 1023u)) * kj - kj0;
    const float jk = float(int((hs >> shk) & 1023u)) * kj - kj0;
    fc_out[t] = (bx[t] + ja * a0 + jb * j0 + jk * k0) * inv_dx + fx0;
    y_out[t] = by[t] + ja * a1 + jb * j1 + jk * k1;
    zi_out[t] = (bz[t] + ja * a2 + jb * j2 + jk * k2 - z0) * zinv;
    gi_out[t] = int(((hs * 0x9E3779B1u) >> (32 - kGaussTableBits)) * 2u);
  }
}

// depth table (undeformed depth coordinate -> fine row, unpadded) at a continuous coordinate
inline float depthTable(const SplatGrid& g, float zi) {
  const float zic = std::clamp(zi, 0.0f, float(g.nz) - 1e-3f);
  const int zk = int(zic);
  return g.zlut[zk] + (zic - float(zk)) * (g.zlut[zk + 1] - g.zlut[zk]);
}

// pass 2, general (scalar: table reads): depth table coordinate -> fine row (padded), image row
void runDepths(const SplatGrid& g, int n, int rows, int os, const float* __restrict zi_in, float* __restrict fr_out,
               float* __restrict row_out) {
  const float inv_os = 1.0f / float(os);
  for (int t = 0; t < n; ++t) {
    const float frr = depthTable(g, zi_in[t]);
    fr_out[t] = frr + g.pad;
    row_out[t] = float(std::clamp(int(frr * inv_os), 0, rows - 1));
  }
}

// pass 2 for a batch whose cells span at most kQuadSpan table entries (auto-vectorised): the
// depth table as the parabola through its values at the ends and the middle of the span (the
// table samples a smooth map 4 times per image row; over <= 2 mm the parabola is within ~1e-3
// fine rows of it)
VHMMT_CLONES void runDepthsQuad(
    const SplatGrid& g, int n, int rows, int os, float z_lo, float c0, float c1, float c2,
    const float* __restrict zi_in, float* __restrict fr_out, float* __restrict row_out) {
  const float nz = float(g.nz) - 1e-3f, inv_os = 1.0f / float(os), pad = g.pad;
  for (int t = 0; t < n; ++t) {
    const float x = std::min(std::max(zi_in[t], 0.0f), nz) - z_lo;
    const float frr = c0 + x * (c1 + x * c2);
    fr_out[t] = frr + pad;
    row_out[t] = float(std::min(std::max(int(frr * inv_os), 0), rows - 1));
  }
}

constexpr float kQuadSpan = 64.0f;  // table entries (16 image rows, ~2 mm)

// pass 2: the parabola when the batch's depth span is short (every batch of a plane near
// the lattice axes), else the table
void batchDepths(const SplatRun& c, const SplatGrid& g, const SplatBatch& b, const float* zi, float* fr, float* row) {
  // depth coordinates of the batch: its cell centres +- the jitter reach
  const int n = b.n;
  const float jr = 0.5f * (std::abs(c.ja[2]) + std::abs(c.jb[2]) + std::abs(c.jk[2]));
  const float nz = float(g.nz) - 1e-3f;
  const float lo = std::clamp((b.zmin - jr - g.z0) * g.zinv, 0.0f, nz);
  const float hi = std::clamp((b.zmax + jr - g.z0) * g.zinv, 0.0f, nz);
  if (!(hi - lo <= kQuadSpan)) return runDepths(g, n, c.rows, c.os, zi, fr, row);
  const float h = 0.5f * (hi - lo);
  const float f0 = depthTable(g, lo), f1 = depthTable(g, lo + h), f2 = depthTable(g, hi);
  const float c2 = h > 1e-3f ? (f2 - 2.0f * f1 + f0) / (2.0f * h * h) : 0.0f;
  const float c1 = h > 1e-3f ? (f1 - f0) / h - c2 * h : 0.0f;
  runDepthsQuad(g, n, c.rows, c.os, lo, f0, c1, c2, zi, fr, row);
}

// pass 3 (auto-vectorised): the weights of the left and right columns of the scatterer's 2 x 2
// block (wl, wr: its elevational weight at its image row, 0 for a cell outside the slab or the
// band), the block's grid offset (floats) and the fractional row inside it (fr)
VHMMT_CLONES void runWeights(
    const ElevBeam& e, const SplatGrid& g, int n, const float* __restrict zi, const float* __restrict y,
    const float* __restrict row, const float* __restrict fc, float* __restrict fr,
    float* __restrict wl, float* __restrict wr, int* __restrict off) {
  const int stride = g.stride;
  const float nz = float(g.nz) - 1e-3f, ncol = float(g.ncol) - 1e-3f, nrow = float(g.nrow) - 1e-3f;
  const float s2f = e.s2_focus, s2s = e.s2_slope, dz = e.dz, zf = e.z_focus, qmax = e.q_max, amp_k = e.amp_k;
  const float gk = e.gauss_k, r_lo = g.r_lo, r_hi = g.r_hi;
  const int org = g.org;
  for (int t = 0; t < n; ++t) {
    const float dzr = (row[t] + 0.5f) * dz - zf;
    const float inv_s2 = 1.0f / (s2f + s2s * dzr * dzr);
    const float q = 0.5f * y[t] * y[t] * inv_s2;
    const bool in_slab = q <= qmax;
    const float qc = gk * (q < qmax ? q : qmax);
    const float amp = amp_k * __builtin_sqrtf(__builtin_sqrtf(inv_s2)) * expNeg(qc);
    const bool ok = (zi[t] >= 0.0f) & (zi[t] <= nz) & (fc[t] >= 0.0f) & (fc[t] <= ncol) & (fr[t] >= 0.0f) &
                    (fr[t] <= nrow) & (fr[t] >= r_lo) & (fr[t] < r_hi) & in_slab;
    const float okf = ok ? 1.0f : 0.0f;
    const int c0 = ok ? int(fc[t]) : 0, r0 = ok ? int(fr[t]) : org;  // weight 0: zeros at the window's origin
    off[t] = 2 * ((r0 - org) * stride + c0);
    const float u = okf * (fc[t] - float(c0)), wt = okf * amp;  // bilinear weights inside the cell
    fr[t] = okf * (fr[t] - float(r0));
    wl[t] = wt - u * wt;
    wr[t] = u * wt;
  }
}

typedef float v4f __attribute__((vector_size(16)));

// += a 2 x 2 block of complex samples (two adjacent samples in two rows)
inline void addBlock(float* p, size_t row_floats, v4f top, v4f bot) {
  v4f x;
  std::memcpy(&x, p, sizeof x);
  x += top;
  std::memcpy(p, &x, sizeof x);
  std::memcpy(&x, p + row_floats, sizeof x);
  x += bot;
  std::memcpy(p + row_floats, &x, sizeof x);
}

typedef double v2d __attribute__((vector_size(16)));

// {p[0], p[1], p[0], p[1]} (one 8-byte load into a register)
inline v4f pairTwice(const float* p) {
  double d;
  std::memcpy(&d, p, sizeof d);
  return (v4f)(v2d{d, d});
}

// {a, a, b, b}
inline v4f spread(float a, float b) { return v4f{a, a, b, b}; }

// a batch of lattice cells: weights (vectorised), then a bilinear splat of each complex
// amplitude onto the fine grid
VHMMT_CLONES void splatBatch(const SplatRun& c, const SplatGrid& g, const SplatBatch& b) {
  alignas(64) float fc[kRunMax], zi[kRunMax], y[kRunMax], fr[kRunMax], row[kRunMax];
  alignas(64) float wl[kRunMax], wr[kRunMax];
  alignas(64) int gi[kRunMax], off[kRunMax];
  const int n = b.n;
  const size_t row_floats = 2 * size_t(g.stride);
  runPositions(c, g, b, fc, zi, y, gi);
  batchDepths(c, g, b, zi, fr, row);
  runWeights(c.beam, g, n, zi, y, row, fc, fr, wl, wr, off);
  // cells 4 apart along a run land >= 4 columns apart: a read-modify-write seldom waits for the
  // overlapping store of the cell just before it (store-to-load forwarding). No branch on the
  // weight: a cell outside the slab adds zeros (its branch mispredicted wherever slab and band
  // edges cut the runs: -7 % transverse, -14 % oblique frame time)
  float* const grid = g.c;
  const float* const gauss = g.gauss;
  for (int t0 = 0; t0 < 4; ++t0)
    for (int t = t0; t < n; t += 4) {
      const float v = fr[t];
      const v4f a = spread(wl[t], wr[t]) * pairTwice(gauss + gi[t]);
      addBlock(grid + off[t], row_floats, a * (1 - v), a * v);
    }
}

// splats a non-empty batch and empties it
void flushBatch(const SplatRun& run, const SplatGrid& sp, SplatBatch& batch) {
  if (batch.n > 0) splatBatch(run, sp, batch);
  batch.n = 0;
}

// cnt cells of a run: hash hak ^ tb[t], centre b + t st (auto-vectorised)
VHMMT_CLONES void gatherCells(
    int cnt, uint32_t hak, const uint32_t* __restrict tb, const float* b, const float* st, uint32_t* __restrict hs,
    float* __restrict bx, float* __restrict by, float* __restrict bz) {
  const float b0 = b[0], b1 = b[1], b2 = b[2], s0 = st[0], s1 = st[1], s2 = st[2];
  for (int t = 0; t < cnt; ++t) {
    hs[t] = hak ^ tb[t];
    const float ft = float(t);
    bx[t] = b0 + ft * s0;
    by[t] = b1 + ft * s1;
    bz[t] = b2 + ft * s2;
  }
}

// appends cells i0..i1 of a run (cell centre P + i Ub, hash hak ^ tb[i]; z range [z_lo, z_hi])
// to the batch, splatting it whenever it fills
void gatherRun(const Eigen::Vector3d& P, const Eigen::Vector3d& Ub, int i0, int i1, uint32_t hak,
               const uint32_t* tb, float z_lo, float z_hi, const SplatRun& run, const SplatGrid& sp,
               SplatBatch& batch) {
  const float s0 = float(Ub.x()), s1 = float(Ub.y()), s2 = float(Ub.z());
  for (int i = i0; i <= i1;) {
    if (batch.n == kRunMax) flushBatch(run, sp, batch);
    // up to the batch's room and to where the hash table of axis b wraps
    const int to_wrap = int(kHashMask + 1 - (uint32_t(i) & kHashMask));
    const int cnt = std::min({i1 - i + 1, kRunMax - batch.n, to_wrap}), m = batch.n;
    const Eigen::Vector3d B = P + double(i) * Ub;
    const float b[3] = {float(B.x()), float(B.y()), float(B.z())}, st[3] = {s0, s1, s2};
    gatherCells(cnt, hak, tb + (uint32_t(i) & kHashMask), b, st, batch.hs + m, batch.bx + m, batch.by + m,
                batch.bz + m);
    batch.zmin = m == 0 ? z_lo : std::min(batch.zmin, z_lo);
    batch.zmax = m == 0 ? z_hi : std::max(batch.zmax, z_hi);
    batch.n += cnt;
    i += cnt;
  }
}

constexpr int kLineChunk = 64;  // lattice lines whose cell ranges are found together

/// The lattice lines of one band: line (ia, ik) has cell centres P + t Ub (u), P = U0 + ia Ua +
/// ik Uk. A cell is walked if its centre lies within the lateral reach, the padded grid's depths,
/// the band (half-open, so adjacent bands split a line exactly) and the slab at its depth.
struct LatticeLines {
  Eigen::Vector3d U0, Ua, Ub, Uk;
  double x_reach = 0, z_mid = 0, z_half = 0, y_jitter = 0;  // y_jitter: added to the slab's reach
  double band_lo = 0, band_hi = 0;
  double dz = 0;                 // image row height
  const float* reach = nullptr;  // per image row r: the slab's half-thickness over rows r +- 1 (m)
  int rows = 0, t_lo = 0, t_hi = 0;

  // the slab's half-thickness over image rows r +- 1 at depth z
  double reachAt(double z) const;
};

// max / min by value (std::max returns a reference: a select of addresses defeats vectorising)
inline double maxv(double a, double b) { return a > b ? a : b; }
inline double minv(double a, double b) { return a < b ? a : b; }

// the image row (as a double) of depth z, rows dz apart, clamped to [0, rmax]
inline double rowOfDepth(double z, double dz, double rmax) { return minv(maxv(std::floor(z / dz + 0.5), 0.0), rmax); }

double LatticeLines::reachAt(double z) const { return double(reach[int(rowOfDepth(z, dz, rows - 1))]); }

// t range [lo, hi] (doubles holding integers) narrowed to |p + t s| <= r; flat axis (|s| < 1e-12):
// unchanged if |p| <= r, else emptied. Divides (a reciprocal moves bounds by an ulp, and the
// slab bound is not strictly conservative: a moved bound could change an image).
inline void clipLine(double p, double s, bool flat, double r, double& lo, double& hi) {
  const double t0 = (-r - p) / s, t1 = (r - p) / s;
  const bool out = std::abs(p) > r;
  lo = maxv(lo, flat ? (out ? 1e18 : -1e18) : std::ceil(minv(t0, t1)));
  hi = minv(hi, flat ? 1e18 : std::floor(maxv(t0, t1)));
}

// cells [i0, i1] of lines (ia, k0 + m), m < n, with Pa = U0 + ia Ua (empty: i0 > i1): the
// constraints of LatticeLines, vectorised across lines (one line at a time, each constraint's
// early exit made the walk latency-bound: ~50 ns a line on an oblique plane)
VHMMT_CLONES void lineRanges(
    const LatticeLines& L, const Eigen::Vector3d& Pa, int k0, int n, int* __restrict i0, int* __restrict i1) {
  const double pax = Pa.x(), pay = Pa.y(), paz = Pa.z(), ukx = L.Uk.x(), uky = L.Uk.y(), ukz = L.Uk.z();
  const double sx = L.Ub.x(), sy = L.Ub.y(), sz = L.Ub.z();
  const bool up = sz > 0, x_flat = std::abs(sx) < 1e-12, y_flat = std::abs(sy) < 1e-12, z_flat = std::abs(sz) < 1e-12;
  const double xr = L.x_reach, zm = L.z_mid, zh = L.z_half, yj = L.y_jitter, b0 = L.band_lo, b1 = L.band_hi;
  const double t_lo = L.t_lo, t_hi = L.t_hi, dz = L.dz, rmax = L.rows - 1;
  const float* __restrict reach = L.reach;
  for (int m = 0; m < n; ++m) {
    const double km = double(k0 + m);
    const double px = pax + km * ukx, py = pay + km * uky, pz = paz + km * ukz;
    double lo = t_lo, hi = t_hi;
    clipLine(px, sx, x_flat, xr, lo, hi);
    clipLine(pz - zm, sz, z_flat, zh, lo, hi);
    // the band, half-open
    const double u0 = (b0 - pz) / sz, u1 = (b1 - pz) / sz;
    const bool in_band = pz >= b0 && pz < b1;
    const double b_lo = up ? std::ceil(u0) : std::floor(u1) + 1.0, b_hi = up ? std::ceil(u1) - 1.0 : std::floor(u0);
    lo = maxv(lo, z_flat ? (in_band ? -1e18 : 1e18) : b_lo);
    hi = minv(hi, z_flat ? 1e18 : b_hi);
    // the slab at the line's ends (its half-thickness is convex in depth)
    const float e0 = reach[int(rowOfDepth(pz + lo * sz, dz, rmax))], e1 = reach[int(rowOfDepth(pz + hi * sz, dz, rmax))];
    clipLine(py, sy, y_flat, double(e0 > e1 ? e0 : e1) + yj, lo, hi);
    i0[m] = int(minv(maxv(lo, -1e9), 1e9));
    i1[m] = int(minv(maxv(hi, -1e9), 1e9));
  }
}

/// Tabulation hashes of the lattice index along p axes a, b, k.
struct LineHashes {
  const uint32_t *a, *b, *k;
};

/// The lines walked: ia in [a_lo, a_hi], ik in [k_lo, k_hi].
struct LineBox {
  int a_lo, a_hi, k_lo, k_hi;
};

// splats the cells of the box's lines in batches; a batch closes when full or when a line would
// widen its depth span past span_max, the quadratic depth map's (beyond it the table is read per
// cell)
void walkLines(const LatticeLines& lines, const LineHashes& hash, const LineBox& box, double span_max,
               const SplatRun& run, const SplatGrid& sp) {
  const Eigen::Vector3d& Ub = lines.Ub;
  const int a_lo = box.a_lo, a_hi = box.a_hi, k_lo = box.k_lo, k_hi = box.k_hi;
  SplatBatch batch;
  int i0[kLineChunk], i1[kLineChunk];
  for (int ia = a_lo; ia <= a_hi; ++ia) {
    const uint32_t ha = hash.a[uint32_t(ia) & kHashMask];
    const Eigen::Vector3d Pa = lines.U0 + double(ia) * lines.Ua;
    for (int k0 = k_lo; k0 <= k_hi; k0 += kLineChunk) {
      const int n = std::min(kLineChunk, k_hi - k0 + 1);
      lineRanges(lines, Pa, k0, (n + 7) & ~7, i0, i1);  // whole vectors of 8 lines (the rest unused)
      for (int m = 0; m < n; ++m) {
        if (i0[m] > i1[m]) continue;
        const int ik = k0 + m;
        const Eigen::Vector3d P = Pa + double(ik) * lines.Uk;
        const double z0r = P.z() + i0[m] * Ub.z(), z1r = P.z() + i1[m] * Ub.z();
        if (batch.n > 0 && std::max<double>(batch.zmax, std::max(z0r, z1r)) -
                                   std::min<double>(batch.zmin, std::min(z0r, z1r)) > span_max)
          flushBatch(run, sp, batch);
        gatherRun(P, Ub, i0[m], i1[m], ha ^ hash.k[uint32_t(ik) & kHashMask], hash.b, float(std::min(z0r, z1r)),
                  float(std::max(z0r, z1r)), run, sp, batch);
      }
    }
  }
  flushBatch(run, sp, batch);
}

// one image row: reflectivity (0 outside the block) and amplitude transmission per pixel
// (gel / blood attenuation, refraction loss on walls at grazing incidence, 0 in air)
VHMMT_CLONES void tissueRow(
    int W, float x0, float dx, float P0, float P1, float P2, float e0, float e1, float e2, float hx, float hy,
    float ztop, float zbot, float bg, float dl, float wall, float smin, float s_gel, float s_blood, float k_shadow,
    const float* __restrict vcls, const float* __restrict cosang, float* __restrict rf, float* __restrict st) {
  for (int j = 0; j < W; ++j) {
    const float xj = x0 + static_cast<float>(j) * dx;
    const float p0 = P0 + xj * e0, p1 = P1 + xj * e1, p2 = P2 + xj * e2;
    const float ins = (p0 <= hx && p0 >= -hx && p1 <= hy && p1 >= -hy && p2 <= ztop && p2 >= zbot) ? 1.0f : 0.0f;
    const float vc = vcls[j];
    const float ca = cosang[j];
    const float rw = wall * (smin + (1.0f - smin) * ca);
    const float r = bg + (vc == 2.0f ? dl : 0.0f) + (vc == 1.0f ? rw - bg : 0.0f);
    rf[j] = ins * r;
    const float g = (1.0f - ca) * (1.0f - ca);
    const float sw = s_gel * (1.0f - k_shadow * g);
    st[j] = ins * (vc == 2.0f ? s_blood : (vc == 1.0f ? sw : s_gel));
  }
}

// out = one image row of reflectivity spread over the fine grid's padded row, (re, im) alike:
// out[2 m] = out[2 m + 1] = rf[clamp(m - kl, 0, W - 1)], m < stride
VHMMT_CLONES void expandRow(
    int W, int kl, int stride, const float* __restrict rf, float* __restrict out) {
  for (int m = 0; m < kl; ++m) out[2 * m] = out[2 * m + 1] = rf[0];
  for (int j = 0; j < W; ++j) out[2 * (j + kl)] = out[2 * (j + kl) + 1] = rf[j];
  for (int m = kl + W; m < stride; ++m) out[2 * m] = out[2 * m + 1] = rf[W - 1];
}

// g[m] *= w[m]
VHMMT_CLONES void scaleRow(size_t n, const float* __restrict w, float* __restrict g) {
  for (size_t m = 0; m < n; ++m) g[m] *= w[m];
}

typedef float v16f __attribute__((vector_size(64)));

// out[m] = sum_t k[t] in[t * step + m] over n floats, taps accumulated in registers 16 floats at
// a time (each output is written once)
inline void firRow(int n, int taps, size_t step, const float* __restrict k, const float* __restrict in,
                   float* __restrict out) {
  int m = 0;
  for (; m + 16 <= n; m += 16) {
    v16f acc = {};
    for (int t = 0; t < taps; ++t) {
      v16f x;
      std::memcpy(&x, in + t * step + m, sizeof x);
      acc += k[t] * x;
    }
    std::memcpy(out + m, &acc, sizeof acc);
  }
  for (; m < n; ++m) {
    float acc = 0.0f;
    for (int t = 0; t < taps; ++t) acc += k[t] * in[t * step + m];
    out[m] = acc;
  }
}

// out[j] = sum_t k[t] in[j + t - hw] over W complex samples ((re, im) interleaved), in padded
// by >= hw samples on both sides
VHMMT_CLONES void lateralRow(
    int W, int hw, const float* __restrict k, const float* __restrict in, float* __restrict out) {
  firRow(2 * W, 2 * hw + 1, 2, k, in - 2 * hw, out);
}

// out[m] = sum_t k[t] in[t * stride + m] over n floats: the axial filter of one row
VHMMT_CLONES void axialRow(
    int n, int taps, size_t stride, const float* __restrict k, const float* __restrict in, float* __restrict out) {
  firRow(n, taps, stride, k, in, out);
}

struct OutputRowArgs {
  int W;
  const float* iq;   // lateral-filtered IQ of the row, (re, im) interleaved
  float gain;        // TGC x focal gain
  float tgc;         // noise and reverberation see the TGC only
  const float* nr;
  const float* ni;
  float rev_c, rev_u;     // reverberation band amplitude of this row (coupled, uncoupled face)
  const float* rev_tex;   // per-column texture of the reverberation
  const float* col_cpl;   // per-column coupling
  const float* step;      // per-pixel transmission of this row
  float* col_att;
  float* pw;              // scratch: power
  const uint8_t* lut;
  uint8_t* img;
  float* env;
};

// power of one row after attenuation, TGC, coupling, reverberation and noise; col_att advances
// by this row's transmission (restrict parameters: the loop vectorises)
VHMMT_CLONES void powerRow(
    int W, const float* __restrict iq, float gain, float tgc, const float* __restrict nr, const float* __restrict ni,
    float rev_c, float rev_u, const float* __restrict tex, const float* __restrict cpl, const float* __restrict st,
    float* __restrict col_att, float* __restrict pw) {
  for (int j = 0; j < W; ++j) {
    const float g = col_att[j] * gain;
    const float rev = tgc * tex[j] * (rev_c * cpl[j] + rev_u * (1.0f - cpl[j]));
    const float re = iq[2 * j] * g + nr[j] * tgc + rev;
    const float im = iq[2 * j + 1] * g + ni[j] * tgc;
    pw[j] = re * re + im * im;
    col_att[j] *= st[j];
  }
}

// attenuation, TGC, coupling, reverberation, noise, log compression (LUT) for one row
void outputRow(const OutputRowArgs& a) {
  const int W = a.W;
  const float* pw = a.pw;
  powerRow(W, a.iq, a.gain, a.tgc, a.nr, a.ni, a.rev_c, a.rev_u, a.rev_tex, a.col_cpl, a.step, a.col_att, a.pw);
  const uint8_t* __restrict lut = a.lut;
  uint8_t* __restrict img = a.img;
  for (int j = 0; j < W; ++j) {
    uint32_t bits;
    std::memcpy(&bits, &pw[j], sizeof bits);
    img[j] = lut[bits >> kLutShift];
  }
  if (a.env)
    for (int j = 0; j < W; ++j) a.env[j] = std::sqrt(pw[j]);
}

// the elevational beam of the lens (one-way FWHM sqrt((1.02 lambda z_f / A_y)^2 + (0.5 A_y |z - z_f| /
// z_f)^2), sigma_2way = FWHM / (2.3548 sqrt 2)) and the splat weight: a scatterer of a cell of
// volume h^3 at elevation y carries amplitude sqrt(h^3 / (sigma sqrt(pi) dA)) exp(-y^2 / (2 sigma^2)),
// dA the area of one fine-grid sample, so the mean speckle power does not depend on sigma
ElevBeam elevBeam(const UltrasoundConfig& cfg, double c, double dx, double dz, double dzf) {
  const double lambda = c / cfg.center_frequency_hz;
  const double ay = cfg.elevation_aperture_m, zf = cfg.elevation_focus_m, h = cfg.lattice_spacing_m;
  const double k = 1.0 / (2.3548 * 2.3548 * 2.0);
  ElevBeam e;
  e.z_focus = float(zf);
  e.dz = float(dz);
  e.q_max = float(0.5 * cfg.elevation_extent_sigmas * cfg.elevation_extent_sigmas);
  if (cfg.elevation_profile) {
    e.s2_focus = float(std::pow(1.02 * lambda * zf / ay, 2) * k);
    e.s2_slope = float(std::pow(0.5 * ay / zf, 2) * k);
    e.amp_k = float(std::sqrt(h * h * h / (std::sqrt(M_PI) * dx * dzf)));
  } else {  // one cell thick, uniform: integral of w^2 over y is h
    const double s2 = 0.25 * h * h / (2.0 * e.q_max);
    e.s2_focus = float(s2);
    e.amp_k = float(std::sqrt(h * h / (dx * dzf)) * std::pow(s2, 0.25));
    e.gauss_k = 0.0f;
  }
  return e;
}

/// Checks every config value against its valid range.
/// @throws std::invalid_argument naming the offending field and value.
void checkConfig(const UltrasoundConfig& cfg) {
  check(cfg.lateral_px >= 8 && cfg.lateral_px <= 4096, "lateral_px", cfg.lateral_px, "must be in [8, 4096]");
  check(cfg.axial_px >= 8 && cfg.axial_px <= 4096, "axial_px", cfg.axial_px, "must be in [8, 4096]");
  check(cfg.width_m > 0.001 && cfg.width_m < 0.5, "width_m", cfg.width_m, "must be in (1 mm, 0.5 m)");
  check(cfg.depth_m > 0.001 && cfg.depth_m < 0.5, "depth_m", cfg.depth_m, "must be in (1 mm, 0.5 m)");
  check(cfg.center_frequency_hz >= 0.5e6 && cfg.center_frequency_hz <= 50e6, "center_frequency_hz",
        cfg.center_frequency_hz, "must be in [0.5, 50] MHz");
  check(cfg.fractional_bandwidth > 0.05 && cfg.fractional_bandwidth <= 2.0, "fractional_bandwidth",
        cfg.fractional_bandwidth, "must be in (0.05, 2]");
  check(cfg.element_pitch_m > 0 && cfg.active_elements >= 1, "active_elements", cfg.active_elements,
        "needs a positive pitch and >= 1 element");
  check(cfg.transmit_focus_m > 0, "transmit_focus_m", cfg.transmit_focus_m, "must be > 0");
  check(cfg.receive_f_number_min > 0.1, "receive_f_number_min", cfg.receive_f_number_min, "must be > 0.1");
  check(cfg.dynamic_range_db >= 10 && cfg.dynamic_range_db <= 120, "dynamic_range_db",
        cfg.dynamic_range_db, "must be in [10, 120] dB");
  check(cfg.lattice_spacing_m >= 1e-5 && cfg.lattice_spacing_m <= 1e-3, "lattice_spacing_m",
        cfg.lattice_spacing_m, "must be in [0.01, 1] mm");
  check(cfg.strain_decay_m > 1e-4, "strain_decay_m", cfg.strain_decay_m, "must be > 0.1 mm");
  check(cfg.min_minor_axis_fraction > 0 && cfg.min_minor_axis_fraction <= 1, "min_minor_axis_fraction",
        cfg.min_minor_axis_fraction, "must be in (0, 1]");
  check(cfg.display_sigma_px >= 0 && cfg.display_sigma_px < 4, "display_sigma_px",
        cfg.display_sigma_px, "must be in [0, 4)");

  check(cfg.apodization_widening >= 1 && cfg.apodization_widening <= 3, "apodization_widening",
        cfg.apodization_widening, "must be in [1, 3]");
  check(cfg.elevation_aperture_m > 1e-4 && cfg.elevation_aperture_m < 0.05, "elevation_aperture_m",
        cfg.elevation_aperture_m, "must be in (0.1, 50) mm");
  check(cfg.elevation_focus_m > 1e-3, "elevation_focus_m", cfg.elevation_focus_m, "must be > 1 mm");
  check(cfg.elevation_extent_sigmas >= 1 && cfg.elevation_extent_sigmas <= 4, "elevation_extent_sigmas",
        cfg.elevation_extent_sigmas, "must be in [1, 4]");
  check(cfg.axial_oversample >= 1 && cfg.axial_oversample <= 7 && cfg.axial_oversample % 2 == 1,
        "axial_oversample", cfg.axial_oversample, "must be odd, in [1, 7]");
  check(cfg.scatterer_jitter >= 0 && cfg.scatterer_jitter <= 1, "scatterer_jitter", cfg.scatterer_jitter,
        "must be in [0, 1]");
  check(cfg.reverb_spacing_m > 1e-5 && cfg.reverb_bounces >= 0 && cfg.reverb_bounces <= 64, "reverb_spacing_m",
        cfg.reverb_spacing_m, "needs spacing > 0.01 mm and 0..64 bounces");
  check(cfg.edge_shadow_db_per_mm >= 0 && cfg.edge_shadow_db_per_mm <= 60, "edge_shadow_db_per_mm",
        cfg.edge_shadow_db_per_mm, "must be in [0, 60]");
  for (double v : cfg.tgc_slider_db)
    check(std::abs(v) <= 60, "tgc_slider_db", v, "each slider must be within +-60 dB");
}

void writeMatrixJson(std::ostream& o, const Eigen::Isometry3d& T) {
  o << "[";
  for (int r = 0; r < 4; ++r) {
    o << "[";
    for (int c = 0; c < 4; ++c) o << T.matrix()(r, c) << (c < 3 ? ", " : "");
    o << "]" << (r < 3 ? ", " : "");
  }
  o << "]";
}

}  // namespace

UltrasoundSimulator::UltrasoundSimulator(const PhantomSpec& phantom, const UltrasoundConfig& cfg)
    : phantom_(phantom), cfg_(cfg) {
  checkConfig(cfg);
  W_ = cfg.lateral_px;
  H_ = cfg.axial_px;
  OS_ = cfg.axial_oversample;
  HF_ = H_ * OS_;
  dx_ = cfg.width_m / W_;
  dz_ = cfg.depth_m / H_;
  dzf_ = dz_ / OS_;
  buildKernels();
  buildElevation();
  buildReverb();
  buildTgc();
  buildRandomFields();
  // vessel centrelines as straight segments, phantom frame
  for (const auto& v : phantom.vessels)
    for (size_t k = 0; k + 1 < v.centerline.size(); ++k)
      segments_.push_back({v.centerline[k], v.centerline[k + 1], v.radius_m, v.wall_thickness_m,
                           v.compliance});
  allocateScratch();
  buildLut();
}

void UltrasoundSimulator::buildRandomFields() {
  // tissue-fixed scatterer amplitudes: circular complex Gaussian, E|a|^2 = 1
  std::mt19937 rng(cfg_.speckle_seed);
  std::normal_distribution<float> nd(0.0f, static_cast<float>(std::sqrt(0.5)));
  gauss_.resize(2u << kGaussTableBits);
  for (float& g : gauss_) g = nd(rng);
  std::uniform_int_distribution<uint32_t> ud;
  for (auto& t : hash_) {
    t.resize(1u << kHashBits);
    for (uint32_t& v : t) v = ud(rng);
  }
  // electronic noise field (power noise_floor_db re. the gel background, before TGC)
  const float bg = static_cast<float>(phantom_.tissue.background_echo);
  const float namp = cfg_.electronic_noise
                         ? static_cast<float>(std::pow(10.0, cfg_.noise_floor_db / 20.0)) * std::max(bg, 1e-6f)
                         : 0.0f;
  // its own generator and distribution: the noise does not depend on how many scatterer values
  // were drawn (a shared normal_distribution carries a spare value over an odd count)
  std::mt19937 nrng(cfg_.speckle_seed ^ 0xA5A5A5A5u);
  std::normal_distribution<float> nnd(0.0f, static_cast<float>(std::sqrt(0.5)));
  const size_t nn = static_cast<size_t>(W_) * H_ + kNoisePad;
  noise_re_.resize(nn);
  noise_im_.resize(nn);
  for (size_t k = 0; k < nn; ++k) {
    noise_re_[k] = namp * nnd(nrng);
    noise_im_[k] = namp * nnd(nrng);
  }
}

void UltrasoundSimulator::allocateScratch() {
  stride_ = W_ + 2 * KL_ + 1;
  PADF_ = KA_ + 2;
  // the window of the fine grid: one band of fine rows, the jitter and the axial filter's reach
  // (renderBands grows it if a pose needs more)
  const int window_rows = std::min(kBandImageRows * OS_ + 2 * KA_ + 16, HF_ + 2 * PADF_);
  fgrid_.assign(2 * static_cast<size_t>(window_rows) * stride_, 0.0f);  // complex, (re, im) interleaved
  rowc_.assign(2 * static_cast<size_t>(stride_), 0.0f);
  reflx_.assign(2 * static_cast<size_t>(stride_), 0.0f);
  cosang_.assign(static_cast<size_t>(W_) * H_, 0.0f);
  vcls_.assign(static_cast<size_t>(W_) * H_, 0);
  refl_.assign(static_cast<size_t>(W_) * H_, 0.0f);
  step_.assign(static_cast<size_t>(W_) * H_, 0.0f);
  iq_.assign(2 * static_cast<size_t>(W_), 0.0f);
  pw_.assign(W_, 0.0f);
  cls_row_.assign(W_, 0.0f);
  row_z0_.resize(H_);
  col_att_.resize(W_);
  col_cpl_.resize(W_);
}

void UltrasoundSimulator::buildKernels() {
  const double c = phantom_.tissue.speed_of_sound_mps;
  const double f0 = cfg_.center_frequency_hz;
  const double lambda = c / f0;
  const double ds = cfg_.display_sigma_px;
  // The scatterers are splatted bilinearly (a 1-sample tent: variance 1/6 sample^2); the filters
  // supply the rest of the PSF, so tent (x) filter = pulse/beam (x) display filter.
  // axial: pulse-echo Gaussian envelope; -6 dB bandwidth B f0 -> sigma_t = sqrt(2 ln 2)/(pi B f0)
  const double sigma_t = std::sqrt(2.0 * std::log(2.0)) / (M_PI * cfg_.fractional_bandwidth * f0);
  ax_sigma_m_ = 0.5 * c * sigma_t;
  const double sa2 = std::pow(ax_sigma_m_ / dzf_, 2) + std::pow(ds * OS_, 2) - 1.0 / 6.0;
  const double sa_px = std::sqrt(std::max(sa2, 0.05));
  KA_ = std::max(1, static_cast<int>(std::ceil(3.0 * sa_px)));
  ax_kernel_ = gaussKernel(sa_px, KA_);

  // lateral: two-way beam = transmit (fixed focus, geometric spread off focus) x receive
  // (dynamic focus at F# >= receive_f_number_min until the active aperture is full), widened by
  // the apodization
  const double a_act = std::min(cfg_.active_elements * cfg_.element_pitch_m, cfg_.width_m);
  const double zf = cfg_.transmit_focus_m;
  lat_sigma_m_.resize(H_);
  std::vector<double> sl_px(H_);
  KL_ = 1;
  for (int i = 0; i < H_; ++i) {
    const double z = (i + 0.5) * dz_;
    const double fnum_rx = std::max(cfg_.receive_f_number_min, z / a_act);
    const double s_rx = 1.02 * lambda * fnum_rx / 2.3548;
    const double fwhm_f = 1.02 * lambda * zf / a_act;
    const double spread = 0.5 * a_act * std::abs(z - zf) / zf;
    const double s_tx = std::sqrt(fwhm_f * fwhm_f + spread * spread) / 2.3548;
    const double s = cfg_.apodization_widening / std::sqrt(1.0 / (s_tx * s_tx) + 1.0 / (s_rx * s_rx));
    lat_sigma_m_[i] = s;
    sl_px[i] = std::sqrt(std::max(std::pow(s / dx_, 2) + ds * ds - 1.0 / 6.0, 0.05));
    KL_ = std::max(KL_, static_cast<int>(std::ceil(3.0 * sl_px[i])));
  }
  lat_kernel_.assign(static_cast<size_t>(H_) * (2 * KL_ + 1), 0.0f);
  lat_half_.resize(H_);
  for (int i = 0; i < H_; ++i) {
    const int h = std::max(1, static_cast<int>(std::ceil(3.0 * sl_px[i])));
    lat_half_[i] = h;
    const auto k = gaussKernel(sl_px[i], h);
    std::copy(k.begin(), k.end(), lat_kernel_.begin() + static_cast<size_t>(i) * (2 * KL_ + 1));
  }
}

void UltrasoundSimulator::buildElevation() {
  // two-way elevational beam of the lens-focused element height A_y (same one-way beam on
  // transmit and receive: sigma_2way = sigma_1way / sqrt(2)); weights normalised so that the
  // mean speckle power is background_echo^2 whatever the slice thickness (elevBeam)
  UltrasoundConfig with_profile = cfg_;
  with_profile.elevation_profile = true;  // the beam itself, also when the slice is one cell thick
  const ElevBeam e = elevBeam(with_profile, phantom_.tissue.speed_of_sound_mps, dx_, dz_, dzf_);
  elev_sigma_m_.resize(H_);
  elev_reach_.resize(H_);
  focal_amp_.resize(H_);
  double s_min = 1e9;
  for (int i = 0; i < H_; ++i) {
    const double dzr = (i + 0.5) * dz_ - cfg_.elevation_focus_m;
    const double s = std::sqrt(double(e.s2_focus) + double(e.s2_slope) * dzr * dzr);
    elev_sigma_m_[i] = s;
    s_min = std::min(s_min, s);
    elev_reach_[i] = float(cfg_.elevation_profile ? cfg_.elevation_extent_sigmas * s : 0.5 * cfg_.lattice_spacing_m);
  }
  // what the cell walk uses: the largest half-thickness over rows i +- 1
  slab_reach_.resize(H_);
  for (int i = 0; i < H_; ++i) slab_reach_[i] = std::max(elev_reach_[std::max(i - 1, 0)], elev_reach_[std::min(i + 1, H_ - 1)]);
  for (int i = 0; i < H_; ++i)
    focal_amp_[i] = cfg_.focal_gain ? float(std::sqrt(s_min / elev_sigma_m_[i])) : 1.0f;
}

void UltrasoundSimulator::buildTgc() {
  // per row amplitude: tgc_compensation of the gel's round-trip attenuation, plus the sliders
  // (interpolated over depth)
  const double fmhz = cfg_.center_frequency_hz * 1e-6;
  const double a_gel_db = 2.0 * phantom_.tissue.attenuation_db_per_cm_mhz * fmhz * dz_ * 100.0;
  const double tgc_db_per_row = cfg_.tgc_compensation * a_gel_db;
  const auto& sl = cfg_.tgc_slider_db;
  tgc_.resize(H_);
  for (int i = 0; i < H_; ++i) {
    double tgc_db = tgc_db_per_row * i;
    if (sl.size() == 1) tgc_db += sl[0];
    if (sl.size() >= 2) {
      const double s = std::clamp((i + 0.5) / H_, 0.0, 1.0) * (sl.size() - 1);
      const size_t k0 = std::min(sl.size() - 2, static_cast<size_t>(s));
      tgc_db += sl[k0] + (s - k0) * (sl[k0 + 1] - sl[k0]);
    }
    tgc_[i] = float(std::pow(10.0, std::min(tgc_db, cfg_.tgc_max_db) / 20.0));
  }
}

void UltrasoundSimulator::buildReverb() {
  // bands at n * spacing below the face, each shaped like the axial PSF (display filter incl.)
  rev_c_.assign(H_, 0.0f);
  rev_u_.assign(H_, 0.0f);
  rev_tex_.assign(W_, 0.0f);
  if (!cfg_.reverberation) return;
  const double bg = phantom_.tissue.background_echo;
  const double s = std::sqrt(ax_sigma_m_ * ax_sigma_m_ + std::pow(cfg_.display_sigma_px * dz_, 2));
  for (int i = 0; i < H_; ++i) {
    const double z = (i + 0.5) * dz_;
    for (int n = 1; n <= cfg_.reverb_bounces; ++n) {
      const double b = std::exp(-0.5 * std::pow((z - n * cfg_.reverb_spacing_m) / s, 2));
      rev_c_[i] += float(bg * cfg_.reverb_coupled_amplitude *
                         std::pow(10.0, -cfg_.reverb_coupled_decay_db * (n - 1) / 20.0) * b);
      rev_u_[i] += float(bg * cfg_.reverb_uncoupled_amplitude *
                         std::pow(10.0, -cfg_.reverb_uncoupled_decay_db * (n - 1) / 20.0) * b);
    }
  }
  // lens-fixed texture across the array (element-to-element sensitivity): 1 +- 25 %
  std::mt19937 rng(cfg_.speckle_seed ^ 0x0badf00du);
  std::normal_distribution<float> nd(1.0f, 0.25f);
  for (float& t : rev_tex_) t = std::max(0.0f, nd(rng));
}

void UltrasoundSimulator::buildLut() {
  const double bg2 = std::max(1e-12, phantom_.tissue.background_echo * phantom_.tissue.background_echo);
  const double dr = cfg_.dynamic_range_db;
  lut_.assign(1u << (32 - kLutShift), 0);
  for (uint32_t idx = 0; idx < lut_.size(); ++idx) {
    const uint32_t bits = (idx << kLutShift) | (1u << (kLutShift - 1));
    float p;
    std::memcpy(&p, &bits, sizeof p);
    if (!(p > 0.0f)) continue;  // zero, negative, NaN
    if (!std::isfinite(p)) {
      lut_[idx] = 255;
      continue;
    }
    const double db = 10.0 * std::log10(p / bg2) + cfg_.gain_db;
    const double g = 255.0 * (db + dr) / dr;
    lut_[idx] = static_cast<uint8_t>(std::clamp(std::lround(g), 0L, 255L));
  }
}

double UltrasoundSimulator::pressureAtDepth(double force_n, double depth_m) const {
  const double d = std::max(0.0, depth_m);
  return std::max(0.0, force_n) /
         ((cfg_.probe_face_lateral_m + d) * (cfg_.probe_face_elevational_m + d));
}

double UltrasoundSimulator::minorAxisFraction(double pressure_pa, double compliance) const {
  const double pc = phantom_.tissue.vessel_compliance_pa;
  const double p = std::max(0.0, pressure_pa);
  const double f = 1.0 - std::clamp(compliance, 0.0, 1.0) * p / (p + pc);
  return std::max(cfg_.min_minor_axis_fraction, f);
}

double UltrasoundSimulator::displacement(double d, double delta) const {
  // 1-D elastic layer of thickness Hb on a rigid base, loaded at the top: u(0) = delta,
  // u(Hb) = 0, decay length strain_decay_m
  const double hb = phantom_.size_m.z();
  const double lam = cfg_.strain_decay_m;
  if (delta <= 0.0 || d >= hb) return 0.0;
  return delta * std::sinh((hb - std::max(d, 0.0)) / lam) / std::sinh(hb / lam);
}

double UltrasoundSimulator::imageDepthOf(double depth_m, double indentation_m) const {
  const double delta = std::clamp(indentation_m, 0.0, 0.8 * cfg_.strain_decay_m);
  if (indentation_m <= 0.0) return depth_m - indentation_m;
  return depth_m - delta + displacement(depth_m, delta);
}

Eigen::Vector2d UltrasoundSimulator::pixelOf(double x_u, double z_u) const {
  return {(x_u + 0.5 * cfg_.width_m) / dx_ - 0.5, z_u / dz_ - 0.5};
}

Eigen::Vector2d UltrasoundSimulator::pointOfPixel(double col, double row) const {
  return {-0.5 * cfg_.width_m + (col + 0.5) * dx_, (row + 0.5) * dz_};
}

UltrasoundFrame UltrasoundSimulator::simulate(const UltrasoundInput& in) {
  UltrasoundFrame f;
  simulate(in, &f);
  return f;
}

void UltrasoundSimulator::mapRows(double delta_c) {
  const int H = H_;
  // rows: image depth z -> undeformed depth along the beam (invert z = d - delta + u(d))
  {
    const double hb = phantom_.size_m.z(), lam = cfg_.strain_decay_m;
    const double sh = std::sinh(hb / lam);
    double d = 0.5 * dz_ + delta_c;  // warm start: the previous row's root plus the tangent step
    for (int i = 0; i < H; ++i) {
      const double z = (i + 0.5) * dz_;
      double z0 = z;  // probe at or above the surface: no compression
      if (delta_c > 0.0) {
        // Newton on g(d) = d - delta + u(d) - z; g' = 1 + u'(d) > 0 since delta < lambda
        double gp = 1.0;
        for (int it = 0; it < 6; ++it) {
          double u = 0.0, up = 0.0;
          if (d < hb) {
            const double e = std::exp((hb - d) / lam), ie = 1.0 / e;  // sinh and cosh from one exp
            u = delta_c * (0.5 * (e - ie)) / sh;
            up = -delta_c * (0.5 * (e + ie)) / (lam * sh);
          }
          const double g = d - delta_c + u - z;
          gp = 1.0 + up;
          d -= g / gp;
          if (std::abs(g) < 1e-10) break;
        }
        z0 = d - delta_c;
        d += dz_ / gp;
      }
      row_z0_[i] = static_cast<float>(z0);
    }
  }

}

void UltrasoundSimulator::classifyVessels(const Eigen::Isometry3d& pTu, double delta_c, double force) {
  const Eigen::Isometry3d uTp = pTu.inverse();
  const Eigen::Vector3d ez = pTu.linear().col(2);
  // ---- vessels: class per pixel (0 none, 1 wall, 2 lumen) and wall incidence ----
  std::fill(vcls_.begin(), vcls_.end(), 0);
  for (const Segment& s : segments_) {
    const Eigen::Vector3d a_u = uTp * s.a_p, b_u = uTp * s.b_p;
    const Eigen::Vector3d D = s.b_p - s.a_p;
    const double len = D.norm();
    if (len < 1e-9) continue;
    const SegmentShape sh = segmentShape(s, D / len, ez, a_u.z() + delta_c, b_u.z() + delta_c, force);
    PixelWindow win;
    if (!segmentWindow(s, sh, a_u, b_u, &win)) continue;
    rasterSegment(pTu, s, D, sh, win);
  }
}

UltrasoundSimulator::SegmentShape UltrasoundSimulator::segmentShape(
    const Segment& s, const Eigen::Vector3d& t_hat, const Eigen::Vector3d& ez, double za, double zb,
    double force) const {
  SegmentShape sh;
  sh.t_hat = t_hat;
  const double cb = ez.dot(t_hat);
  const double s2 = std::max(0.0, 1.0 - cb * cb);  // sin^2 of beam-to-axis angle
  Eigen::Vector3d m_hat = ez - cb * t_hat;
  if (m_hat.norm() < 1e-6) m_hat = t_hat.unitOrthogonal();
  m_hat.normalize();
  sh.m_hat = m_hat;
  sh.n_hat = t_hat.cross(m_hat);
  auto factors = [&](double depth, double* fm, double* fn) {
    const double f = minorAxisFraction(pressureAtDepth(force, depth), s.compliance);
    const double fe = 1.0 - (1.0 - f) * s2;
    *fm = fe;
    *fn = std::sqrt(2.0 - fe * fe);
  };
  factors(za, &sh.fma, &sh.fna);
  factors(zb, &sh.fmb, &sh.fnb);
  return sh;
}

bool UltrasoundSimulator::segmentWindow(const Segment& s, const SegmentShape& sh,
                                        const Eigen::Vector3d& a_u, const Eigen::Vector3d& b_u,
                                        PixelWindow* win) const {
  const int W = W_;
  const double r = s.radius;
  const double reach = r * std::max(sh.fna, sh.fnb) + s.wall + 2.0 * std::max(dx_, dz_);
  // clip to |y_u| <= reach
  double t0 = 0.0, t1 = 1.0;
  const double ya = a_u.y(), dy = b_u.y() - a_u.y();
  if (std::abs(dy) < 1e-12) {
    if (std::abs(ya) > reach) return false;
  } else {
    double ta = (-reach - ya) / dy, tb = (reach - ya) / dy;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(0.0, ta);
    t1 = std::min(1.0, tb);
    if (t0 > t1) return false;
  }
  const Eigen::Vector3d pa = a_u + t0 * (b_u - a_u), pb = a_u + t1 * (b_u - a_u);
  const double xmin = std::min(pa.x(), pb.x()) - reach, xmax = std::max(pa.x(), pb.x()) + reach;
  const double zmin = std::min(pa.z(), pb.z()) - reach, zmax = std::max(pa.z(), pb.z()) + reach;
  const int j0 = std::max(0, static_cast<int>(std::floor((xmin + 0.5 * cfg_.width_m) / dx_ - 0.5)));
  const int j1 = std::min(W - 1, static_cast<int>(std::ceil((xmax + 0.5 * cfg_.width_m) / dx_ - 0.5)));
  const int i0 = static_cast<int>(std::lower_bound(row_z0_.begin(), row_z0_.end(), float(zmin)) - row_z0_.begin());
  const int i1 = static_cast<int>(std::upper_bound(row_z0_.begin(), row_z0_.end(), float(zmax)) - row_z0_.begin()) - 1;
  if (j0 > j1 || i0 > i1) return false;
  *win = {i0, i1, j0, j1};
  return true;
}

void UltrasoundSimulator::rasterSegment(const Eigen::Isometry3d& pTu, const Segment& s,
                                        const Eigen::Vector3d& D, const SegmentShape& sh,
                                        const PixelWindow& win) {
  const int W = W_;
  const Eigen::Vector3d o = pTu.translation();
  const Eigen::Vector3d ex = pTu.linear().col(0), ez = pTu.linear().col(2);
  const float exf[3] = {float(ex.x()), float(ex.y()), float(ex.z())};
  const float ezf[3] = {float(ez.x()), float(ez.y()), float(ez.z())};
  const Eigen::Vector3d &m_hat = sh.m_hat, &n_hat = sh.n_hat, &t_hat = sh.t_hat;
  const double fma = sh.fma, fna = sh.fna, fmb = sh.fmb, fnb = sh.fnb, r = s.radius;
  const int i0 = win.i0, i1 = win.i1, j0 = win.j0, j1 = win.j1;
  const float A[3] = {float(s.a_p.x()), float(s.a_p.y()), float(s.a_p.z())};
  const float Df[3] = {float(D.x()), float(D.y()), float(D.z())};
  const float invDD = float(1.0 / D.squaredNorm());
  const float mh[3] = {float(m_hat.x()), float(m_hat.y()), float(m_hat.z())};
  const float nh[3] = {float(n_hat.x()), float(n_hat.y()), float(n_hat.z())};
  const float th[3] = {float(t_hat.x()), float(t_hat.y()), float(t_hat.z())};
  const float im2a = float(1.0 / std::pow(fma * r, 2)), im2b = float(1.0 / std::pow(fmb * r, 2));
  const float in2a = float(1.0 / std::pow(fna * r, 2)), in2b = float(1.0 / std::pow(fnb * r, 2));
  const float it2 = float(1.0 / (r * r));
  const float wallf = float(s.wall);
  // rho bound for the wall test: the thinnest semi-axis sets how far the wall reaches in rho
  const float rw2 = float(std::pow(1.0 + s.wall / (r * std::min({fma, fmb, 1.0})), 2));
  for (int i = i0; i <= i1; ++i) {
    const Eigen::Vector3d Pi = o + double(row_z0_[i]) * ez;
    const float q0[3] = {float(Pi.x()) - A[0], float(Pi.y()) - A[1], float(Pi.z()) - A[2]};
    uint8_t* crow = &vcls_[static_cast<size_t>(i) * W];
    float* arow = &cosang_[static_cast<size_t>(i) * W];
    for (int j = j0; j <= j1; ++j) {
      const float xj = float(-0.5 * cfg_.width_m + (j + 0.5) * dx_);
      const float q[3] = {q0[0] + xj * exf[0], q0[1] + xj * exf[1], q0[2] + xj * exf[2]};
      float t = (q[0] * Df[0] + q[1] * Df[1] + q[2] * Df[2]) * invDD;
      t = std::min(1.0f, std::max(0.0f, t));
      const float v[3] = {q[0] - t * Df[0], q[1] - t * Df[1], q[2] - t * Df[2]};
      const float vm = v[0] * mh[0] + v[1] * mh[1] + v[2] * mh[2];
      const float vn = v[0] * nh[0] + v[1] * nh[1] + v[2] * nh[2];
      const float vt = v[0] * th[0] + v[1] * th[1] + v[2] * th[2];
      const float rho2 = vm * vm * (im2a + t * (im2b - im2a)) + vn * vn * (in2a + t * (in2b - in2a)) +
                         vt * vt * it2;
      if (rho2 < 1.0f) {
        crow[j] = 2;
      } else if (rho2 < rw2 && crow[j] != 2) {
        // wall: within wall_thickness of the (flattened) lumen boundary along the radial ray,
        // |v| (1 - 1/rho) < w, so a flattened vessel keeps its wall thickness
        const float vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        const float vlen = std::sqrt(vv);
        if (vlen * (1.0f - 1.0f / std::sqrt(rho2)) < wallf) {
          const float vb = std::abs(v[0] * ezf[0] + v[1] * ezf[1] + v[2] * ezf[2]);
          const float ca = vv > 0.0f ? vb / vlen : 1.0f;
          arow[j] = crow[j] == 1 ? std::max(arow[j], ca) : ca;
          crow[j] = 1;
        }
      }
    }
  }
}

void UltrasoundSimulator::reflectivityRows(const Eigen::Isometry3d& pTu) {
  const Eigen::Vector3d o = pTu.translation();
  const Eigen::Vector3d ex = pTu.linear().col(0), ez = pTu.linear().col(2);
  const double fmhz = cfg_.center_frequency_hz * 1e-6;
  const double a_gel_db = 2.0 * phantom_.tissue.attenuation_db_per_cm_mhz * fmhz * dz_ * 100.0;  // per row
  const double a_blood_db = 2.0 * cfg_.blood_attenuation_db_per_cm_mhz * fmhz * dz_ * 100.0;
  const double shadow_db = cfg_.edge_shadow ? cfg_.edge_shadow_db_per_mm * dz_ * 1e3 : 0.0;
  const float s_gel = float(std::pow(10.0, -a_gel_db / 20.0)), s_blood = float(std::pow(10.0, -a_blood_db / 20.0));
  const float k_sh = float(1.0 - std::pow(10.0, -shadow_db / 20.0));
  const float bg = float(phantom_.tissue.background_echo);
  const float hx = float(0.5 * phantom_.size_m.x()), hy = float(0.5 * phantom_.size_m.y());
  for (int i = 0; i < H_; ++i) {
    const Eigen::Vector3d P = o + double(row_z0_[i]) * ez;
    const size_t r = static_cast<size_t>(i) * W_;
    // the classes as floats: tissueRow then runs on one element width (with bytes GCC vectorised it
    // 32 pixels at a time and spilled)
    std::copy(&vcls_[r], &vcls_[r] + W_, cls_row_.begin());
    tissueRow(W_, float(-0.5 * cfg_.width_m + 0.5 * dx_), float(dx_), float(P.x()), float(P.y()), float(P.z()),
              float(ex.x()), float(ex.y()), float(ex.z()), hx, hy, float(cfg_.coupling_gel_m),
              float(-phantom_.size_m.z()), bg, float(phantom_.tissue.lumen_echo) - bg,
              float(phantom_.tissue.wall_echo), float(cfg_.wall_specular_min), s_gel, s_blood, k_sh, cls_row_.data(),
              &cosang_[r], &refl_[r], &step_[r]);
  }
}

void UltrasoundSimulator::buildDepthLut() {
  // undeformed u-depth z0 -> fractional fine row, by inverting the monotone row_z0_
  const int M = 4 * H_;
  const float z_lo = row_z0_[0] - float(2 * dz_), z_hi = row_z0_[H_ - 1] + float(2 * dz_);
  zlut_.resize(M + 2);
  zlut_z0_ = z_lo;
  zlut_inv_ = float(M / (z_hi - z_lo));
  int i = 0;
  for (int m = 0; m < M + 2; ++m) {
    const float z0 = z_lo + float(m) / zlut_inv_;
    while (i + 2 < H_ && row_z0_[i + 1] < z0) ++i;
    const float a = (z0 - row_z0_[i]) / std::max(row_z0_[i + 1] - row_z0_[i], 1e-9f);  // extrapolates at the ends
    zlut_[m] = (float(i) + a + 0.5f) * float(OS_) - 0.5f;
  }
}

void UltrasoundSimulator::splatScatterers(const Eigen::Isometry3d& pTu, const Band& band) {
  const Eigen::Matrix3d R = pTu.linear();
  const Eigen::Vector3d o = pTu.translation(), ex = R.col(0), ey = R.col(1), ez = R.col(2);
  // walk the lattice cells of the slab |y_u| <= reach(z): every cell once, whatever the plane
  // orientation. Lines of cells go along the p axis b closest to the image's lateral axis.
  int b = 0;
  for (int q = 1; q < 3; ++q)
    if (std::abs(ex[q]) > std::abs(ex[b])) b = q;
  const int a = (b + 1) % 3, k = (b + 2) % 3;
  const double h = cfg_.lattice_spacing_m, jit = cfg_.scatterer_jitter;
  const double xr = 0.5 * cfg_.width_m + (KL_ + 1) * dx_;
  const double zlo = row_z0_[0] - (PADF_ - 1) * dzf_, zhi = row_z0_[H_ - 1] + (PADF_ - 1) * dzf_;
  const double jz = jitterReachZ(pTu);
  const double zb_lo = std::max(zlo - jz, band.z_lo), zb_hi = std::min(zhi + jz, band.z_hi);  // centres
  if (zb_lo > zb_hi) return;
  // u coordinates of cell centres: U0 + ia Ua + ib Ub + ik Uk. A one-cell-thick slice (profile
  // off) takes the cells whose centre lies within h/2 of the plane, so a plane along the lattice
  // holds exactly one cell per column; its selection plane sits 1e-3 h off the image plane, so
  // that a plane on a cell boundary does not take both layers or neither by rounding
  const Eigen::Vector3d o_sel = cfg_.elevation_profile ? o : Eigen::Vector3d(o + 1e-3 * h * ey);
  const Eigen::Vector3d U0 = R.transpose() * (Eigen::Vector3d::Constant(0.5 * h) - o_sel);
  const Eigen::Vector3d Ua = h * R.row(a).transpose(), Ub = h * R.row(b).transpose(), Uk = h * R.row(k).transpose();
  const Eigen::Vector3d jm = 0.5 * jit * (Ua.cwiseAbs() + Ub.cwiseAbs() + Uk.cwiseAbs());  // jitter reach
  LatticeLines lines;
  lines.U0 = U0, lines.Ua = Ua, lines.Ub = Ub, lines.Uk = Uk;
  lines.dz = dz_;
  lines.reach = slab_reach_.data();
  lines.rows = H_;
  // the band's cells: a box of the image's width, the band's depths and the slab's half-thickness
  // there (convex in depth: largest at an end)
  const double reach_band = std::max(lines.reachAt(zb_lo), lines.reachAt(zb_hi)) + jm.y();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = Eigen::Vector3d::Constant(-1e9);
  for (double x : {-xr, xr})
    for (double z : {zb_lo, zb_hi})
      for (double y : {-reach_band, reach_band}) {
        const Eigen::Vector3d p = o + x * ex + y * ey + z * ez;
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
      }
  const double zmid = 0.5 * (zlo + zhi), zhalf = 0.5 * (zhi - zlo);
  const int sh[3] = {0, 10, 20};  // jitter bits per p axis
  SplatGrid sp;
  sp.c = fgrid_.data();
  sp.stride = stride_;
  sp.fx0 = float(0.5 * W_ - 0.5 + KL_);
  sp.inv_dx = float(1.0 / dx_);
  sp.ncol = stride_ - 1;
  sp.nrow = HF_ + 2 * PADF_ - 1;
  sp.org = band.org;
  sp.r_lo = float(band.r_lo);
  sp.r_hi = float(band.r_hi);
  sp.pad = float(PADF_);
  sp.zlut = zlut_.data();
  sp.nz = int(zlut_.size()) - 1;
  sp.z0 = zlut_z0_;
  sp.zinv = zlut_inv_;
  sp.gauss = gauss_.data();
  SplatRun run;
  run.sha = sh[a];
  run.shb = sh[b];
  run.shk = sh[k];
  run.beam = elevBeam(cfg_, phantom_.tissue.speed_of_sound_mps, dx_, dz_, dzf_);
  run.rows = H_;
  run.os = OS_;
  for (int q = 0; q < 3; ++q) {
    run.ja[q] = float(jit * Ua[q]);
    run.jb[q] = float(jit * Ub[q]);
    run.jk[q] = float(jit * Uk[q]);
  }
  if (!cfg_.elevation_profile) run.ja[1] = run.jb[1] = run.jk[1] = 0.0f;  // select on the cell centre
  lines.x_reach = xr + jm.x(), lines.z_mid = zmid, lines.z_half = zhalf + jm.z(), lines.y_jitter = jm.y();
  lines.band_lo = band.z_lo, lines.band_hi = band.z_hi;
  lines.t_lo = int(std::floor(lo[b] / h)) - 1, lines.t_hi = int(std::floor(hi[b] / h)) + 1;
  const LineBox box{int(std::floor(lo[a] / h)) - 1, int(std::floor(hi[a] / h)) + 1,
                    int(std::floor(lo[k] / h)) - 1, int(std::floor(hi[k] / h)) + 1};
  const LineHashes hashes{hash_[a].data(), hash_[b].data(), hash_[k].data()};
  walkLines(lines, hashes, box, double(kQuadSpan) / double(sp.zinv) - 2.0 * jm.z(), run, sp);
}

void UltrasoundSimulator::applyReflectivity(int r_begin, int r_end, int org) {
  // scatterer strength x the local reflectivity of the image pixel the fine sample lies in
  // (padding columns take the edge pixel's); reflx_ = one image row, spread over (re, im);
  // fine rows [r_begin, r_end) of the window that starts at fine row org
  const size_t n = 2 * static_cast<size_t>(stride_);
  int built = -1;
  for (int r = r_begin; r < r_end; ++r) {
    const int i = std::clamp((r - PADF_) / OS_ - (r < PADF_ ? 1 : 0), 0, H_ - 1);
    if (i != built) {
      expandRow(W_, KL_, stride_, &refl_[static_cast<size_t>(i) * W_], reflx_.data());
      built = i;
    }
    scaleRow(n, reflx_.data(), &fgrid_[static_cast<size_t>(r - org) * n]);
  }
}

void UltrasoundSimulator::columnCoupling(const ContactState& contact) {
  const int n_lat = static_cast<int>(contact.lateral_coupling.size());
  for (int j = 0; j < W_; ++j) {
    double cpl = 0.0;
    if (contact.in_contact) {
      if (n_lat >= 2) {
        const double x = -0.5 * cfg_.width_m + (j + 0.5) * dx_;
        const double s = std::clamp((x + 0.5 * cfg_.probe_face_lateral_m) / cfg_.probe_face_lateral_m, 0.0, 1.0) *
                         (n_lat - 1);
        const int k0 = std::min(n_lat - 2, static_cast<int>(s));
        const double a = s - k0;
        cpl = (1 - a) * contact.lateral_coupling[k0] + a * contact.lateral_coupling[k0 + 1];
      } else if (n_lat == 1) {
        cpl = contact.lateral_coupling[0];
      } else {
        cpl = contact.coupled_fraction > 0.0 ? contact.coupled_fraction : 1.0;
      }
    }
    col_att_[j] = col_cpl_[j] = static_cast<float>(std::clamp(cpl, 0.0, 1.0));
  }
}

void UltrasoundSimulator::beginImage(uint64_t noise_seed, UltrasoundFrame* out) {
  out->image.create(H_, W_, CV_8UC1);
  if (cfg_.keep_envelope) out->envelope.create(H_, W_, CV_32F);
  else out->envelope.release();
  noise_off_ = static_cast<size_t>((noise_seed * 0x9E3779B97F4A7C15ull) >> 40) % kNoisePad;
}

// image row i from the fine rows top[0 .. 2 KA_] (complete, reflectivity applied): axial and
// lateral filters, then attenuation, TGC, coupling, reverberation, noise and log compression
void UltrasoundSimulator::imageRow(int i, const float* top, UltrasoundFrame* out) {
  const int W = W_;
  const int KW = 2 * KL_ + 1;
  axialRow(2 * stride_, 2 * KA_ + 1, 2 * size_t(stride_), ax_kernel_.data(), top, rowc_.data());
  lateralRow(W, lat_half_[i], &lat_kernel_[static_cast<size_t>(i) * KW], &rowc_[2 * KL_], iq_.data());
  OutputRowArgs oa;
  oa.W = W;
  oa.iq = iq_.data();
  oa.rev_tex = rev_tex_.data();
  oa.col_cpl = col_cpl_.data();
  oa.col_att = col_att_.data();
  oa.lut = lut_.data();
  oa.tgc = tgc_[i];
  oa.gain = oa.tgc * focal_amp_[i];
  oa.nr = &noise_re_[noise_off_ + static_cast<size_t>(i) * W];
  oa.ni = &noise_im_[noise_off_ + static_cast<size_t>(i) * W];
  oa.rev_c = rev_c_[i];
  oa.rev_u = rev_u_[i];
  oa.step = &step_[static_cast<size_t>(i) * W];
  oa.pw = pw_.data();
  oa.img = out->image.ptr<uint8_t>(i);
  oa.env = cfg_.keep_envelope ? out->envelope.ptr<float>(i) : nullptr;
  outputRow(oa);
}

// undeformed depth (u z) at which the depth table reaches fine row r (padded): the table inverted
double UltrasoundSimulator::depthOfFineRow(int r) const {
  const long m = std::lower_bound(zlut_.begin(), zlut_.end(), float(r - PADF_)) - zlut_.begin();
  return zlut_z0_ + double(m) / zlut_inv_;
}

// fine row (padded) of undeformed depth z (u z), clamped to the table: the map of runDepths
double UltrasoundSimulator::fineRowOfDepth(double z) const {
  const double zi = std::clamp((z - zlut_z0_) * zlut_inv_, 0.0, double(zlut_.size()) - 1.001);
  const size_t m = size_t(zi);
  return zlut_[m] + (zi - double(m)) * (zlut_[m + 1] - zlut_[m]) + PADF_;
}

// how far (u z) a scatterer's jitter moves it from its cell centre
double UltrasoundSimulator::jitterReachZ(const Eigen::Isometry3d& pTu) const {
  const Eigen::Vector3d ez_p = pTu.linear().col(2);  // u z of the p axes (the beam axis in p)
  return 0.5 * cfg_.scatterer_jitter * cfg_.lattice_spacing_m * ez_p.cwiseAbs().sum();
}

// The fine grid in depth bands, so that its window (a band, the jitter and the axial filter's
// reach) stays in the L2 cache. A band takes the cells whose centre lies in the undeformed depths
// of kBandImageRows image rows (every cell once): splat them, apply the reflectivity to the fine
// rows no later band reaches, form the image rows whose axial taps are all final, then slide the
// window down to the rows the next image rows still need.
void UltrasoundSimulator::renderBands(const Eigen::Isometry3d& pTu, UltrasoundFrame* out) {
  const int n_rows = HF_ + 2 * PADF_, F = kBandImageRows * OS_;
  const size_t rowf = 2 * size_t(stride_);
  const double jz = jitterReachZ(pTu);
  auto top = [&](int i) { return i * OS_ + (OS_ - 1) / 2 + PADF_ - KA_; };  // first axial tap
  std::fill(fgrid_.begin(), fgrid_.end(), 0.0f);
  Band band;
  band.z_hi = -1e9;
  int next = 0, final_rows = 0;  // first image row not formed yet; fine rows < final_rows are final
  for (int r = F; next < H_; r += F) {
    band.z_lo = band.z_hi;
    band.z_hi = r < n_rows ? depthOfFineRow(r) : 1e9;
    // rows the band's cells reach (their blocks: 2 rows), and the first row a later band reaches
    const int reach = std::min(n_rows - 1, int(std::ceil(fineRowOfDepth(band.z_hi + jz))) + 2);
    const int later = r < n_rows ? std::max(0, int(std::floor(fineRowOfDepth(band.z_hi - jz))) - 1) : n_rows;
    const size_t need = size_t(reach - band.org + 1) * rowf;
    if (need > fgrid_.size()) fgrid_.resize(need, 0.0f);
    band.r_lo = band.org;
    band.r_hi = band.org + int(fgrid_.size() / rowf) - 1;
    splatScatterers(pTu, band);
    const int from = std::max(final_rows, band.org);  // rows below org: above the first axial tap
    final_rows = std::max(from, later);
    applyReflectivity(from, final_rows, band.org);
    for (; next < H_ && top(next) + 2 * KA_ < final_rows; ++next)
      imageRow(next, &fgrid_[size_t(top(next) - band.org) * rowf], out);
    if (next == H_) break;
    // keep rows [top(next), reach], zero the rest
    const int org = top(next);
    const size_t keep = size_t(std::max(0, reach - org + 1)) * rowf;
    std::memmove(fgrid_.data(), &fgrid_[size_t(org - band.org) * rowf], keep * sizeof(float));
    std::fill(fgrid_.begin() + keep, fgrid_.end(), 0.0f);
    band.org = org;
  }
}

void UltrasoundSimulator::simulate(const UltrasoundInput& in, UltrasoundFrame* out) {
  if (!out) throw std::invalid_argument("UltrasoundSimulator::simulate: null output frame");
  const Eigen::Isometry3d pTu = in.wTp.inverse() * in.wTu;
  const Eigen::Vector3d o = pTu.translation(), ez = pTu.linear().col(2);
  // indentation along the beam: the undeformed surface z_p = 0 lies at u z = -delta
  double delta = 0.0;
  if (ez.z() < -1e-3) delta = o.z() / ez.z();
  const double delta_c = std::clamp(delta, 0.0, 0.8 * cfg_.strain_decay_m);
  const double force = in.contact.in_contact ? std::max(0.0, in.contact.normal_force_n) : 0.0;
  mapRows(delta_c);
  classifyVessels(pTu, delta_c, force);
  reflectivityRows(pTu);
  buildDepthLut();
  columnCoupling(in.contact);
  beginImage(in.noise_seed, out);
  renderBands(pTu, out);

  out->wTu = in.wTu;
  out->wTp = in.wTp;
  out->pTu = pTu;
  out->time_us = in.time_us;
  out->pixel_spacing_lateral_m = dx_;
  out->pixel_spacing_axial_m = dz_;
  out->width_m = cfg_.width_m;
  out->depth_m = cfg_.depth_m;
  out->normal_force_n = force;
  out->indentation_m = delta;
  out->in_contact = in.contact.in_contact;
}

uint32_t pngCrc32(const uint8_t* data, size_t n) {
  static const auto table = [] {
    std::vector<uint32_t> t(256);
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) c = table[(c ^ data[i]) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

bool writePngWithPixelSize(const std::string& path, const cv::Mat& image, double dx_m, double dy_m) {
  std::vector<uint8_t> png;
  if (!cv::imencode(".png", image, png) || png.size() < 33) return false;
  // pHYs right after IHDR (8-byte signature + 25-byte IHDR chunk): pixels per metre, unit 1
  auto be32 = [](std::vector<uint8_t>& v, uint32_t x) {
    for (int s = 24; s >= 0; s -= 8) v.push_back(uint8_t(x >> s));
  };
  std::vector<uint8_t> chunk;
  be32(chunk, 9);
  for (char ch : {'p', 'H', 'Y', 's'}) chunk.push_back(uint8_t(ch));
  be32(chunk, uint32_t(std::lround(1.0 / dx_m)));
  be32(chunk, uint32_t(std::lround(1.0 / dy_m)));
  chunk.push_back(1);
  be32(chunk, pngCrc32(chunk.data() + 4, chunk.size() - 4));
  png.insert(png.begin() + 33, chunk.begin(), chunk.end());
  std::ofstream o(path, std::ios::binary);
  o.write(reinterpret_cast<const char*>(png.data()), std::streamsize(png.size()));
  return bool(o);
}

void saveUltrasoundFrame(const std::string& path_png, const UltrasoundFrame& f) {
  if (f.image.empty()) throw std::runtime_error("saveUltrasoundFrame(" + path_png + "): empty image");
  std::string base = path_png;
  const auto dot = base.find_last_of('.');
  const auto slash = base.find_last_of('/');
  if (dot != std::string::npos && (slash == std::string::npos || dot > slash)) base = base.substr(0, dot);
  const std::string json_path = base + ".json";
  const std::string tmp_png = base + ".tmp.png";
  if (!writePngWithPixelSize(tmp_png, f.image, f.pixel_spacing_lateral_m, f.pixel_spacing_axial_m) ||
      std::rename(tmp_png.c_str(), path_png.c_str()) != 0) {
    std::remove(tmp_png.c_str());
    throw std::runtime_error("saveUltrasoundFrame: cannot write " + path_png);
  }
  const std::string tmp_json = json_path + ".tmp";
  {
    std::ofstream o(tmp_json);
    if (!o) throw std::runtime_error("saveUltrasoundFrame: cannot write " + json_path);
    o << std::setprecision(12);
    o << "{\n  \"image\": \"" << path_png.substr(slash == std::string::npos ? 0 : slash + 1) << "\",\n";
    o << "  \"time_us\": " << f.time_us << ",\n";
    o << "  \"rows\": " << f.image.rows << ",\n  \"cols\": " << f.image.cols << ",\n";
    o << "  \"pixel_spacing_m\": {\"lateral\": " << f.pixel_spacing_lateral_m
      << ", \"axial\": " << f.pixel_spacing_axial_m << "},\n";
    o << "  \"pixel_aspect\": " << f.pixel_spacing_axial_m / f.pixel_spacing_lateral_m
      << ",\n  \"png_phys\": \"pHYs chunk, pixels per metre: x = 1 / lateral, y = 1 / axial\",\n";
    o << "  \"width_m\": " << f.width_m << ",\n  \"depth_m\": " << f.depth_m << ",\n";
    o << "  \"image_plane\": \"u frame x-z plane; row 0 at the probe face (z = 0), column 0 at x = "
         "-width/2; pixel (i, j) centred at x = -width/2 + (j + 0.5) dx, z = (i + 0.5) dz\",\n";
    o << "  \"wTu\": ";
    writeMatrixJson(o, f.wTu);
    o << ",\n  \"wTp\": ";
    writeMatrixJson(o, f.wTp);
    o << ",\n  \"pTu\": ";
    writeMatrixJson(o, f.pTu);
    o << ",\n  \"normal_force_n\": " << f.normal_force_n << ",\n";
    o << "  \"indentation_m\": " << f.indentation_m << ",\n";
    o << "  \"in_contact\": " << (f.in_contact ? "true" : "false") << "\n}\n";
    if (!o) throw std::runtime_error("saveUltrasoundFrame: cannot write " + json_path);
  }
  if (std::rename(tmp_json.c_str(), json_path.c_str()) != 0)
    throw std::runtime_error("saveUltrasoundFrame: cannot rename to " + json_path);
}

}  // namespace vhmmt::sim

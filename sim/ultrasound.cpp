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

namespace vhmmt::sim {

namespace {

constexpr int kGaussTableBits = 12;  // 4096 complex Gaussian scatterer amplitudes
constexpr int kLutShift = 17;        // power LUT: float bits >> 17 (1/64 octave of power)
constexpr int kNoisePad = 8192;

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

constexpr int kHashBits = 11;  // tabulation hash period: 2048 cells (205 mm) per axis
constexpr uint32_t kHashMask = (1u << kHashBits) - 1;


struct ScatterRowArgs {
  int W;
  float P[3], ex[3];  // row origin and lateral axis in p
  float x0, dx;       // lateral position of column 0, spacing
  float inv_s;        // 1 / lattice spacing
  float hx, hy, zbot, ztop;
  float bg, wall, lumen, smin;
  const uint8_t* vcls;
  const float* cosang;
  const uint32_t* tx;
  const uint32_t* ty;
  const uint32_t* tz;
  const float* gauss;  // interleaved re, im
  uint32_t gmask;
  uint8_t* cls;
  float* re;
  float* im;
  int32_t* cx;  // scratch, W each
  int32_t* cy;
  int32_t* cz;
  float* refl;
};

// pass 1 of a row (vectorises): lattice cell, inside-the-block test, reflectivity, attenuation
// class (0 gel/wall, 1 lumen = blood, 3 outside = air)
__attribute__((target_clones("avx2", "default"), optimize("no-trapping-math"))) void cellRow(
    int W, float x0, float dx, float P0, float P1, float P2, float e0, float e1, float e2, float hx, float hy,
    float ztop, float zbot, float inv_s, float bg, float dl, float wall, float smin, const uint8_t* __restrict vcls,
    const float* __restrict cosang, uint8_t* __restrict cls, float* __restrict rf, int32_t* __restrict cx,
    int32_t* __restrict cy, int32_t* __restrict cz) {
  for (int j = 0; j < W; ++j) {
    const float xj = x0 + static_cast<float>(j) * dx;
    const float p0 = P0 + xj * e0, p1 = P1 + xj * e1, p2 = P2 + xj * e2;
    const float ins = (p0 <= hx && p0 >= -hx && p1 <= hy && p1 >= -hy && p2 <= ztop && p2 >= zbot) ? 1.0f : 0.0f;
    const int vc = vcls[j];
    const float rw = wall * (smin + (1.0f - smin) * cosang[j]);
    const float r = bg + (vc == 2 ? dl : 0.0f) + (vc == 1 ? rw - bg : 0.0f);
    rf[j] = ins * r;
    cls[j] = static_cast<uint8_t>((vc >> 1) | (ins > 0.5f ? 0 : 3));
    // floor for |v| < 65536 cells (6.5 m at 0.1 mm), written out: no call inside the loop
    cx[j] = static_cast<int32_t>(p0 * inv_s + 65536.0f) - 65536;
    cy[j] = static_cast<int32_t>(p1 * inv_s + 65536.0f) - 65536;
    cz[j] = static_cast<int32_t>(p2 * inv_s + 65536.0f) - 65536;
  }
}

// reflectivity x tissue-fixed scatterer (tabulation hash of the lattice cell) for one row
void scatterRow(const ScatterRowArgs& a) {
  const int W = a.W;
  cellRow(W, a.x0, a.dx, a.P[0], a.P[1], a.P[2], a.ex[0], a.ex[1], a.ex[2], a.hx, a.hy, a.ztop, a.zbot, a.inv_s,
          a.bg, a.lumen - a.bg, a.wall, a.smin, a.vcls, a.cosang, a.cls, a.refl, a.cx, a.cy, a.cz);
  const uint32_t* __restrict tx = a.tx;
  const uint32_t* __restrict ty = a.ty;
  const uint32_t* __restrict tz = a.tz;
  const float* __restrict gauss = a.gauss;
  const int32_t* __restrict cx = a.cx;
  const int32_t* __restrict cy = a.cy;
  const int32_t* __restrict cz = a.cz;
  const float* __restrict rf = a.refl;
  float* __restrict re = a.re;
  float* __restrict im = a.im;
  // pass 2: tabulation hash of the cell -> complex Gaussian amplitude
  for (int j = 0; j < W; ++j) {
    const uint32_t h = tx[static_cast<uint32_t>(cx[j]) & kHashMask] ^ ty[static_cast<uint32_t>(cy[j]) & kHashMask] ^
                       tz[static_cast<uint32_t>(cz[j]) & kHashMask];
    const uint32_t g = (h & a.gmask) * 2u;
    re[j] = gauss[g] * rf[j];
    im[j] = gauss[g + 1] * rf[j];
  }
}

// out = sum_t k[t] in[j + t - hw] (complex), in padded by >= hw on both sides
__attribute__((target_clones("avx2", "default"), optimize("no-trapping-math"))) void lateralRow(int W, int hw, const float* __restrict k,
                                                                   const float* __restrict ir,
                                                                   const float* __restrict ii,
                                                                   float* __restrict orr, float* __restrict oi) {
  for (int j = 0; j < W; ++j) orr[j] = oi[j] = 0.0f;
  for (int t = -hw; t <= hw; ++t) {
    const float w = k[t + hw];
    for (int j = 0; j < W; ++j) {
      orr[j] += w * ir[j + t];
      oi[j] += w * ii[j + t];
    }
  }
}

struct OutputRowArgs {
  int W, KAW;
  size_t stride;
  const float* ax_kernel;
  const float* tre;  // first of the KAW input rows (already offset to column 0)
  const float* tim;
  float* iqr;
  float* iqi;
  float tgc;
  const float* nr;
  const float* ni;
  const uint8_t* cls;
  float* col_att;
  const float* step;
  const uint8_t* lut;
  uint8_t* img;
  float* env;
};

// axial PSF, attenuation, TGC, coupling, noise, log compression (LUT) for one row
__attribute__((target_clones("avx2", "default"), optimize("no-trapping-math"))) void outputRow(const OutputRowArgs& a) {
  const int W = a.W;
  float* __restrict iqr = a.iqr;
  float* __restrict iqi = a.iqi;
  for (int j = 0; j < W; ++j) iqr[j] = iqi[j] = 0.0f;
  for (int t = 0; t < a.KAW; ++t) {
    const float w = a.ax_kernel[t];
    const float* __restrict sr = a.tre + t * a.stride;
    const float* __restrict si = a.tim + t * a.stride;
    for (int j = 0; j < W; ++j) {
      iqr[j] += w * sr[j];
      iqi[j] += w * si[j];
    }
  }
  const float* __restrict nr = a.nr;
  const float* __restrict ni = a.ni;
  const uint8_t* __restrict cls = a.cls;
  float* __restrict col_att = a.col_att;
  const uint8_t* __restrict lut = a.lut;
  uint8_t* __restrict img = a.img;
  const float tgc = a.tgc;
  const float s0 = a.step[0], s1 = a.step[1];
  for (int j = 0; j < W; ++j) {
    const float g = col_att[j] * tgc;
    const float re = iqr[j] * g + nr[j] * tgc;
    const float im = iqi[j] * g + ni[j] * tgc;
    iqr[j] = re * re + im * im;  // power
    const int c = cls[j];
    col_att[j] *= c == 0 ? s0 : (c == 1 ? s1 : 0.0f);
  }
  for (int j = 0; j < W; ++j) {
    uint32_t bits;
    std::memcpy(&bits, &iqr[j], sizeof bits);
    img[j] = lut[bits >> 17];
  }
  if (a.env)
    for (int j = 0; j < W; ++j) a.env[j] = std::sqrt(iqr[j]);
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

  W_ = cfg.lateral_px;
  H_ = cfg.axial_px;
  dx_ = cfg.width_m / W_;
  dz_ = cfg.depth_m / H_;
  const double c = phantom.tissue.speed_of_sound_mps;
  const double f0 = cfg.center_frequency_hz;
  const double lambda = c / f0;

  // axial: pulse-echo Gaussian envelope; -6 dB bandwidth B f0 -> sigma_t = sqrt(2 ln 2)/(pi B f0)
  const double sigma_t = std::sqrt(2.0 * std::log(2.0)) / (M_PI * cfg.fractional_bandwidth * f0);
  ax_sigma_m_ = 0.5 * c * sigma_t;
  const double ds = cfg.display_sigma_px;
  const double sa_px = std::sqrt(std::pow(ax_sigma_m_ / dz_, 2) + ds * ds);
  KA_ = std::max(1, static_cast<int>(std::ceil(3.0 * sa_px)));
  ax_kernel_ = gaussKernel(std::max(sa_px, 1e-3), KA_);

  // lateral: two-way beam = transmit (fixed focus, geometric spread off focus) x receive
  // (dynamic focus at F# >= receive_f_number_min until the active aperture is full)
  const double a_act = std::min(cfg.active_elements * cfg.element_pitch_m, cfg.width_m);
  const double zf = cfg.transmit_focus_m;
  lat_sigma_m_.resize(H_);
  std::vector<double> sl_px(H_);
  KL_ = 1;
  for (int i = 0; i < H_; ++i) {
    const double z = (i + 0.5) * dz_;
    const double fnum_rx = std::max(cfg.receive_f_number_min, z / a_act);
    const double s_rx = 1.02 * lambda * fnum_rx / 2.3548;
    const double fwhm_f = 1.02 * lambda * zf / a_act;
    const double spread = 0.5 * a_act * std::abs(z - zf) / zf;
    const double s_tx = std::sqrt(fwhm_f * fwhm_f + spread * spread) / 2.3548;
    const double s = 1.0 / std::sqrt(1.0 / (s_tx * s_tx) + 1.0 / (s_rx * s_rx));
    lat_sigma_m_[i] = s;
    sl_px[i] = std::sqrt(std::pow(s / dx_, 2) + ds * ds);
    KL_ = std::max(KL_, static_cast<int>(std::ceil(3.0 * sl_px[i])));
  }
  lat_kernel_.assign(static_cast<size_t>(H_) * (2 * KL_ + 1), 0.0f);
  lat_half_.resize(H_);
  for (int i = 0; i < H_; ++i) {
    const int h = std::max(1, static_cast<int>(std::ceil(3.0 * sl_px[i])));
    lat_half_[i] = h;
    const auto k = gaussKernel(std::max(sl_px[i], 1e-3), h);
    std::copy(k.begin(), k.end(), lat_kernel_.begin() + static_cast<size_t>(i) * (2 * KL_ + 1));
  }

  // tissue-fixed scatterer amplitudes: circular complex Gaussian, E|a|^2 = 1
  std::mt19937 rng(cfg.speckle_seed);
  std::normal_distribution<float> nd(0.0f, static_cast<float>(std::sqrt(0.5)));
  gauss_.resize(2u << kGaussTableBits);
  for (float& g : gauss_) g = nd(rng);
  std::uniform_int_distribution<uint32_t> ud;
  for (auto* t : {&hash_x_, &hash_y_, &hash_z_}) {
    t->resize(1u << kHashBits);
    for (uint32_t& v : *t) v = ud(rng);
  }
  // electronic noise field (power noise_floor_db re. the gel background, before TGC)
  const float bg = static_cast<float>(phantom.tissue.background_echo);
  const float namp = static_cast<float>(std::pow(10.0, cfg.noise_floor_db / 20.0)) * std::max(bg, 1e-6f);
  std::mt19937 nrng(cfg.speckle_seed ^ 0xA5A5A5A5u);
  const size_t nn = static_cast<size_t>(W_) * H_ + kNoisePad;
  noise_re_.resize(nn);
  noise_im_.resize(nn);
  for (size_t k = 0; k < nn; ++k) {
    noise_re_[k] = namp * nd(nrng);
    noise_im_[k] = namp * nd(nrng);
  }

  for (const auto& v : phantom.vessels)
    for (size_t k = 0; k + 1 < v.centerline.size(); ++k)
      segments_.push_back({v.centerline[k], v.centerline[k + 1], v.radius_m, v.wall_thickness_m,
                           v.compliance});

  stride_ = W_ + 2 * KL_;
  const size_t padded = static_cast<size_t>(H_ + 2 * KA_) * stride_;
  re_.assign(padded, 0.0f);
  im_.assign(padded, 0.0f);
  tre_.assign(padded, 0.0f);
  tim_.assign(padded, 0.0f);
  cosang_.assign(static_cast<size_t>(W_) * H_, 0.0f);
  cls_.assign(static_cast<size_t>(W_) * H_, 0);
  vcls_.assign(static_cast<size_t>(W_) * H_, 0);
  iqr_.assign(W_, 0.0f);
  iqi_.assign(W_, 0.0f);
  row_z0_.resize(H_);
  col_att_.resize(W_);
  buildLut();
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

void UltrasoundSimulator::simulate(const UltrasoundInput& in, UltrasoundFrame* out) {
  if (!out) throw std::invalid_argument("UltrasoundSimulator::simulate: null output frame");
  const int W = W_, H = H_;
  const Eigen::Isometry3d pTu = in.wTp.inverse() * in.wTu;
  const Eigen::Isometry3d uTp = pTu.inverse();
  const Eigen::Matrix3d R = pTu.linear();
  const Eigen::Vector3d o = pTu.translation();
  const Eigen::Vector3d ex = R.col(0), ez = R.col(2);

  // indentation along the beam: the undeformed surface z_p = 0 lies at u z = -delta
  double delta = 0.0;
  if (ez.z() < -1e-3) delta = o.z() / ez.z();
  const double delta_c = std::clamp(delta, 0.0, 0.8 * cfg_.strain_decay_m);

  // rows: image depth z -> undeformed depth along the beam (invert z = d - delta + u(d))
  {
    const double hb = phantom_.size_m.z(), lam = cfg_.strain_decay_m;
    const double sh = std::sinh(hb / lam);
    double d = 0.5 * dz_ + delta_c;  // warm start, carried from row to row
    for (int i = 0; i < H; ++i) {
      const double z = (i + 0.5) * dz_;
      double z0 = z;  // probe at or above the surface: no compression
      if (delta_c > 0.0) {
        // Newton on g(d) = d - delta + u(d) - z; g' = 1 + u'(d) > 0 since delta < lambda
        for (int it = 0; it < 6; ++it) {
          double u = 0.0, up = 0.0;
          if (d < hb) {
            u = delta_c * std::sinh((hb - d) / lam) / sh;
            up = -delta_c * std::cosh((hb - d) / lam) / (lam * sh);
          }
          const double g = d - delta_c + u - z;
          d -= g / (1.0 + up);
          if (std::abs(g) < 1e-10) break;
        }
        z0 = d - delta_c;
        d += dz_;
      }
      row_z0_[i] = static_cast<float>(z0);
    }
  }

  // ---- vessels: class per pixel (0 none, 1 wall, 2 lumen) and wall incidence ----
  std::fill(vcls_.begin(), vcls_.end(), 0);
  const double force = in.contact.in_contact ? std::max(0.0, in.contact.normal_force_n) : 0.0;
  const float exf[3] = {float(ex.x()), float(ex.y()), float(ex.z())};
  const float ezf[3] = {float(ez.x()), float(ez.y()), float(ez.z())};
  for (const Segment& s : segments_) {
    const Eigen::Vector3d a_u = uTp * s.a_p, b_u = uTp * s.b_p;
    const Eigen::Vector3d D = s.b_p - s.a_p;
    const double len = D.norm();
    if (len < 1e-9) continue;
    const Eigen::Vector3d t_hat = D / len;
    const double cb = ez.dot(t_hat);
    const double s2 = std::max(0.0, 1.0 - cb * cb);  // sin^2 of beam-to-axis angle
    Eigen::Vector3d m_hat = ez - cb * t_hat;
    if (m_hat.norm() < 1e-6) m_hat = t_hat.unitOrthogonal();
    m_hat.normalize();
    const Eigen::Vector3d n_hat = t_hat.cross(m_hat);
    auto factors = [&](double depth, double* fm, double* fn) {
      const double f = minorAxisFraction(pressureAtDepth(force, depth), s.compliance);
      const double fe = 1.0 - (1.0 - f) * s2;
      *fm = fe;
      *fn = std::sqrt(2.0 - fe * fe);
    };
    double fma, fna, fmb, fnb;
    factors(a_u.z() + delta_c, &fma, &fna);
    factors(b_u.z() + delta_c, &fmb, &fnb);
    const double r = s.radius;
    const double reach = r * std::max(fna, fnb) + s.wall + 2.0 * std::max(dx_, dz_);
    // clip to |y_u| <= reach
    double t0 = 0.0, t1 = 1.0;
    const double ya = a_u.y(), dy = b_u.y() - a_u.y();
    if (std::abs(dy) < 1e-12) {
      if (std::abs(ya) > reach) continue;
    } else {
      double ta = (-reach - ya) / dy, tb = (reach - ya) / dy;
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(0.0, ta);
      t1 = std::min(1.0, tb);
      if (t0 > t1) continue;
    }
    const Eigen::Vector3d pa = a_u + t0 * (b_u - a_u), pb = a_u + t1 * (b_u - a_u);
    const double xmin = std::min(pa.x(), pb.x()) - reach, xmax = std::max(pa.x(), pb.x()) + reach;
    const double zmin = std::min(pa.z(), pb.z()) - reach, zmax = std::max(pa.z(), pb.z()) + reach;
    const int j0 = std::max(0, static_cast<int>(std::floor((xmin + 0.5 * cfg_.width_m) / dx_ - 0.5)));
    const int j1 = std::min(W - 1, static_cast<int>(std::ceil((xmax + 0.5 * cfg_.width_m) / dx_ - 0.5)));
    const int i0 = static_cast<int>(std::lower_bound(row_z0_.begin(), row_z0_.end(), float(zmin)) - row_z0_.begin());
    const int i1 = static_cast<int>(std::upper_bound(row_z0_.begin(), row_z0_.end(), float(zmax)) - row_z0_.begin()) - 1;
    if (j0 > j1 || i0 > i1) continue;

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

  // ---- reflectivity x tissue-fixed scatterers -> padded complex field ----
  const float bg = float(phantom_.tissue.background_echo);
  const float wall = float(phantom_.tissue.wall_echo);
  const float lumen = float(phantom_.tissue.lumen_echo);
  const float smin = float(cfg_.wall_specular_min);
  const float inv_s = float(1.0 / cfg_.lattice_spacing_m);
  const float hx = float(0.5 * phantom_.size_m.x()), hy = float(0.5 * phantom_.size_m.y());
  const float zbot = float(-phantom_.size_m.z()), ztop = float(cfg_.coupling_gel_m);
  ScatterRowArgs sa;
  sa.W = W;
  for (int k = 0; k < 3; ++k) sa.ex[k] = exf[k];
  sa.x0 = float(-0.5 * cfg_.width_m + 0.5 * dx_);
  sa.dx = float(dx_);
  sa.inv_s = inv_s;
  sa.hx = hx;
  sa.hy = hy;
  sa.zbot = zbot;
  sa.ztop = ztop;
  sa.bg = bg;
  sa.wall = wall;
  sa.lumen = lumen;
  sa.smin = smin;
  sa.tx = hash_x_.data();
  sa.ty = hash_y_.data();
  sa.tz = hash_z_.data();
  sa.gauss = gauss_.data();
  sa.gmask = (1u << kGaussTableBits) - 1;
  std::vector<int32_t>& cell = cell_scratch_;
  cell.resize(3 * static_cast<size_t>(W));
  refl_scratch_.resize(W);
  sa.cx = cell.data();
  sa.cy = cell.data() + W;
  sa.cz = cell.data() + 2 * W;
  sa.refl = refl_scratch_.data();
  for (int i = 0; i < H; ++i) {
    const Eigen::Vector3d Pi = o + double(row_z0_[i]) * ez;
    sa.P[0] = float(Pi.x());
    sa.P[1] = float(Pi.y());
    sa.P[2] = float(Pi.z());
    sa.vcls = &vcls_[static_cast<size_t>(i) * W];
    sa.cosang = &cosang_[static_cast<size_t>(i) * W];
    sa.cls = &cls_[static_cast<size_t>(i) * W];
    sa.re = &re_[static_cast<size_t>(i + KA_) * stride_ + KL_];
    sa.im = &im_[static_cast<size_t>(i + KA_) * stride_ + KL_];
    scatterRow(sa);
  }

  // ---- lateral PSF (depth-dependent), per row ----
  const int KW = 2 * KL_ + 1;
  for (int i = 0; i < H; ++i) {
    const size_t row = static_cast<size_t>(i + KA_) * stride_ + KL_;
    lateralRow(W, lat_half_[i], &lat_kernel_[static_cast<size_t>(i) * KW], &re_[row], &im_[row], &tre_[row],
               &tim_[row]);
  }

  // ---- axial PSF, attenuation along each scan line, TGC, coupling, noise, log compression ----
  const int n_lat = static_cast<int>(in.contact.lateral_coupling.size());
  for (int j = 0; j < W; ++j) {
    double cpl = 0.0;
    if (in.contact.in_contact) {
      if (n_lat >= 2) {
        const double x = -0.5 * cfg_.width_m + (j + 0.5) * dx_;
        const double s = std::clamp((x + 0.5 * cfg_.probe_face_lateral_m) / cfg_.probe_face_lateral_m, 0.0, 1.0) *
                         (n_lat - 1);
        const int k0 = std::min(n_lat - 2, static_cast<int>(s));
        const double a = s - k0;
        cpl = (1 - a) * in.contact.lateral_coupling[k0] + a * in.contact.lateral_coupling[k0 + 1];
      } else if (n_lat == 1) {
        cpl = in.contact.lateral_coupling[0];
      } else {
        cpl = in.contact.coupled_fraction > 0.0 ? in.contact.coupled_fraction : 1.0;
      }
    }
    col_att_[j] = static_cast<float>(std::clamp(cpl, 0.0, 1.0));
  }
  const double fmhz = cfg_.center_frequency_hz * 1e-6;
  const double a_gel_db = 2.0 * phantom_.tissue.attenuation_db_per_cm_mhz * fmhz * dz_ * 100.0;  // per row
  const double a_blood_db = 2.0 * cfg_.blood_attenuation_db_per_cm_mhz * fmhz * dz_ * 100.0;
  const float step[4] = {float(std::pow(10.0, -a_gel_db / 20.0)), float(std::pow(10.0, -a_blood_db / 20.0)),
                         0.0f, 0.0f};
  out->image.create(H, W, CV_8UC1);
  const bool keep = cfg_.keep_envelope;
  if (keep) out->envelope.create(H, W, CV_32F);
  else out->envelope.release();
  const size_t noff = static_cast<size_t>((in.noise_seed * 0x9E3779B97F4A7C15ull) >> 40) % kNoisePad;
  OutputRowArgs oa;
  oa.W = W;
  oa.KAW = 2 * KA_ + 1;
  oa.stride = static_cast<size_t>(stride_);
  oa.ax_kernel = ax_kernel_.data();
  oa.iqr = iqr_.data();
  oa.iqi = iqi_.data();
  oa.col_att = col_att_.data();
  oa.step = step;
  oa.lut = lut_.data();
  const double tgc_db_per_row = cfg_.tgc_compensation * a_gel_db;
  for (int i = 0; i < H; ++i) {
    oa.tre = &tre_[static_cast<size_t>(i) * stride_ + KL_];
    oa.tim = &tim_[static_cast<size_t>(i) * stride_ + KL_];
    oa.tgc = float(std::pow(10.0, tgc_db_per_row * i / 20.0));
    oa.nr = &noise_re_[noff + static_cast<size_t>(i) * W];
    oa.ni = &noise_im_[noff + static_cast<size_t>(i) * W];
    oa.cls = &cls_[static_cast<size_t>(i) * W];
    oa.img = out->image.ptr<uint8_t>(i);
    oa.env = keep ? out->envelope.ptr<float>(i) : nullptr;
    outputRow(oa);
  }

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

void saveUltrasoundFrame(const std::string& path_png, const UltrasoundFrame& f) {
  if (f.image.empty()) throw std::runtime_error("saveUltrasoundFrame(" + path_png + "): empty image");
  std::string base = path_png;
  const auto dot = base.find_last_of('.');
  const auto slash = base.find_last_of('/');
  if (dot != std::string::npos && (slash == std::string::npos || dot > slash)) base = base.substr(0, dot);
  const std::string json_path = base + ".json";
  const std::string tmp_png = base + ".tmp.png";
  if (!cv::imwrite(tmp_png, f.image) || std::rename(tmp_png.c_str(), path_png.c_str()) != 0) {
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

// B-mode model fidelity measured on the image: speckle decorrelation against probe displacement
// (lateral, elevational, any plane orientation), steady holding, and the depth-dependent parts
// of the image formation (focal zone, TGC, noise floor, reverberation / ring-down, edge shadows).
// Set VHMMT_US_NCC_CSV=<file> to write the decorrelation curves (tools/plot_ultrasound.py).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "sim/ultrasound.hpp"
#include "tests/sensors/us_test_util.hpp"

namespace vhmmt::sim {
namespace {

using test::fullContact;
using test::probeOnTop;

/// pTu: probe on top at (x, y), beam down, lateral axis at `yaw` (rad) from +x_p about z_p, the
/// beam tilted by `tilt` (rad) about the probe's own lateral axis (test::probeTurned), shifted by
/// (dx, dy) along its own lateral / elevational axes.
Eigen::Isometry3d probe(double x, double y, double yaw, double dx, double dy, double tilt = 0.0) {
  Eigen::Isometry3d T = test::probeTurned(x, y, yaw, tilt);
  T.translation() += dx * T.linear().col(0) + dy * T.linear().col(1);
  return T;
}

double ncc(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat fa, fb;
  a.convertTo(fa, CV_64F);
  b.convertTo(fb, CV_64F);
  fa -= cv::mean(fa)[0];
  fb -= cv::mean(fb)[0];
  return fa.dot(fb) / std::sqrt(fa.dot(fa) * fb.dot(fb));
}

class SpeckleTest : public ::testing::Test {
 protected:
  void SetUp() override { ph_ = PhantomSpec::load(test::phantomPath()); }
  UltrasoundFrame frame(UltrasoundSimulator& us, const Eigen::Isometry3d& pTu, const ContactState& c,
                        uint64_t seed = 0) const {
    UltrasoundInput in;
    in.wTp = ph_.wTp;
    in.wTu = ph_.wTp * pTu;
    in.contact = c;
    in.noise_seed = seed;
    return us.simulate(in);
  }
  /// rows [z0, z1) mm, columns 24 .. W-24
  static cv::Mat band(const UltrasoundFrame& f, double z0_mm, double z1_mm) {
    const int r0 = int(z0_mm * 1e-3 / f.pixel_spacing_axial_m), r1 = int(z1_mm * 1e-3 / f.pixel_spacing_axial_m);
    return f.image.rowRange(r0, r1).colRange(24, f.image.cols - 24);
  }
  PhantomSpec ph_;
};

struct Curve {
  std::vector<double> d_mm, lat, elev;
};

TEST_F(SpeckleTest, DecorrelationFollowsThePsfInAnyOrientation) {
  // Rigid tissue (the shortest strain decay allowed): a tilted probe moved along its own
  // elevational axis goes into or out of the gel, and the compression that adds would decorrelate
  // the speckle by itself (default decay, tilt 0.35 rad: elevational NCC(0.3 mm) 0.47 against
  // 0.51-0.52 untilted). The probe flat on the gel moves parallel to it: no change either way.
  UltrasoundConfig rigid;
  rigid.strain_decay_m = 1.5e-4;
  UltrasoundSimulator us(ph_, rigid);
  const ContactState c = fullContact(0.0, ph_.contact.stiffness_n_per_m);
  const std::vector<double> d_mm = {0, 0.025, 0.05, 0.075, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.2, 1.5};
  // plane orientations to the tissue lattice: turned about the beam (yaw), and with the beam itself
  // off the lattice axes (tilt)
  struct Orientation {
    double yaw, tilt;
  };
  const std::vector<Orientation> orients = {{0.0, 0.0}, {0.3, 0.0}, {M_PI / 4, 0.0}, {0.0, 0.35}, {0.6, 0.25}};
  // gel only: a 10 x 8 mm patch around (-0.045, -0.030) has no vessel within the slab (tilted:
  // the 15-25 mm band leans <= 9 mm in y, still > 25 mm from the large vessel)
  std::vector<Curve> curves;
  for (const Orientation& ori : orients) {
    const double yaw = ori.yaw, tilt = ori.tilt;
    Curve cv_;
    cv_.d_mm = d_mm;
    // averaged over six patches of gel (estimator noise: ~0.01 left at NCC 0.5-0.7)
    cv_.lat.assign(d_mm.size(), 0.0);
    cv_.elev.assign(d_mm.size(), 0.0);
    for (double x0 : {-0.050, -0.048, -0.046, -0.044, -0.042, -0.040}) {
      const cv::Mat ref = band(frame(us, probe(x0, -0.03, yaw, 0, 0, tilt), c), 15, 25).clone();
      for (size_t i = 0; i < d_mm.size(); ++i) {
        const double d = 1e-3 * d_mm[i];
        cv_.lat[i] += (1.0 / 6) * ncc(ref, band(frame(us, probe(x0, -0.03, yaw, d, 0, tilt), c), 15, 25));
        cv_.elev[i] += (1.0 / 6) * ncc(ref, band(frame(us, probe(x0, -0.03, yaw, 0, d, tilt), c), 15, 25));
      }
    }
    curves.push_back(cv_);
  }
  const int row20 = int(0.020 / us.pixelSpacingAxial());
  // beam widths (FWHM of the image PSF, display filter included) at 20 mm
  const double ds = us.config().display_sigma_px * us.pixelSpacingLateral();
  const double fwhm_lat = 2.3548 * std::hypot(us.lateralPsfSigma(row20), ds);
  const double fwhm_elev = 2.3548 * us.elevationPsfSigma(row20);
  std::printf("FWHM at 20 mm: lateral %.3f mm, elevational %.3f mm\n", 1e3 * fwhm_lat, 1e3 * fwhm_elev);
  auto at = [&](const std::vector<double>& v, double d_mm_q) {  // linear interpolation in d
    for (size_t i = 0; i + 1 < d_mm.size(); ++i)
      if (d_mm_q <= d_mm[i + 1]) return v[i] + (v[i + 1] - v[i]) * (d_mm_q - d_mm[i]) / (d_mm[i + 1] - d_mm[i]);
    return v.back();
  };
  for (size_t o = 0; o < orients.size(); ++o) {
    const Curve& k = curves[o];
    const std::string where = "yaw " + std::to_string(orients[o].yaw) + " tilt " + std::to_string(orients[o].tilt);
    std::printf("%s rad:\n  d (mm)  lateral  elevational\n", where.c_str());
    for (size_t i = 0; i < d_mm.size(); ++i) std::printf("  %5.3f   %6.3f   %6.3f\n", d_mm[i], k.lat[i], k.elev[i]);
    EXPECT_GE(at(k.lat, 0.1), 0.7) << where;
    EXPECT_GE(at(k.elev, 0.3), 0.5) << where;
    EXPECT_LE(at(k.lat, 2e3 * fwhm_lat), 0.2) << where;
    EXPECT_LE(at(k.elev, 2e3 * fwhm_elev), 0.2) << where;
    // smooth: no rise beyond the estimator noise (+-0.1 in the decorrelated tail), and no jump
    // between neighbouring displacements
    for (size_t i = 1; i < d_mm.size(); ++i) {
      if (k.lat[i - 1] > 0.15) {
        EXPECT_LT(k.lat[i] - k.lat[i - 1], 0.05) << where << " d " << d_mm[i];
      }
      if (k.elev[i - 1] > 0.15) {
        EXPECT_LT(k.elev[i] - k.elev[i - 1], 0.05) << where << " d " << d_mm[i];
      }
      if (d_mm[i] <= 0.1) {
        EXPECT_LT(k.lat[i - 1] - k.lat[i], 0.25) << "lateral jump at " << d_mm[i];
        EXPECT_LT(k.elev[i - 1] - k.elev[i], 0.25) << "elevational jump at " << d_mm[i];
      }
    }
    // independent of the plane's orientation to the tissue lattice
    for (size_t i = 0; i < d_mm.size(); ++i) {
      EXPECT_NEAR(k.lat[i], curves[0].lat[i], 0.1) << where << " d " << d_mm[i];
      EXPECT_NEAR(k.elev[i], curves[0].elev[i], 0.1) << where << " d " << d_mm[i];
    }
  }
  if (const char* path = std::getenv("VHMMT_US_NCC_CSV")) {
    std::ofstream o(path);
    o << "yaw_rad,tilt_rad,displacement_mm,ncc_lateral,ncc_elevational,fwhm_lateral_mm,fwhm_elevational_mm\n";
    for (size_t y = 0; y < orients.size(); ++y)
      for (size_t i = 0; i < d_mm.size(); ++i)
        o << orients[y].yaw << "," << orients[y].tilt << "," << d_mm[i] << "," << curves[y].lat[i] << ","
          << curves[y].elev[i] << ","
          << 1e3 * fwhm_lat << "," << 1e3 * fwhm_elev << "\n";
  }
}

TEST_F(SpeckleTest, SteadyProbeGivesSteadyFrames) {
  // creep of 17 um along the beam per frame (what a probe held at constant force drifted on main)
  UltrasoundSimulator us(ph_);
  const ContactState c = fullContact(3.0, ph_.contact.stiffness_n_per_m);
  Eigen::Isometry3d a = probeOnTop(-0.045, -0.03, c.indentation_m, true);
  Eigen::Isometry3d b = probeOnTop(-0.045, -0.03, c.indentation_m + 17e-6, true);
  const double n = ncc(band(frame(us, a, c, 1), 5, 45), band(frame(us, b, c, 2), 5, 45));
  std::printf("consecutive frames, 17 um axial creep, new noise: NCC %.3f\n", n);
  EXPECT_GE(n, 0.95);
}

TEST_F(SpeckleTest, FocalZoneChangesBrightnessAndLateralResolution) {
  UltrasoundConfig cfg;
  cfg.tgc_compensation = 1.0;
  cfg.electronic_noise = false;
  const ContactState c = fullContact(0.0, ph_.contact.stiffness_n_per_m);
  UltrasoundSimulator on(ph_, cfg);
  cfg.focal_gain = false;
  UltrasoundSimulator off(ph_, cfg);
  const Eigen::Isometry3d T = probe(-0.045, -0.03, 0.0, 0, 0);
  const UltrasoundFrame f = frame(on, T, c), g = frame(off, T, c);
  const double grey_per_db = 255.0 / on.config().dynamic_range_db;
  const double focus = cv::mean(band(f, 17, 23))[0], shallow = cv::mean(band(f, 3, 8))[0],
               deep = cv::mean(band(f, 42, 48))[0];
  std::printf("focal gain: mean grey 3-8 mm %.1f, 17-23 mm %.1f, 42-48 mm %.1f (off: %.1f %.1f %.1f)\n", shallow,
              focus, deep, cv::mean(band(g, 3, 8))[0], cv::mean(band(g, 17, 23))[0], cv::mean(band(g, 42, 48))[0]);
  // power ~ sigma_y(focus) / sigma_y(z): expected dB differences from the model's own beam
  const int r5 = int(0.0055 / on.pixelSpacingAxial()), r20 = int(0.020 / on.pixelSpacingAxial()),
            r45 = int(0.045 / on.pixelSpacingAxial());
  const double exp_sh = 10 * std::log10(on.elevationPsfSigma(r5) / on.elevationPsfSigma(r20));
  const double exp_dp = 10 * std::log10(on.elevationPsfSigma(r45) / on.elevationPsfSigma(r20));
  EXPECT_NEAR((focus - shallow) / grey_per_db, exp_sh, 1.5);
  EXPECT_NEAR((focus - deep) / grey_per_db, exp_dp, 1.5);
  EXPECT_LT(std::abs(cv::mean(band(g, 17, 23))[0] - cv::mean(band(g, 42, 48))[0]) / grey_per_db, 1.5);
  // lateral resolution: speckle is wider (higher one-pixel lateral NCC) far from the focus
  auto lat1 = [&](const cv::Mat& m) { return ncc(m.colRange(0, m.cols - 1), m.colRange(1, m.cols)); };
  std::printf("one-pixel lateral NCC: focus %.3f, 42-48 mm %.3f\n", lat1(band(f, 20, 30)), lat1(band(f, 42, 48)));
  EXPECT_GT(lat1(band(f, 42, 48)), lat1(band(f, 20, 30)) + 0.05);
}

TEST_F(SpeckleTest, TgcCompensatesAttenuationAsConfigured) {
  const ContactState c = fullContact(0.0, ph_.contact.stiffness_n_per_m);
  const Eigen::Isometry3d T = probe(-0.045, -0.03, 0.0, 0, 0);
  auto slope = [&](double comp, std::vector<double> sliders) {  // grey at 40-45 mm minus 10-15 mm
    UltrasoundConfig cfg;
    cfg.tgc_compensation = comp;
    cfg.tgc_slider_db = sliders;
    cfg.focal_gain = false;
    cfg.electronic_noise = false;
    UltrasoundSimulator us(ph_, cfg);
    const UltrasoundFrame f = frame(us, T, c);
    return (cv::mean(band(f, 40, 45))[0] - cv::mean(band(f, 10, 15))[0]) / (255.0 / cfg.dynamic_range_db);
  };
  // round-trip gel attenuation over the 30 mm between the band centres
  const double att = 2 * ph_.tissue.attenuation_db_per_cm_mhz * 10.0 * 3.0;
  const double full = slope(1.0, {}), half = slope(0.5, {}), none = slope(0.0, {});
  std::printf("deep - shallow (dB): TGC 1: %.1f, 0.5: %.1f, 0: %.1f (attenuation %.1f dB)\n", full, half, none, att);
  EXPECT_NEAR(full, 0.0, 1.5);
  EXPECT_NEAR(half, -0.5 * att, 2.0);
  // sliders: +12 dB at the bottom, 0 at the top, linear in between -> +7.2 dB more at 42.5 vs 12.5 mm
  const double sl = slope(1.0, {0.0, 12.0});
  EXPECT_NEAR(sl - full, 12.0 * 30.0 / 50.0, 1.5);
}

TEST_F(SpeckleTest, MeanSpecklePowerDoesNotDependOnTheSliceThickness) {
  // the splat weights are normalised so that the gel's mean echo power is background_echo^2
  // (full TGC, no focal gain, no noise, no reverberation): in the thinnest slice (elevation
  // focus), in the thick slice at depth and with a one-cell-thick slice alike
  const ContactState c = fullContact(0.0, ph_.contact.stiffness_n_per_m);
  auto power = [&](bool profile, double z0_mm, double z1_mm) {  // mean envelope^2 over 4 poses
    UltrasoundConfig cfg;
    cfg.elevation_profile = profile;
    cfg.focal_gain = false;
    cfg.electronic_noise = false;
    cfg.reverberation = false;
    cfg.tgc_compensation = 1.0;
    cfg.keep_envelope = true;
    UltrasoundSimulator us(ph_, cfg);
    double sum = 0.0;
    for (int k = 0; k < 4; ++k) {
      const UltrasoundFrame f = frame(us, probe(-0.047 + 0.002 * k, -0.03, 0.0, 0, 0), c);
      const int r0 = int(z0_mm * 1e-3 / f.pixel_spacing_axial_m), r1 = int(z1_mm * 1e-3 / f.pixel_spacing_axial_m);
      cv::Mat e2;
      cv::pow(f.envelope.rowRange(r0, r1).colRange(24, f.envelope.cols - 24), 2.0, e2);
      sum += 0.25 * cv::mean(e2)[0];
    }
    return 10.0 * std::log10(sum / std::pow(ph_.tissue.background_echo, 2));
  };
  const double focus = power(true, 17, 23), deep = power(true, 40, 46), thin = power(false, 17, 23);
  std::printf("mean speckle power re. background^2 (dB): slice at 17-23 mm %.2f, at 40-46 mm %.2f, "
              "one cell thick %.2f\n", focus, deep, thin);
  EXPECT_NEAR(focus, 0.0, 1.0);
  EXPECT_NEAR(deep, 0.0, 1.0);
  EXPECT_NEAR(thin, 0.0, 1.0);
}

TEST_F(SpeckleTest, AOneCellThickSliceHasNoHoles) {
  // elevation_profile off: the slice takes the cells whose centre lies within half a cell of the
  // plane, so a plane along the lattice holds exactly one scatterer per column of cells and the
  // echo power, averaged over ~1 mm^2 (~16 cells), never drops out. It used to take the cells
  // whose jittered position did, and the jitters of two elevational layers are tied by the
  // lattice hash: where the plane met such a pair, half the columns had no scatterer (a grid of
  // black holes). Planes on a cell boundary, inside a cell, turned and tilted.
  UltrasoundConfig cfg;
  cfg.elevation_profile = false;
  cfg.electronic_noise = false;
  cfg.reverberation = false;
  cfg.focal_gain = false;
  cfg.tgc_compensation = 1.0;
  cfg.keep_envelope = true;
  UltrasoundSimulator us(ph_, cfg);
  const ContactState c = fullContact(0.0, ph_.contact.stiffness_n_per_m);
  const double h = cfg.lattice_spacing_m;
  const std::vector<Eigen::Isometry3d> planes = {
      probe(-0.045, -0.030, 0.0, 0, 0), probe(-0.045, -0.030, 0.0, 0, 0.4 * h), probe(-0.045, -0.030, 0.0, 0, 0.93 * h),
      probe(-0.045, -0.030, M_PI / 2, 0, 0), probe(-0.045, -0.030, 0.3, 0, 0), probe(-0.045, -0.030, 0.0, 0, 0, 0.05)};
  for (size_t k = 0; k < planes.size(); ++k) {
    const UltrasoundFrame f = frame(us, planes[k], c);
    const int r0 = int(5e-3 / f.pixel_spacing_axial_m), r1 = int(45e-3 / f.pixel_spacing_axial_m);
    cv::Mat e2, local;
    cv::pow(f.envelope.rowRange(r0, r1).colRange(24, f.envelope.cols - 24), 2.0, e2);
    cv::blur(e2, local, cv::Size(7, 8));  // ~1.0 x 1.0 mm
    double lo = 0.0, hi = 0.0;
    cv::minMaxLoc(local.rowRange(8, local.rows - 8).colRange(8, local.cols - 8), &lo, &hi);
    const double mean = cv::mean(e2)[0];
    std::printf("one-cell slice, plane %zu: local power min %.3f, max %.2f of the mean\n", k, lo / mean, hi / mean);
    EXPECT_GT(lo / mean, 0.1) << "plane " << k;
  }
}

TEST_F(SpeckleTest, NoiseFloorShowsAtDepthWhenThereIsNoEcho) {
  ContactState off;  // uncoupled: no tissue echo
  UltrasoundSimulator us(ph_);
  UltrasoundConfig q;
  q.electronic_noise = false;
  UltrasoundSimulator quiet(ph_, q);
  const Eigen::Isometry3d T = probeOnTop(0.0, 0.0, -0.002, true);
  const UltrasoundFrame f = frame(us, T, off), g = frame(quiet, T, off);
  const double mid = cv::mean(band(f, 15, 20))[0], deep = cv::mean(band(f, 45, 50))[0];
  std::printf("noise floor (uncoupled): grey 15-20 mm %.1f, 45-50 mm %.1f; noise off %.1f\n", mid, deep,
              cv::mean(band(g, 45, 50))[0]);
  EXPECT_GT(deep, mid + 10.0);  // TGC lifts the noise with depth
  EXPECT_GT(deep, 10.0);
  EXPECT_LT(cv::mean(band(g, 45, 50))[0], 0.5);
  // lower gain hides it
  UltrasoundConfig lo;
  lo.gain_db = -30.0;
  UltrasoundSimulator low(ph_, lo);
  EXPECT_LT(cv::mean(band(frame(low, T, off), 45, 50))[0], deep - 20.0);
}

TEST_F(SpeckleTest, ReverberationBandsAndRingDown) {
  UltrasoundSimulator us(ph_);
  UltrasoundConfig nr;
  nr.reverberation = false;
  UltrasoundSimulator plain(ph_, nr);
  const double s = us.config().reverb_spacing_m, dz = us.pixelSpacingAxial();
  auto rowMean = [&](const UltrasoundFrame& f, double z) {
    const int r = int(z / dz);
    return cv::mean(f.image.rowRange(r, r + 1).colRange(24, f.image.cols - 24))[0];
  };
  auto contrast = [&](const UltrasoundFrame& f, int n) {  // band n minus half-way to the next one
    return rowMean(f, n * s) - rowMean(f, (n + 0.5) * s);
  };
  const ContactState c = fullContact(1.0, ph_.contact.stiffness_n_per_m);
  const Eigen::Isometry3d T = probeOnTop(-0.045, -0.03, c.indentation_m, true);
  const UltrasoundFrame f = frame(us, T, c), g = frame(plain, T, c);
  std::printf("reverberation contrast (grey), bands 1..3: %.1f %.1f %.1f; off: %.1f\n", contrast(f, 1), contrast(f, 2),
              contrast(f, 3), contrast(g, 1));
  EXPECT_GT(contrast(f, 1), 15.0);
  EXPECT_GT(contrast(f, 1), contrast(f, 3));  // they fade
  EXPECT_LT(std::abs(contrast(g, 1)), 15.0);
  // ring-down: uncoupled face, bright bands for several millimetres, nothing below
  ContactState off;
  const UltrasoundFrame r = frame(us, probeOnTop(0.0, 0.0, -0.002, true), off);
  std::printf("ring-down: band 1 %.1f, band 6 %.1f, 12-20 mm %.1f\n", rowMean(r, s), rowMean(r, 6 * s),
              cv::mean(band(r, 12, 20))[0]);
  EXPECT_GT(rowMean(r, s), 200.0);
  EXPECT_GT(rowMean(r, 6 * s), 60.0);
  EXPECT_LT(cv::mean(band(r, 12, 20))[0], 2.0);
}

TEST_F(SpeckleTest, RefractionShadowsBelowVesselEdges) {
  const auto& large = ph_.vessels.at(0);
  const ContactState c = fullContact(1.0, ph_.contact.stiffness_n_per_m);
  const Eigen::Isometry3d T = probeOnTop(-0.04, large.centerline[0].y(), c.indentation_m, true);
  auto shadowDb = [&](bool on) {  // below the vessel: edge columns vs columns 2 mm outside them
    UltrasoundConfig cfg;
    cfg.edge_shadow = on;
    UltrasoundSimulator us(ph_, cfg);
    const UltrasoundFrame f = frame(us, T, c);
    const double r = large.radius_m + 0.5 * large.wall_thickness_m;
    auto colMean = [&](double x) {
      const int j = int(std::lround(us.pixelOf(x, 0).x()));
      const int r0 = int(0.030 / f.pixel_spacing_axial_m), r1 = int(0.045 / f.pixel_spacing_axial_m);
      return cv::mean(f.image.rowRange(r0, r1).colRange(j - 1, j + 2))[0];
    };
    const double edge = 0.5 * (colMean(-r) + colMean(r)), out = 0.5 * (colMean(-r - 0.002) + colMean(r + 0.002));
    return (out - edge) / (255.0 / cfg.dynamic_range_db);
  };
  const double on = shadowDb(true), off = shadowDb(false);
  std::printf("edge shadow depth below the vessel: %.1f dB (off: %.1f dB)\n", on, off);
  EXPECT_GT(on, 4.0);
  EXPECT_LT(std::abs(off), 2.0);
}

}  // namespace
}  // namespace vhmmt::sim

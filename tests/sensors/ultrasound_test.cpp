// B-mode ultrasound simulator: geometry, compression, speckle statistics, coupling, determinism.
#include "sim/ultrasound.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "tests/sensors/us_test_util.hpp"

namespace vhmmt::sim {
namespace {

using test::eccentricity;
using test::fitLumen;
using test::fullContact;
using test::probeOnTop;

class UltrasoundTest : public ::testing::Test {
 protected:
  void SetUp() override { ph_ = PhantomSpec::load(test::phantomPath()); }

  UltrasoundInput input(const Eigen::Isometry3d& pTu, const ContactState& c) const {
    UltrasoundInput in;
    in.wTp = ph_.wTp;
    in.wTu = ph_.wTp * pTu;
    in.contact = c;
    in.time_us = 123456;
    return in;
  }
  double k() const { return ph_.contact.stiffness_n_per_m; }

  PhantomSpec ph_;
};

TEST_F(UltrasoundTest, VesselCentroidLiesWhereTheGeometryPutsIt) {
  UltrasoundSimulator us(ph_);
  const auto& large = ph_.vessels.at(0);
  // transverse views at several lateral offsets and forces; expected centre from the geometry
  for (double y_off : {-0.008, 0.0, 0.006}) {
    for (double force : {0.0, 2.0, 8.0}) {
      const double x = -0.04;
      const double y_probe = large.centerline[0].y() - y_off;  // vessel at u x = +y_off
      const ContactState c = fullContact(force, k());
      const UltrasoundFrame f = us.simulate(input(probeOnTop(x, y_probe, c.indentation_m, true), c));
      const double depth = -large.centerline[0].z();  // 20 mm at x = -0.04 (flat segment)
      const double z_img = us.imageDepthOf(depth, c.indentation_m);
      const Eigen::Vector2d px = us.pixelOf(y_off, z_img);
      const auto e = fitLumen(f.image, cv::Point2f(float(px.x()), float(px.y())), f.pixel_spacing_lateral_m,
                              f.pixel_spacing_axial_m);
      ASSERT_TRUE(e.has_value()) << "no lumen found, offset " << y_off << " force " << force;
      // ellipse centre (mm, pixel centres at integers) -> metres in u
      const double x_u = e->center.x * 1e-3 - 0.5 * us.config().width_m + 0.5 * f.pixel_spacing_lateral_m;
      const double z_u = e->center.y * 1e-3 + 0.5 * f.pixel_spacing_axial_m;
      EXPECT_NEAR(x_u, y_off, 0.0005) << "force " << force;
      EXPECT_NEAR(z_u, z_img, 0.0005) << "offset " << y_off << " force " << force;
      // size of the uncompressed lumen: ~8 mm across
      if (force == 0.0) {
        EXPECT_NEAR(std::max(e->size.width, e->size.height), 2e3 * large.radius_m, 0.8);
      }
    }
  }
}

TEST_F(UltrasoundTest, EccentricityGrowsMonotonicallyWithForce) {
  UltrasoundSimulator us(ph_);
  const auto& large = ph_.vessels.at(0);
  double prev = -1.0;
  for (double force : {0.0, 2.5, 5.0, 10.0, 15.0, 20.0, 25.0}) {
    const ContactState c = fullContact(force, k());
    const UltrasoundFrame f =
        us.simulate(input(probeOnTop(-0.04, large.centerline[0].y(), c.indentation_m, true), c));
    const double z_img = us.imageDepthOf(-large.centerline[0].z(), c.indentation_m);
    const Eigen::Vector2d px = us.pixelOf(0.0, z_img);
    const auto el = fitLumen(f.image, cv::Point2f(float(px.x()), float(px.y())), f.pixel_spacing_lateral_m,
                             f.pixel_spacing_axial_m);
    ASSERT_TRUE(el.has_value()) << "force " << force;
    const double e = eccentricity(*el);
    std::printf("force %5.1f N  indentation %.2f mm  ellipse %.2f x %.2f mm  e = %.3f\n", force,
                1e3 * c.indentation_m, el->size.width, el->size.height, e);
    EXPECT_GT(e, prev) << "force " << force;
    prev = e;
  }
  EXPECT_GT(prev, 0.6);  // a vein-like vessel is clearly flattened at 25 N (phantom: 100 kPa)
}

TEST_F(UltrasoundTest, RigidVesselStaysRound) {
  PhantomSpec rigid = ph_;
  for (auto& v : rigid.vessels) v.compliance = 0.0;
  UltrasoundSimulator us(rigid);
  const auto& large = rigid.vessels.at(0);
  const ContactState c = fullContact(20.0, k());
  UltrasoundInput in;
  in.wTp = rigid.wTp;
  in.wTu = rigid.wTp * probeOnTop(-0.04, large.centerline[0].y(), c.indentation_m, true);
  in.contact = c;
  const UltrasoundFrame f = us.simulate(in);
  const Eigen::Vector2d px = us.pixelOf(0.0, us.imageDepthOf(0.020, c.indentation_m));
  const auto el = fitLumen(f.image, cv::Point2f(float(px.x()), float(px.y())), f.pixel_spacing_lateral_m,
                           f.pixel_spacing_axial_m);
  ASSERT_TRUE(el.has_value());
  EXPECT_LT(eccentricity(*el), 0.6);  // only the gel's own strain (a few %) squeezes it
}

TEST_F(UltrasoundTest, HomogeneousEnvelopeIsRayleighLike) {
  UltrasoundConfig cfg;
  cfg.keep_envelope = true;
  cfg.focal_gain = false;       // depth-independent mean (the statistics pool all depths)
  cfg.tgc_compensation = 1.0;
  cfg.electronic_noise = false;
  cfg.reverberation = false;
  UltrasoundSimulator us(ph_, cfg);
  // transverse view at x = -0.04, lateral span y in [-0.049, -0.011]: no vessel there
  const ContactState c = fullContact(1.0, k());
  const UltrasoundFrame f = us.simulate(input(probeOnTop(-0.04, -0.030, c.indentation_m, true), c));
  ASSERT_FALSE(f.envelope.empty());
  const int r0 = int(0.005 / f.pixel_spacing_axial_m), r1 = int(0.045 / f.pixel_spacing_axial_m);
  const cv::Mat roi = f.envelope.rowRange(r0, r1);
  cv::Scalar mean, stddev;
  cv::meanStdDev(roi, mean, stddev);
  const double ratio = mean[0] / stddev[0];
  std::printf("homogeneous envelope: mean %.4f std %.4f mean/std %.3f (Rayleigh 1.913)\n", mean[0], stddev[0],
              ratio);
  EXPECT_GT(ratio, 1.6);
  EXPECT_LT(ratio, 2.2);
  // TGC compensates the gel's attenuation: shallow and deep halves have similar mean envelope
  cv::Scalar m_top = cv::mean(f.envelope.rowRange(r0, (r0 + r1) / 2));
  cv::Scalar m_bot = cv::mean(f.envelope.rowRange((r0 + r1) / 2, r1));
  EXPECT_NEAR(m_bot[0] / m_top[0], 1.0, 0.1);
}

TEST_F(UltrasoundTest, SamePoseAndTissueGiveIdenticalImages) {
  UltrasoundSimulator a(ph_), b(ph_);
  const ContactState c = fullContact(5.0, k());
  const UltrasoundInput in = input(probeOnTop(0.01, 0.0, c.indentation_m, false), c);
  const UltrasoundFrame f1 = a.simulate(in);
  const UltrasoundFrame f2 = a.simulate(in);
  const UltrasoundFrame f3 = b.simulate(in);
  EXPECT_EQ(cv::norm(f1.image, f2.image, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(f1.image, f3.image, cv::NORM_INF), 0.0);
  // a different pose gives a different image
  const UltrasoundFrame f4 = a.simulate(input(probeOnTop(0.0105, 0.0, c.indentation_m, false), c));
  EXPECT_GT(cv::norm(f1.image, f4.image, cv::NORM_L1) / f1.image.total(), 5.0);
}

// The run seed reaches the electronic noise (a study's subjects that differ only in their seed
// used to see bit-identical live images): same seed and frame -> same image; another seed -> other
// noise; without electronic noise the seed changes nothing (the speckle is the tissue's).
TEST_F(UltrasoundTest, TheRunSeedDrawsTheElectronicNoiseNotTheSpeckle) {
  const ContactState c = fullContact(5.0, k());
  auto frame = [&](bool noise, uint64_t run_seed) {
    UltrasoundConfig cfg;
    cfg.electronic_noise = noise;
    cfg.gain_db = 10.0;  // the noise floor shows at depth
    UltrasoundSimulator us(ph_, cfg);
    UltrasoundInput in = input(probeOnTop(0.01, 0.0, c.indentation_m, false), c);
    in.noise_seed = frameNoiseSeed(run_seed, 7);
    return us.simulate(in).image.clone();
  };
  EXPECT_EQ(cv::norm(frame(true, 1), frame(true, 1), cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(frame(true, 1), frame(true, 2), cv::NORM_L1), 0.0);
  EXPECT_EQ(cv::norm(frame(false, 1), frame(false, 2), cv::NORM_INF), 0.0);
  EXPECT_NE(frameNoiseSeed(1, 7), frameNoiseSeed(1, 8));
}

// Below the block (60 mm deep) there is no echo, only the electronic noise times the TGC. With
// the TGC's range capped the noise stays grey; uncapped (150 dB) the deep rows saturate white, as
// they did before tgc_max_db existed (D8 of the outside checks: a 0.15 m image).
TEST_F(UltrasoundTest, TheTgcRangeKeepsTheNoiseBelowTheTissueFromSaturating) {
  const ContactState c = fullContact(5.0, k());
  auto deepMean = [&](double tgc_max_db) {
    UltrasoundConfig cfg;
    cfg.depth_m = 0.12;
    cfg.tgc_max_db = tgc_max_db;
    UltrasoundSimulator us(ph_, cfg);
    const UltrasoundFrame f = us.simulate(input(probeOnTop(0.01, 0.0, c.indentation_m, false), c));
    const int r0 = int(0.09 / 0.12 * f.image.rows);  // 90-120 mm: below the block
    return cv::mean(f.image.rowRange(r0, f.image.rows))[0];
  };
  const double capped = deepMean(UltrasoundConfig{}.tgc_max_db), uncapped = deepMean(150.0);
  std::printf("grey below the block: %.1f with the 60 dB TGC range, %.1f uncapped\n", capped, uncapped);
  EXPECT_GT(uncapped, 240.0);
  EXPECT_LT(capped, 200.0);
  EXPECT_GT(capped, 5.0);  // the noise still shows at the TGC's full gain
}

TEST_F(UltrasoundTest, SpeckleIsFixedToTheTissue) {
  UltrasoundSimulator us(ph_);
  const ContactState c = fullContact(0.0, k());
  // a longitudinal view shifted laterally by exactly 8 pixels sees the same speckle, shifted
  const double dx = us.pixelSpacingLateral();
  const UltrasoundFrame f1 = us.simulate(input(probeOnTop(-0.02, -0.03, 0.0, false), c));
  const UltrasoundFrame f2 = us.simulate(input(probeOnTop(-0.02 + 8 * dx, -0.03, 0.0, false), c));
  const cv::Mat a = f1.image(cv::Rect(8 + 20, 20, 200, 300)), b = f2.image(cv::Rect(20, 20, 200, 300));
  cv::Mat fa, fb;
  a.convertTo(fa, CV_32F);
  b.convertTo(fb, CV_32F);
  cv::Mat r;
  cv::matchTemplate(fa, fb, r, cv::TM_CCOEFF_NORMED);
  EXPECT_GT(r.at<float>(0, 0), 0.9);  // same tissue, same look (only the lateral PSF edge effects differ)
  // an unrelated region of the same gel is uncorrelated
  const UltrasoundFrame f3 = us.simulate(input(probeOnTop(0.03, -0.03, 0.0, false), c));
  cv::Mat fc;
  f3.image(cv::Rect(20, 20, 200, 300)).convertTo(fc, CV_32F);
  cv::matchTemplate(fa, fc, r, cv::TM_CCOEFF_NORMED);
  EXPECT_LT(std::abs(r.at<float>(0, 0)), 0.2);
}

TEST_F(UltrasoundTest, MovingThePhantomMovesItsAnatomy) {
  UltrasoundSimulator us(ph_);
  const ContactState c = fullContact(3.0, k());
  const Eigen::Isometry3d pTu = probeOnTop(-0.03, 0.01, c.indentation_m, true);
  UltrasoundInput in = input(pTu, c);
  const UltrasoundFrame f1 = us.simulate(in);
  // move and turn the phantom; the probe moves with it -> same image
  Eigen::Isometry3d move = Eigen::Isometry3d::Identity();
  move.translate(Eigen::Vector3d(0.03, -0.02, 0.01));
  move.rotate(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  in.wTp = move * ph_.wTp;
  in.wTu = in.wTp * pTu;
  const UltrasoundFrame f2 = us.simulate(in);
  cv::Mat diff;
  cv::absdiff(f1.image, f2.image, diff);
  EXPECT_LT(cv::countNonZero(diff > 2), int(0.01 * diff.total()));
  // moving only the phantom under a fixed probe takes the vessel out of the centre
  in.wTu = ph_.wTp * pTu;
  in.wTp = ph_.wTp * Eigen::Translation3d(0.0, 0.008, 0.0);  // vessel now 8 mm to the side
  const UltrasoundFrame f3 = us.simulate(in);
  const double z_img = us.imageDepthOf(0.020, c.indentation_m);
  const Eigen::Vector2d px_plus = us.pixelOf(0.008, z_img);  // u x = +y_p in a transverse view
  const auto e_plus = fitLumen(f3.image, cv::Point2f(float(px_plus.x()), float(px_plus.y())),
                               f3.pixel_spacing_lateral_m, f3.pixel_spacing_axial_m);
  ASSERT_TRUE(e_plus.has_value());
  const double x_u = e_plus->center.x * 1e-3 - 0.5 * us.config().width_m + 0.5 * f3.pixel_spacing_lateral_m;
  EXPECT_NEAR(x_u, 0.008, 0.0005);  // the vessel moved with the phantom (+8 mm along p y = u x)
}

TEST_F(UltrasoundTest, ProbeOffTheGelGivesABlackImage) {
  UltrasoundSimulator us(ph_);
  ContactState off;  // not in contact
  // no tissue echo: below the ring-down of the lens (first ~10 mm) only TGC-amplified noise,
  // black at mid depth
  const int r12 = int(0.012 / us.pixelSpacingAxial()), r30 = int(0.030 / us.pixelSpacingAxial());
  const UltrasoundFrame f = us.simulate(input(probeOnTop(0.0, 0.0, -0.005, true), off));
  EXPECT_LT(cv::mean(f.image.rowRange(r12, r30))[0], 1.0);
  EXPECT_LT(cv::countNonZero(f.image.rowRange(r12, r30) > 20), int(0.005 * f.image.total()));
  // hovering 5 mm above the gel although the contact says "coupled": the air gap blocks it
  const UltrasoundFrame g = us.simulate(input(probeOnTop(0.0, 0.0, -0.005, true), fullContact(0.0, k())));
  EXPECT_LT(cv::mean(g.image.rowRange(r12, r30))[0], 1.0);
}

TEST_F(UltrasoundTest, PartialContactDarkensTheUncoupledColumns) {
  UltrasoundSimulator us(ph_);
  ContactState c = fullContact(3.0, k());
  for (size_t i = 0; i < c.lateral_coupling.size(); ++i) c.lateral_coupling[i] = i < 3 ? 0.0 : 1.0;
  const UltrasoundFrame f = us.simulate(input(probeOnTop(-0.04, -0.03, c.indentation_m, true), c));
  const int W = f.image.cols;
  const cv::Mat mid = f.image.rowRange(int(0.012 / f.pixel_spacing_axial_m), int(0.030 / f.pixel_spacing_axial_m));
  const double left = cv::mean(mid.colRange(0, W / 5))[0];
  const double right = cv::mean(mid.colRange(W / 2, W))[0];
  std::printf("partial contact: uncoupled side mean %.1f, coupled side mean %.1f\n", left, right);
  EXPECT_LT(left, 2.0);
  EXPECT_GT(right, 100.0);
}

TEST_F(UltrasoundTest, TiltedProbeAtTheBlockEdgeIsBlackBeyondTheGel) {
  UltrasoundSimulator us(ph_);
  // longitudinal view straddling the block's +x end (x = 0.075): columns beyond it see air
  const ContactState c = fullContact(2.0, k());
  const UltrasoundFrame f = us.simulate(input(probeOnTop(0.075, -0.03, c.indentation_m, false), c));
  const int W = f.image.cols;
  const cv::Mat mid = f.image.rowRange(int(0.012 / f.pixel_spacing_axial_m), int(0.030 / f.pixel_spacing_axial_m));
  EXPECT_GT(cv::mean(mid.colRange(10, W / 2 - 10))[0], 100.0);
  EXPECT_LT(cv::mean(mid.colRange(W / 2 + 10, W))[0], 2.0);
}

TEST_F(UltrasoundTest, SavesPngWithJsonSidecar) {
  UltrasoundSimulator us(ph_);
  const char* env = std::getenv("VHMMT_US_IMAGE_DIR");  // set to regenerate docs/images
  const std::filesystem::path dir =
      env ? std::filesystem::path(env) : std::filesystem::temp_directory_path() / "vhmmt_us_test";
  std::filesystem::create_directories(dir);
  const auto& large = ph_.vessels.at(0);
  struct View {
    const char* name;
    Eigen::Isometry3d pTu;
    double force;
  };
  const std::vector<View> views = {
      {"us_transverse_2N", probeOnTop(-0.03, large.centerline[0].y(), 2.0 / k(), true), 2.0},
      {"us_transverse_25N", probeOnTop(-0.03, large.centerline[0].y(), 25.0 / k(), true), 25.0},
      {"us_longitudinal_bifurcation_3N", probeOnTop(0.0, 0.006, 3.0 / k(), false), 3.0},
      {"us_transverse_branches_3N", probeOnTop(0.045, -0.005, 3.0 / k(), true), 3.0},
  };
  for (const View& v : views) {
    const UltrasoundFrame f = us.simulate(input(v.pTu, fullContact(v.force, k())));
    const std::string png = (dir / (std::string(v.name) + ".png")).string();
    saveUltrasoundFrame(png, f);
    const cv::Mat back = cv::imread(png, cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(back.empty());
    EXPECT_EQ(cv::norm(back, f.image, cv::NORM_INF), 0.0);
    std::ifstream js((dir / (std::string(v.name) + ".json")).string());
    std::string text((std::istreambuf_iterator<char>(js)), std::istreambuf_iterator<char>());
    EXPECT_NE(text.find("\"time_us\": 123456"), std::string::npos);
    EXPECT_NE(text.find("\"wTu\""), std::string::npos);
    EXPECT_NE(text.find("\"pixel_spacing_m\""), std::string::npos);
  }
  EXPECT_THROW(saveUltrasoundFrame("/nonexistent_dir/x.png", us.simulate(input(views[0].pTu, fullContact(1, k())))),
               std::runtime_error);
}

TEST(UltrasoundPng, CarriesItsPixelSizeInAPhysChunk) {
  // the CRC is the standard one (check value of "123456789")
  const char* chk = "123456789";
  EXPECT_EQ(pngCrc32(reinterpret_cast<const uint8_t*>(chk), 9), 0xCBF43926u);
  PhantomSpec ph = PhantomSpec::load(test::phantomPath());
  UltrasoundSimulator us(ph);
  UltrasoundInput in;
  in.wTp = ph.wTp;
  in.wTu = ph.wTp * probeOnTop(-0.03, 0.0, 0.0003, true);
  in.contact = fullContact(2.0, 6000.0);
  const UltrasoundFrame f = us.simulate(in);
  const auto path = std::filesystem::temp_directory_path() / "vhmmt_us_phys.png";
  saveUltrasoundFrame(path.string(), f);
  std::ifstream is(path, std::ios::binary);
  std::vector<uint8_t> b((std::istreambuf_iterator<char>(is)), std::istreambuf_iterator<char>());
  auto be32 = [&](size_t o) { return uint32_t(b[o]) << 24 | uint32_t(b[o + 1]) << 16 | uint32_t(b[o + 2]) << 8 | b[o + 3]; };
  bool found = false;
  for (size_t o = 8; o + 12 <= b.size();) {  // walk the chunks
    const uint32_t len = be32(o);
    const std::string type(b.begin() + o + 4, b.begin() + o + 8);
    ASSERT_LE(o + 12 + len, b.size());
    EXPECT_EQ(pngCrc32(&b[o + 4], len + 4), be32(o + 8 + len)) << "chunk " << type;
    if (type == "pHYs") {
      found = true;
      ASSERT_EQ(len, 9u);
      EXPECT_NEAR(1.0 / be32(o + 8), f.pixel_spacing_lateral_m, 1e-7);   // 6737 px/m
      EXPECT_NEAR(1.0 / be32(o + 12), f.pixel_spacing_axial_m, 1e-7);    // 7680 px/m
      EXPECT_EQ(b[o + 16], 1);                                            // unit: metre
    }
    o += 12 + len;
  }
  EXPECT_TRUE(found);
  EXPECT_EQ(cv::norm(cv::imread(path.string(), cv::IMREAD_GRAYSCALE), f.image, cv::NORM_INF), 0.0);
}

TEST_F(UltrasoundTest, RejectsBadConfig) {
  UltrasoundConfig cfg;
  cfg.depth_m = -1.0;
  EXPECT_THROW(UltrasoundSimulator(ph_, cfg), std::invalid_argument);
  cfg = UltrasoundConfig{};
  cfg.dynamic_range_db = 5.0;
  EXPECT_THROW(UltrasoundSimulator(ph_, cfg), std::invalid_argument);
}

TEST_F(UltrasoundTest, PsfFollowsFrequencyAndAperture) {
  UltrasoundSimulator us(ph_);
  // 10 MHz, 60 % bandwidth: axial sigma ~ 48 um; lateral two-way sigma ~ 0.1-0.2 mm
  EXPECT_NEAR(us.axialPsfSigma(), 4.8e-5, 0.5e-5);
  UltrasoundConfig lo;
  lo.center_frequency_hz = 5e6;
  UltrasoundSimulator us5(ph_, lo);
  EXPECT_NEAR(us5.axialPsfSigma() / us.axialPsfSigma(), 2.0, 1e-6);
  const int deep = us.config().axial_px - 1;
  EXPECT_GT(us.lateralPsfSigma(deep), us.lateralPsfSigma(deep / 2));  // receive aperture saturates
  EXPECT_GT(us5.lateralPsfSigma(deep), 1.9 * us.lateralPsfSigma(deep));
}

}  // namespace
}  // namespace vhmmt::sim

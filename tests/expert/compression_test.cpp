// The expert's tissue-compression model (expert/compression.hpp): the displacement's closed form,
// the row shifts that undo it, the indentation read off the patient model, and a sweep taken at
// one indentation re-sliced at another against the analytic truth of a depth-layered tissue.
#include "expert/compression.hpp"
#include "expert/image_metrics.hpp"
#include "expert/point_cloud_model.hpp"
#include "expert/reslice.hpp"
#include "expert/sweep_volume.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

using namespace vhmmt::expert;

namespace {

TissueCompression model() {
  TissueCompression c;
  c.enabled = true;
  c.decay_length_m = 0.015;
  c.thickness_m = 0.06;
  return c;
}

/// Probe face at s-point (x, y, -delta), beam down (-s z), lateral along s x: the surface is s z = 0.
Eigen::Isometry3d probeAt(double x, double y, double delta, double tilt = 0.0) {
  Eigen::Matrix3d R;
  R.col(0) = Eigen::Vector3d::UnitX();
  R.col(2) = -Eigen::Vector3d::UnitZ();
  R.col(1) = R.col(2).cross(R.col(0));
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R * Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, 0.0) + T.linear().col(2) * delta;  // delta along the beam
  return T;
}

/// Tissue layered in undeformed depth d: 1 mm period (the axial speckle is finer still).
double layers(double d) { return 128.0 + 100.0 * std::sin(2.0 * M_PI * d / 0.001); }

/// The frame a probe at indentation delta sees of the layered tissue: row depth z shows the
/// tissue of undeformed depth d, z = d - delta + u(d, delta) (the model's own relation).
PosedImage layeredFrame(const TissueCompression& c, const Eigen::Isometry3d& sTu, double delta) {
  PosedImage f;
  f.image = cv::Mat1b(192, 64);
  f.spacing_lateral_m = 0.0003;
  f.spacing_axial_m = 0.00013;
  f.sTu = sTu;
  f.indentation_m = delta;
  const ImageGeometry g = f.geometry();
  std::vector<float> shift;
  c.rowShifts(g.height, g.z0_m, g.spacing_axial_m, delta, shift);
  for (int r = 0; r < g.height; ++r) {
    const double d = g.z0_m + r * g.spacing_axial_m + shift[size_t(r)] + delta;
    f.image.row(r).setTo(cv::Scalar(std::lround(layers(d))));
  }
  return f;
}

}  // namespace

TEST(TissueCompression, DisplacementIsTheLoadedLayersClosedForm) {
  const TissueCompression c = model();
  EXPECT_DOUBLE_EQ(c.displacement(0.0, 0.002), 0.002);  // u(0) = delta
  EXPECT_DOUBLE_EQ(c.displacement(0.06, 0.002), 0.0);   // rigid base
  EXPECT_DOUBLE_EQ(c.displacement(0.01, 0.0), 0.0);
  EXPECT_DOUBLE_EQ(c.displacement(0.01, -0.001), 0.0);  // above the surface: nothing moves
  EXPECT_NEAR(c.displacement(0.02, 0.002), 0.002 * std::sinh(0.04 / 0.015) / std::sinh(0.06 / 0.015), 1e-15);
  TissueCompression clamp = c;
  clamp.max_indentation_m = 0.001;
  EXPECT_DOUBLE_EQ(clamp.displacement(0.0, 0.004), 0.001);
}

TEST(TissueCompression, RowShiftsMoveEachRowToItsUndeformedDepth) {
  const TissueCompression c = model();
  for (double delta : {0.0002, 0.001, 0.004}) {
    std::vector<float> s;
    c.rowShifts(384, 0.5 * 0.00013, 0.00013, delta, s);
    ASSERT_EQ(s.size(), 384u);
    for (int r = 0; r < 384; r += 17) {
      const double z = 0.5 * 0.00013 + r * 0.00013;
      const double d = z + s[size_t(r)] + delta;  // the undeformed depth the row shows
      EXPECT_NEAR(d - delta + c.displacement(d, delta), z, 1e-8) << "delta " << delta << " row " << r;
      EXPECT_LT(s[size_t(r)], 0.0f);
    }
    EXPECT_GT(s.front(), -float(delta) - 1e-9f);  // never more than the face moved
    EXPECT_LT(std::abs(s.back()), std::abs(s.front()));  // the displacement decays with depth
  }
  std::vector<float> s;
  TissueCompression off = c;
  off.enabled = false;
  off.rowShifts(10, 0.0, 0.001, 0.002, s);
  EXPECT_EQ(s, std::vector<float>(10, 0.0f));
  c.rowShifts(10, 0.0, 0.001, -0.002, s);
  EXPECT_EQ(s, std::vector<float>(10, 0.0f));
}

TEST(TissueCompression, ValidateNamesTheField) {
  TissueCompression c = model();
  c.decay_length_m = 0.0;
  try {
    c.validate();
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("decay_length_m"), std::string::npos) << e.what();
  }
  c = model();
  c.max_indentation_m = 0.07;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = model();
  c.decay_length_m = 0.004;  // L tanh(H/L) = 4 mm < the 10 mm default limit: the layer folds over
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c.max_indentation_m = 0.003;
  EXPECT_NO_THROW(c.validate());
  c.enabled = false;
  EXPECT_NO_THROW(c.validate());  // an unused model is not checked
}

TEST(TissueCompression, IndentationIsTheFaceDepthBelowTheModelAlongTheBeam) {
  std::vector<Eigen::Vector3d> pts;
  for (double x = -0.03; x <= 0.03; x += 0.002)
    for (double y = -0.03; y <= 0.03; y += 0.002) pts.emplace_back(x, y, 0.0);
  PointCloudModel pcm;
  pcm.build(pts);
  EXPECT_NEAR(indentationAlongBeam(pcm, probeAt(0.001, 0.0, 0.0015), 0.008).value(), 0.0015, 1e-9);
  EXPECT_NEAR(indentationAlongBeam(pcm, probeAt(0.0, 0.002, -0.002), 0.008).value(), -0.002, 1e-9);  // above
  // tilted 30 deg: the face is 1 mm deep along the beam, cos 30 x 1 mm below the plane
  EXPECT_NEAR(indentationAlongBeam(pcm, probeAt(0.0, 0.0, 0.001, 30 * M_PI / 180), 0.02).value(), 0.001, 1e-9);
  EXPECT_FALSE(indentationAlongBeam(pcm, probeAt(0.2, 0.0, 0.001), 0.02).has_value());  // no surface there
  Eigen::Isometry3d along = probeAt(0.0, 0.0, 0.0);
  along.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix() * along.linear();
  EXPECT_FALSE(indentationAlongBeam(pcm, along, 0.02).has_value());  // beam in the surface's plane
}

// A sweep pressed 2 mm deep, re-sliced for a probe 0.5 mm deep: with the model the preview shows
// the layers where the shallow probe sees them; plain re-slicing shows them where the deep sweep
// saw them (up to 1.5 mm off near the face, whole periods of the layering).
TEST(TissueCompression, SweepAtOneIndentationPreviewedAtAnother) {
  const TissueCompression c = model();
  const double delta_sweep = 0.002, delta_live = 0.0005;
  std::vector<PosedImage> sweep;
  for (double y = -0.004; y <= 0.004 + 1e-9; y += 0.0005)
    sweep.push_back(layeredFrame(c, probeAt(0.0, y, delta_sweep), delta_sweep));
  SweepVolumeConfig on;
  on.compression = c;
  SweepVolumeConfig off;
  const SweepVolume v_on = SweepVolume::fromSweep(sweep, 0.0003, 0.002, on, 0.0001);
  const SweepVolume v_off = SweepVolume::fromSweep(sweep, 0.0003, 0.002, off, 0.0001);
  const PosedImage truth = layeredFrame(c, probeAt(0.0, 0.00025, delta_live), delta_live);
  const ImageGeometry g = truth.geometry();
  const ResliceResult a = reslice(v_on, truth.sTu, g, delta_live);
  const ResliceResult b = reslice(v_off, truth.sTu, g, delta_live);
  ASSERT_GT(a.coverage, 0.8);
  ASSERT_GT(b.coverage, 0.8);
  const double ncc_on = normalizedCrossCorrelation(a.image, truth.image, a.mask);
  const double ncc_off = normalizedCrossCorrelation(b.image, truth.image, b.mask);
  std::printf("preview NCC against the shallow probe's frame: with the model %.4f, plain %.4f\n", ncc_on, ncc_off);
  EXPECT_GT(ncc_on, 0.97);
  EXPECT_LT(ncc_off, 0.5);
  // the reference implementation applies the same shifts
  cv::Mat1b ref, ref_mask;
  resliceReference(v_on, truth.sTu, g, ref, ref_mask, delta_live);
  EXPECT_GT(normalizedCrossCorrelation(ref, truth.image, ref_mask), 0.97);
  // re-sliced at the sweep's own indentation, the compounded volume gives the sweep back
  const ResliceResult same = reslice(v_on, sweep[8].sTu, g, delta_sweep);
  EXPECT_GT(normalizedCrossCorrelation(same.image, sweep[8].image, same.mask), 0.97);
}

// Calibration math on synthetic correspondences (no rendering): hand-eye from marker poses and
// from projected marker corners, pivot test, error injection, marker assets.
#include <gtest/gtest.h>

#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include <filesystem>
#include <random>

#include "controllers/kinematics.hpp"
#include "expert/calibration.hpp"
#include "sim/markers.hpp"

using namespace vhmmt;
using namespace vhmmt::expert;
using Eigen::Isometry3d;
using Eigen::Vector3d;

namespace {
constexpr double kPi = 3.14159265358979323846;
const std::string kUrdf = std::string(VHMMT_SOURCE_DIR) + "/models/panda/panda_probe.urdf";

/// The expert's marker models, matching sim::defaultRobotMarkers().
std::vector<MarkerModel> markerModels() {
  std::vector<MarkerModel> v;
  for (const auto& p : sim::defaultRobotMarkers()) v.push_back({p.id, p.body, p.size_m, p.bodyTa});
  return v;
}

/// Camera 45 deg above the horizontal, looking at the workspace from +x (OpenCV frame r).
Isometry3d trueSTr() {
  const Vector3d pos(1.15, 0.02, 0.70), target(0.45, 0.0, 0.05);
  const Vector3d z = (target - pos).normalized();
  const Vector3d x = z.cross(Vector3d::UnitZ()).normalized();  // image right
  const Vector3d y = z.cross(x);                               // image down
  Isometry3d T = Isometry3d::Identity();
  T.linear() << x, y, z;
  T.translation() = pos;
  return T;
}

std::vector<ctrl::Vec7> robotPoses(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<ctrl::Vec7> qs;
  for (int i = 0; i < n; ++i) {
    ctrl::Vec7 q;
    q << 0.5 * u(rng), 0.2 + 0.3 * u(rng), 0.4 * u(rng), -2.0 + 0.4 * u(rng), 0.4 * u(rng), 2.0 + 0.4 * u(rng),
        0.785 + 0.8 * u(rng);
    qs.push_back(q);
  }
  return qs;
}

/// Marker visible: in front of the camera, facing it (> 15 deg), projecting inside the image.
bool visible(const Isometry3d& rTa, const CameraIntrinsics& K, double size) {
  if (rTa.translation().z() < 0.1) return false;
  const Vector3d to_cam = -rTa.translation().normalized();
  if (rTa.linear().col(2).dot(to_cam) < std::sin(15.0 * kPi / 180.0)) return false;
  for (const auto& c : markerCorners(size)) {
    const Vector3d p = rTa * c;
    const double u = K.fx * p.x() / p.z() + K.cx, v = K.fy * p.y() / p.z() + K.cy;
    if (u < 0 || v < 0 || u > K.width - 1 || v > K.height - 1) return false;
  }
  return true;
}
}  // namespace

TEST(HandEye, SeparableSolutionIsExactWithoutNoise) {
  const auto kin = ctrl::Kinematics::fromUrdf(kUrdf);
  const Isometry3d sTr = trueSTr();
  const auto markers = markerModels();
  std::vector<HandEyeSample> samples;
  for (const auto& q : robotPoses(5, 1))
    for (const auto& m : markers) {
      HandEyeSample s;
      s.sTa = linkPoseInBase(kin, q, m.link) * m.lTa;
      s.rTa = sTr.inverse() * s.sTa;
      samples.push_back(s);
    }
  for (auto mode : {SeparableRotation::Orientations, SeparableRotation::CornerPositions}) {
    SeparableOptions o;
    o.rotation = mode;
    for (auto& s : samples) s.size_m = 0.03;
    const auto r = solveHandEyeSeparable(samples, {}, o);
    const auto e = poseError(r.sTr, sTr);
    EXPECT_LT(e.translation_mm, 1e-6);
    EXPECT_LT(e.rotation_deg, 1e-5);  // acos near 1 limits the resolution
    EXPECT_LT(r.rms_translation_residual_m, 1e-9);
  }
}

TEST(HandEye, SeparableSolutionAveragesPoseNoise) {
  const auto kin = ctrl::Kinematics::fromUrdf(kUrdf);
  const Isometry3d sTr = trueSTr();
  const auto markers = markerModels();
  std::mt19937_64 rng(11);
  std::vector<HandEyeSample> samples;
  for (const auto& q : robotPoses(20, 2))
    for (const auto& m : markers) {
      HandEyeSample s;
      s.sTa = linkPoseInBase(kin, q, m.link) * m.lTa;
      // 1 mm / 0.5 deg measurement noise on every marker pose
      s.rTa = perturbPose(sTr.inverse() * s.sTa, 0.001 * std::abs(std::normal_distribution<>(0, 1)(rng)),
                          0.5 * kPi / 180.0 * std::abs(std::normal_distribution<>(0, 1)(rng)), rng);
      samples.push_back(s);
    }
  const auto r = solveHandEyeSeparable(samples);
  const auto e = poseError(r.sTr, sTr);
  EXPECT_LT(e.translation_mm, 2.5);
  EXPECT_LT(e.rotation_deg, 0.25);
  EXPECT_GT(r.rms_translation_residual_m, 0.0005);  // the residual reflects the noise
  SeparableOptions zhuang;
  zhuang.rotation = SeparableRotation::Orientations;
  const auto ro = solveHandEyeSeparable(samples, {}, zhuang);
  EXPECT_LT(poseError(ro.sTr, sTr).translation_mm, 2.5);
  EXPECT_LT(poseError(ro.sTr, sTr).rotation_deg, 0.25);
  EXPECT_THROW(solveHandEyeSeparable({}), std::invalid_argument);
}

// The full measurement path without rendering: corners projected with pixel noise, poses by
// solvePnP(IPPE_SQUARE), separable solution, then the reprojection refinement.
TEST(HandEye, FromProjectedCornersWithPixelNoise) {
  const auto kin = ctrl::Kinematics::fromUrdf(kUrdf);
  const Isometry3d sTr = trueSTr();
  const auto markers = markerModels();
  const auto K = CameraIntrinsics::fromFovy(42.0 * kPi / 180.0, 640, 480);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> px(0.0, 0.3);
  std::vector<HandEyeSample> samples;
  for (const auto& q : robotPoses(30, 3)) {
    std::vector<MarkerDetection> dets;
    for (const auto& m : markers) {
      const Isometry3d rTa = sTr.inverse() * linkPoseInBase(kin, q, m.link) * m.lTa;
      if (!visible(rTa, K, m.size_m)) continue;
      MarkerDetection d;
      d.id = m.id;
      std::vector<cv::Point3d> obj;
      std::vector<cv::Point2d> img;
      const auto c = markerCorners(m.size_m);
      for (int i = 0; i < 4; ++i) {
        const Vector3d p = rTa * c[i];
        d.corners_px[i] = Eigen::Vector2d(K.fx * p.x() / p.z() + K.cx + px(rng), K.fy * p.y() / p.z() + K.cy + px(rng));
        obj.emplace_back(c[i].x(), c[i].y(), 0.0);
        img.emplace_back(d.corners_px[i].x(), d.corners_px[i].y());
      }
      cv::Vec3d rv, tv;
      ASSERT_TRUE(cv::solvePnP(obj, img, K.K(), cv::noArray(), rv, tv, false, cv::SOLVEPNP_IPPE_SQUARE));
      cv::Matx33d R;
      cv::Rodrigues(rv, R);
      for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b) d.rTa.linear()(a, b) = R(a, b);
        d.rTa.translation()[a] = tv[a];
      }
      dets.push_back(d);
    }
    const auto s = makeHandEyeSamples(kin, q, markers, dets);
    samples.insert(samples.end(), s.begin(), s.end());
  }
  ASSERT_GT(samples.size(), 30u) << "too few visible markers in the synthetic poses";
  const auto sep = solveHandEyeSeparable(samples);
  SeparableOptions zhuang;
  zhuang.rotation = SeparableRotation::Orientations;
  const auto sep_o = solveHandEyeSeparable(samples, {}, zhuang);
  const auto ref = refineHandEyeReprojection(samples, K, sep.sTr);
  const auto es = poseError(sep.sTr, sTr), er = poseError(ref.sTr, sTr), eo = poseError(sep_o.sTr, sTr);
  std::printf("separable from marker orientations (Zhuang-style, outliers dropped: %d of %zu kept): %.2f mm %.3f deg\n",
              sep_o.samples, samples.size(), eo.translation_mm, eo.rotation_deg);
  RecordProperty("separable_mm", std::to_string(es.translation_mm));
  RecordProperty("refined_mm", std::to_string(er.translation_mm));
  std::printf("hand-eye from %zu marker views, 0.3 px noise: separable %.2f mm %.3f deg, refined %.2f mm %.3f deg, "
              "reprojection %.2f px\n",
              samples.size(), es.translation_mm, es.rotation_deg, er.translation_mm, er.rotation_deg,
              ref.reprojection_rms_px);
  EXPECT_LT(es.translation_mm, 5.0);
  EXPECT_LT(es.rotation_deg, 0.5);
  EXPECT_LT(er.translation_mm, 1.0);
  EXPECT_LT(er.rotation_deg, 0.1);
  EXPECT_LT(ref.reprojection_rms_px, 0.6);
}

TEST(Pivot, RecoversTipAndDetectsModelError) {
  const auto kin = ctrl::Kinematics::fromUrdf(kUrdf);
  const Vector3d model_tip = kin.fTu().translation();  // from the URDF (the CAD model)
  const Vector3d true_tip = model_tip + Vector3d(0.0004, -0.0003, 0.0006);  // the real probe sits 0.78 mm off
  Isometry3d sTf0 = Isometry3d::Identity();
  sTf0.linear() = Eigen::AngleAxisd(kPi, Vector3d::UnitX()).toRotationMatrix();
  sTf0.translation() = Vector3d(0.5, 0.0, 0.3);
  const auto poses = simulatePivotPoses(true_tip, sTf0, 40, 30.0 * kPi / 180.0, 0.0001, 0.02 * kPi / 180.0, 9);
  const auto r = pivotCalibration(poses);
  EXPECT_LT((r.tip_f - true_tip).norm(), 0.0003) << r.tip_f.transpose();
  EXPECT_LT((r.pivot_s - sTf0 * true_tip).norm(), 0.0003);
  EXPECT_NEAR((r.tip_f - model_tip).norm(), (true_tip - model_tip).norm(), 0.0003);
  EXPECT_LT(r.rms_residual_m, 0.0005);
  // without rotation the problem is degenerate, and the condition number says so
  const auto flat = simulatePivotPoses(true_tip, sTf0, 10, 1e-6, 0.0, 0.0, 1);
  EXPECT_GT(pivotCalibration(flat).condition, 1e4);
  EXPECT_THROW(pivotCalibration({sTf0, sTf0}), std::invalid_argument);
}

TEST(CalibrationError, InjectsExactMagnitudesDeterministically) {
  StationCalibration c{trueSTr(), Isometry3d::Identity()};
  c.fTu.translation() = Vector3d(0, 0, 0.16);
  CalibrationErrorConfig e;
  e.sTr_translation_mm = 5.0;
  e.sTr_rotation_deg = 2.0;
  e.fTu_translation_mm = 1.0;
  e.fTu_rotation_deg = 0.5;
  e.seed = 42;
  const auto a = injectCalibrationError(c, e), b = injectCalibrationError(c, e);
  EXPECT_TRUE(a.sTr.isApprox(b.sTr, 0.0));
  // the error is applied in the calibrated transform's own frame: T_err = T * D, |D| as configured
  const auto d_sTr = poseError(c.sTr.inverse() * a.sTr, Isometry3d::Identity());
  EXPECT_NEAR(d_sTr.translation_mm, 5.0, 1e-9);
  EXPECT_NEAR(d_sTr.rotation_deg, 2.0, 1e-9);
  EXPECT_NEAR(poseError(a.fTu, c.fTu).rotation_deg, 0.5, 1e-9);
  e.seed = 43;
  EXPECT_FALSE(injectCalibrationError(c, e).sTr.isApprox(a.sTr, 1e-6));
  e.sTr_rotation_deg = -1.0;
  EXPECT_THROW(injectCalibrationError(c, e), std::invalid_argument);
}

TEST(Markers, AssetsAreDetectableImagesAndMjcfSnippets) {
  const std::string dir = (std::filesystem::temp_directory_path() / "vhmmt_markers_test").string();
  const auto placements = sim::defaultRobotMarkers();
  const auto assets = sim::buildMarkerAssets(placements, dir);
  ASSERT_EQ(assets.png_files.size(), placements.size());
  EXPECT_NE(assets.assets_xml.find("texture"), std::string::npos);
  ASSERT_TRUE(assets.body_xml.count("panda_link8"));
  EXPECT_NE(assets.body_xml.at("panda_link8").find("marker_3"), std::string::npos);
  // the PNG itself decodes to the right id (the quiet zone makes it detectable)
  const cv::Mat img = cv::imread(assets.png_files[2]);
  ASSERT_FALSE(img.empty());
  cv::Mat padded;
  cv::copyMakeBorder(img, padded, 20, 20, 20, 20, cv::BORDER_CONSTANT, cv::Scalar(255, 255, 255));
  const auto det = detectMarkers(padded, CameraIntrinsics::fromFovy(1.0, padded.cols, padded.rows),
                                 {{placements[2].id, placements[2].size_m}});
  ASSERT_EQ(det.size(), 1u);
  EXPECT_EQ(det[0].id, placements[2].id);
  sim::MarkerPlacement bad;
  bad.id = 99;  // DICT_4X4_50 has ids 0..49
  EXPECT_THROW(sim::buildMarkerAssets({bad}, dir), std::invalid_argument);
}

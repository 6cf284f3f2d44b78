// Calibration of the expert station (paper Sec. II-B "Calibration"):
//  * hand-eye sTr (RGB-D camera r in the follower base s) from ArUco markers on the robot in
//    known poses: sTl(q) lTai = sTr rTai, with sTl from forward kinematics, lTai from the
//    marker model (l = flange f for the end-effector markers: the paper's fTai) and rTai from
//    cv::aruco detection + solvePnP(IPPE_SQUARE). Solved with the separable (Zhuang-style)
//    solution - rotation by least squares over quaternions, then translation by linear least
//    squares - and optionally refined by minimising the corner reprojection error of all
//    observations at once;
//  * probe fTu from the model (URDF/CAD), checked by a pivot test (tip fixed, flange rotated
//    about it, pivot least squares);
//  * deliberate calibration error injection for studies.
//
// The math takes plain correspondences (testable without rendering); detectMarkers() turns an
// RGB image into them. Units: m and rad inside; *_mm / *_deg only in reported errors and in the
// error-injection config, as named.
#pragma once

#include <opencv2/core.hpp>

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "controllers/kinematics.hpp"

namespace vhmmt::expert {

/// Pinhole intrinsics of the RGB camera (pixels), OpenCV convention (x right, y down, z ahead).
struct CameraIntrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;
  std::vector<double> distortion;  ///< OpenCV order (k1, k2, p1, p2, k3); empty = none
  cv::Matx33d K() const { return {fx, 0, cx, 0, fy, cy, 0, 0, 1}; }
  /// From a vertical field of view (MuJoCo cameras), principal point at the image centre.
  static CameraIntrinsics fromFovy(double fovy_rad, int width, int height);
};

/// A marker the expert station knows about: glued to robot link `link` in pose lTa.
/// Marker frame: OpenCV ArUco convention (centre of the black square, x right, y up in the
/// printed image, z out of the face).
struct MarkerModel {
  int id = 0;
  std::string link = "panda_link8";  ///< URDF link; the flange link gives fTai
  double size_m = 0.03;              ///< black square edge
  Eigen::Isometry3d lTa = Eigen::Isometry3d::Identity();
};

/// One detected marker in one image.
struct MarkerDetection {
  int id = -1;
  std::array<Eigen::Vector2d, 4> corners_px{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero(),
                                            Eigen::Vector2d::Zero()};  ///< OpenCV order: top-left, top-right, bottom-right, bottom-left
  Eigen::Isometry3d rTa = Eigen::Isometry3d::Identity();  ///< from solvePnP (IPPE_SQUARE)
  double reprojection_rms_px = 0.0;
};

/// Corners of a square marker of edge size_m in its own frame, in detection order.
std::array<Eigen::Vector3d, 4> markerCorners(double size_m);

/// Detects markers of known ids in an RGB or grey image (cv::aruco, subpixel corners) and
/// estimates each pose by solvePnP(IPPE_SQUARE). Markers whose id is not in `sizes_m`
/// (id -> edge, m) are ignored. dictionary: cv::aruco predefined id (0 = DICT_4X4_50).
std::vector<MarkerDetection> detectMarkers(const cv::Mat& image, const CameraIntrinsics& K,
                                           const std::map<int, double>& sizes_m, int dictionary = 0);

/// One hand-eye correspondence: the marker pose in s from FK and the marker model, and what the
/// camera measured (pose, and corners for the reprojection refinement).
struct HandEyeSample {
  int marker_id = -1;
  Eigen::Isometry3d sTa = Eigen::Isometry3d::Identity();  ///< sTl(q) * lTa
  Eigen::Isometry3d rTa = Eigen::Isometry3d::Identity();  ///< measured
  double size_m = 0.0;
  bool has_corners = false;
  std::array<Eigen::Vector2d, 4> corners_px{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero(),
                                            Eigen::Vector2d::Zero()};
};

struct HandEyeResult {
  Eigen::Isometry3d sTr = Eigen::Isometry3d::Identity();
  int samples = 0;
  double rms_translation_residual_m = 0.0;  ///< |sTa - sTr rTa| translation, RMS over samples
  double rms_rotation_residual_rad = 0.0;
  double reprojection_rms_px = 0.0;  ///< of all corners through sTr (0 if no corners)
};

/// Pose of URDF link `link` in the base s at joint angles q (the base link itself: identity).
/// @throws std::invalid_argument naming the link if it is not on the base-flange chain.
Eigen::Isometry3d linkPoseInBase(const ctrl::Kinematics& kin, const ctrl::Vec7& q, const std::string& link);
/// Correspondences for one robot pose: every detection whose id is in `markers`.
std::vector<HandEyeSample> makeHandEyeSamples(const ctrl::Kinematics& kin, const ctrl::Vec7& q,
                                              const std::vector<MarkerModel>& markers,
                                              const std::vector<MarkerDetection>& detections);

/// How the separable solution gets its rotation (the translation is always the linear least
/// squares t = mean(t(sTa_i) - R t(rTa_i)) afterwards).
enum class SeparableRotation {
  /// Zhuang-style, from the marker orientations: the quaternion least-squares mean of
  /// R(sTa_i) R(rTa_i)^T (eigenvector of the largest eigenvalue of sum w q q^T). Sensitive to the
  /// poorly conditioned orientation of small markers seen from afar (IPPE flips).
  Orientations,
  /// From the marker corner positions (4 per sample, s vs r): Horn's closed-form quaternion
  /// least squares. Uses only positions, which PnP measures far better than orientations.
  CornerPositions,
};

struct SeparableOptions {
  SeparableRotation rotation = SeparableRotation::CornerPositions;
  /// Robustness: after a first solve, samples whose residual exceeds max(outlier_factor x the
  /// median, the floors below) are dropped and the solution recomputed (0 = no rejection).
  double outlier_factor = 3.0;
  double outlier_floor_m = 0.003;
  double outlier_floor_rad = 0.035;
};

/// Separable solution of sTa_i = sTr rTa_i: rotation first (see SeparableRotation), then the
/// translation by linear least squares. Samples can be weighted (empty = equal). Fills
/// HandEyeResult.samples with the number of inliers.
/// @throws std::invalid_argument with no samples or mismatched weights.
HandEyeResult solveHandEyeSeparable(const std::vector<HandEyeSample>& samples, const std::vector<double>& weights = {},
                                    const SeparableOptions& opt = {});
/// Refines sTr by minimising the reprojection error of every corner of every sample with
/// corners (Levenberg-Marquardt, solvePnP ITERATIVE from the initial guess): all views of all
/// robot poses form one PnP problem, the robot being the calibration rig. Views whose corner
/// RMS exceeds max(outlier_px, 3 x the median) are dropped (up to two rounds; 0 = keep all).
/// The result's residuals and `samples` are over the kept views.
/// @throws std::invalid_argument if no sample has corners.
HandEyeResult refineHandEyeReprojection(const std::vector<HandEyeSample>& samples, const CameraIntrinsics& K,
                                        const Eigen::Isometry3d& sTr_initial, double outlier_px = 1.5);
/// Residuals of a given sTr against the samples (fills the RMS fields).
HandEyeResult evaluateHandEye(const std::vector<HandEyeSample>& samples, const CameraIntrinsics* K,
                              const Eigen::Isometry3d& sTr);

/// A calibration run: feed RGB images with the joint angles the robot held while each was taken
/// (robot still), then solve. What a real station does with its camera stream and robot state.
class HandEyeCalibrator {
 public:
  /// @throws std::invalid_argument for no markers or intrinsics with non-positive focal lengths.
  HandEyeCalibrator(const ctrl::Kinematics& kin, std::vector<MarkerModel> markers, const CameraIntrinsics& K,
                    int dictionary = 0);
  /// Detects the known markers in `image` (RGB/grey) taken at joint angles q; returns how many
  /// were used (detections with a reprojection RMS above max_view_reprojection_px are dropped).
  int addView(const cv::Mat& image, const ctrl::Vec7& q);
  /// Separable solution, then (refine) the reprojection refinement over all corners.
  /// @throws std::invalid_argument if no marker was ever seen.
  HandEyeResult solve(bool refine = true, const SeparableOptions& opt = {}) const;
  const std::vector<HandEyeSample>& samples() const { return samples_; }
  int views() const { return views_; }
  double max_view_reprojection_px = 2.0;

 private:
  const ctrl::Kinematics& kin_;
  std::vector<MarkerModel> markers_;
  std::map<int, double> sizes_;
  CameraIntrinsics K_;
  int dictionary_;
  std::vector<HandEyeSample> samples_;
  int views_ = 0;
};

/// Pivot calibration: sTf_i * tip_f = pivot_s for all i. Linear least squares in (tip_f, pivot_s).
struct PivotResult {
  Eigen::Vector3d tip_f = Eigen::Vector3d::Zero();    ///< probe tip in the flange frame (m)
  Eigen::Vector3d pivot_s = Eigen::Vector3d::Zero();  ///< fixed point in the base (m)
  double rms_residual_m = 0.0;
  int samples = 0;
  double condition = 0.0;  ///< ratio of extreme singular values (large: too little rotation)
};
/// @throws std::invalid_argument with fewer than 3 poses.
PivotResult pivotCalibration(const std::vector<Eigen::Isometry3d>& sTf);
/// Flange poses of a simulated pivot test: the true tip `fTtip` (position in f) held on
/// `pivot_s`, the flange tilted by up to max_tilt_rad in random directions about the tip (and
/// spun about the probe axis), then FK noise added (position std pos_noise_m, rotation std
/// rot_noise_rad about a random axis).
std::vector<Eigen::Isometry3d> simulatePivotPoses(const Eigen::Vector3d& tip_f, const Eigen::Isometry3d& sTf_nominal,
                                                  int n, double max_tilt_rad, double pos_noise_m, double rot_noise_rad,
                                                  std::uint64_t seed);

/// Pose error of an estimate against the truth.
struct PoseError {
  double translation_mm = 0.0;
  double rotation_deg = 0.0;
};
PoseError poseError(const Eigen::Isometry3d& estimate, const Eigen::Isometry3d& truth);

/// Deliberate calibration error for studies (mm / deg as named; directions random from seed).
struct CalibrationErrorConfig {
  double sTr_translation_mm = 0.0;
  double sTr_rotation_deg = 0.0;
  double fTu_translation_mm = 0.0;
  double fTu_rotation_deg = 0.0;
  std::uint64_t seed = 1;
};
/// T * [R(axis, rotation), translation along a random unit vector]: an error of exactly the
/// given magnitudes in T's own frame.
Eigen::Isometry3d perturbPose(const Eigen::Isometry3d& T, double translation_m, double rotation_rad, std::mt19937_64& rng);

/// The station's calibration (what TeleopMapping is built from).
struct StationCalibration {
  Eigen::Isometry3d sTr = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d fTu = Eigen::Isometry3d::Identity();
};
/// Applies the configured error (deterministic for a seed). @throws std::invalid_argument for
/// negative or non-finite magnitudes.
StationCalibration injectCalibrationError(const StationCalibration& c, const CalibrationErrorConfig& e);

}  // namespace vhmmt::expert

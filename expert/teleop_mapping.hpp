// The paper's teleoperation mapping (Sec. II-B "Calibration"):
//   sTf = T_off * sTr * mTh * inv(fTu)
// with sTr the hand-eye calibration (RGB-D camera r in follower base s), fTu the probe
// calibration (ultrasound frame u in flange f), mTh the expert's handle pose in the master base,
// and T_off the alignment/indexing offset. On re-indexing, T_off <- sTf0 * inv(inv(T_off) * sTf1)
// keeps the commanded pose still (sTf1 = sTf0).
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace vhmmt::expert {

class TeleopMapping {
 public:
  TeleopMapping(const Eigen::Isometry3d& sTr, const Eigen::Isometry3d& fTu)
      : sTr_(sTr), fTu_(fTu) {}

  /// Commanded follower flange pose for the handle pose mTh.
  Eigen::Isometry3d commandedFlange(const Eigen::Isometry3d& mTh) const {
    return T_off_ * sTr_ * mTh * fTu_.inverse();
  }
  /// Offset that makes the handle pose mTh command exactly the flange pose sTf_now (alignment).
  void alignTo(const Eigen::Isometry3d& sTf_now, const Eigen::Isometry3d& mTh) {
    T_off_ = Eigen::Isometry3d::Identity();
    T_off_ = sTf_now * commandedFlange(mTh).inverse();
  }
  /// Re-indexing: sTf0 is the pose commanded before the clutch was pressed, mTh the handle pose
  /// at release. T_off <- sTf0 * inv(inv(T_off) * sTf1), where sTf1 is what mTh would command now.
  /// With orientation = false only the translation of T_off changes (the follower's position is
  /// kept; a handle rotated during the clutch then rotates the follower on release).
  void reindex(const Eigen::Isometry3d& sTf0, const Eigen::Isometry3d& mTh, bool orientation = true) {
    const Eigen::Isometry3d sTf1 = commandedFlange(mTh);
    if (orientation) {
      T_off_ = sTf0 * (T_off_.inverse() * sTf1).inverse();
    } else {
      const Eigen::Isometry3d X1 = sTr_ * mTh * fTu_.inverse();
      T_off_.translation() = sTf0.translation() - T_off_.linear() * X1.translation();
    }
  }

  /// Commanded probe pose sTu = T_off sTr mTh (follower base s). Its origin is the haptic
  /// interface point (HIP) of the virtual fixture, whose cloud lives in s.
  Eigen::Isometry3d commandedProbe(const Eigen::Isometry3d& mTh) const { return T_off_ * sTr_ * mTh; }
  /// HIP in the follower base s (m) for the handle pose mTh.
  Eigen::Vector3d hipInBase(const Eigen::Isometry3d& mTh) const { return commandedProbe(mTh).translation(); }
  /// A vector (velocity, force) in the master base m mapped into s, and back.
  Eigen::Vector3d vectorToBase(const Eigen::Vector3d& v_m) const { return (T_off_.linear() * sTr_.linear()) * v_m; }
  /// Fixture force in s (N) -> force for the device in its base m (N).
  Eigen::Vector3d forceToMaster(const Eigen::Vector3d& f_s) const {
    return (T_off_.linear() * sTr_.linear()).transpose() * f_s;
  }
  /// Alignment error (rad): angle between the handle orientation mTh and the probe orientation
  /// the expert sees in the camera image, rTu = inv(sTr) sTf fTu (independent of T_off).
  double alignmentError(const Eigen::Isometry3d& sTf_now, const Eigen::Isometry3d& mTh) const {
    const Eigen::Matrix3d R_rTu = sTr_.linear().transpose() * sTf_now.linear() * fTu_.linear();
    const Eigen::Matrix3d R = mTh.linear().transpose() * R_rTu;
    const double c = std::clamp(0.5 * (R.trace() - 1.0), -1.0, 1.0);
    return std::acos(c);
  }
  void setOffset(const Eigen::Isometry3d& T_off) { T_off_ = T_off; }

  const Eigen::Isometry3d& T_off() const { return T_off_; }
  const Eigen::Isometry3d& sTr() const { return sTr_; }
  const Eigen::Isometry3d& fTu() const { return fTu_; }
  void setCalibration(const Eigen::Isometry3d& sTr, const Eigen::Isometry3d& fTu) {
    sTr_ = sTr;
    fTu_ = fTu;
  }

 private:
  Eigen::Isometry3d sTr_, fTu_;
  Eigen::Isometry3d T_off_ = Eigen::Isometry3d::Identity();
};

}  // namespace vhmmt::expert

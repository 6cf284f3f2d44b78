// The paper's teleoperation mapping (Sec. II-B "Calibration"):
//   sTf = T_off * sTr * mTh * inv(fTu)
// with sTr the hand-eye calibration (RGB-D camera r in follower base s), fTu the probe
// calibration (ultrasound frame u in flange f), mTh the expert's handle pose in the master base,
// and T_off the alignment/indexing offset. On re-indexing, T_off <- sTf0 * inv(inv(T_off) * sTf1)
// keeps the commanded pose still (sTf1 = sTf0).
#pragma once

#include <Eigen/Geometry>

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
  void reindex(const Eigen::Isometry3d& sTf0, const Eigen::Isometry3d& mTh) {
    const Eigen::Isometry3d sTf1 = commandedFlange(mTh);
    T_off_ = sTf0 * (T_off_.inverse() * sTf1).inverse();
  }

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

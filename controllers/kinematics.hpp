// Forward kinematics and the geometric Jacobian of the Panda, read from the URDF (the one
// kinematic truth) with urdfdom. No MuJoCo here.
#pragma once

#include <string>
#include <vector>

#include "controllers/robot_api.hpp"

namespace vhmmt::ctrl {

/// Serial chain base -> flange with the Panda's limits. Immutable after construction; cheap to
/// copy; thread-safe for concurrent const use.
class Kinematics {
 public:
  /// Loads the chain from `urdf_path`, from link `base` to link `flange`; `probe` (may be empty)
  /// names the ultrasound frame u below the flange, giving fTu.
  /// @throws std::runtime_error naming the file and the missing link/joint.
  static Kinematics fromUrdf(const std::string& urdf_path, const std::string& base = "panda_link0",
                             const std::string& flange = "panda_link8",
                             const std::string& probe = "us_probe");

  /// sTf: flange pose in the base frame.
  Eigen::Isometry3d forward(const Vec7& q) const;
  /// Poses in the base frame of the child link of every joint in the chain (revolute and fixed),
  /// in chain order; names in linkNames().
  std::vector<Eigen::Isometry3d> linkPoses(const Vec7& q) const;
  const std::vector<std::string>& linkNames() const { return link_names_; }
  /// 6x7 geometric Jacobian of the flange origin in the base frame (linear rows first).
  Jac jacobian(const Vec7& q) const;
  /// Jacobian of a point fixed to the flange, given by fTp (e.g. fTu for the probe face).
  Jac jacobian(const Vec7& q, const Eigen::Isometry3d& fTp) const;
  /// sTf and the flange Jacobian (base frame, linear rows first) in one pass over the chain
  /// (what an IK iteration needs; about half the cost of forward() + jacobian()).
  void forwardAndJacobian(const Vec7& q, Eigen::Isometry3d& sTf, Jac& J) const;

  /// fTu: ultrasound probe frame (face centre; x lateral, z along the beam) in the flange frame.
  const Eigen::Isometry3d& fTu() const { return fTu_; }

  const Vec7& qMin() const { return q_min_; }
  const Vec7& qMax() const { return q_max_; }
  const Vec7& dqMax() const { return dq_max_; }
  const Vec7& tauMax() const { return tau_max_; }
  const std::vector<std::string>& jointNames() const { return joint_names_; }
  const std::string& sourcePath() const { return source_; }

 private:
  struct Joint {
    Eigen::Isometry3d parent_T_joint;  // joint frame in the parent link frame (at q = 0)
    Eigen::Vector3d axis;              // in the joint frame
    int q_index;                       // -1 for fixed
  };
  std::vector<Joint> joints_;  // base -> flange, fixed joints included
  std::vector<std::string> link_names_, joint_names_;
  Eigen::Isometry3d fTu_ = Eigen::Isometry3d::Identity();
  Vec7 q_min_, q_max_, dq_max_, tau_max_;
  std::string source_;
};

/// Orientation error as a rotation vector (rad), base frame: R_err = R_goal * R^T.
Eigen::Vector3d rotationError(const Eigen::Matrix3d& R_goal, const Eigen::Matrix3d& R);
/// 6-vector pose error [p_goal - p; rotationError] in the base frame.
Vec6 poseError(const Eigen::Isometry3d& goal, const Eigen::Isometry3d& current);

}  // namespace vhmmt::ctrl

#include "controllers/kinematics.hpp"

#include <urdf_parser/urdf_parser.h>

#include <filesystem>

#include <algorithm>
#include <sstream>
#include <stdexcept>

namespace vhmmt::ctrl {
namespace {

Eigen::Isometry3d toIsometry(const urdf::Pose& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z)
                   .normalized()
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  return T;
}

[[noreturn]] void fail(const std::string& file, const std::string& what) {
  throw std::runtime_error("URDF " + file + ": " + what);
}

}  // namespace

namespace {

/// The parsed URDF file; throws naming the file if it is missing, a directory or not URDF.
urdf::ModelInterfaceSharedPtr parseUrdf(const std::string& urdf_path) {
  std::error_code ec;
  if (!std::filesystem::exists(urdf_path, ec)) fail(urdf_path, "file not found");
  if (std::filesystem::is_directory(urdf_path, ec)) fail(urdf_path, "is a directory, not a URDF file");
  urdf::ModelInterfaceSharedPtr model = urdf::parseURDFFile(urdf_path);
  if (!model) fail(urdf_path, "cannot be parsed as URDF (not XML, or no <robot> with valid links and joints)");
  return model;
}

/// The joints from the base link down to the flange link, in that order.
std::vector<urdf::JointConstSharedPtr> chainToFlange(const urdf::ModelInterface& model,
                                                     const std::string& urdf_path,
                                                     const std::string& base,
                                                     const std::string& flange) {
  urdf::LinkConstSharedPtr link = model.getLink(flange);
  if (!link) fail(urdf_path, "no flange link '" + flange + "'");

  // walk up from the flange to the base, then reverse
  std::vector<urdf::JointConstSharedPtr> chain;
  while (link && link->name != base) {
    if (!link->parent_joint) fail(urdf_path, "link '" + link->name + "' is not below '" + base + "'");
    chain.push_back(link->parent_joint);
    link = model.getLink(link->parent_joint->parent_link_name);
  }
  std::reverse(chain.begin(), chain.end());
  return chain;
}

/// fTu: the probe link's pose in the flange frame, over fixed joints only.
Eigen::Isometry3d probeInFlange(const urdf::ModelInterface& model, const std::string& urdf_path,
                                const std::string& flange, const std::string& probe) {
  urdf::LinkConstSharedPtr p = model.getLink(probe);
  if (!p) fail(urdf_path, "no probe link '" + probe + "'");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  while (p && p->name != flange) {
    if (!p->parent_joint) fail(urdf_path, "probe link '" + probe + "' is not below '" + flange + "'");
    if (p->parent_joint->type != urdf::Joint::FIXED)
      fail(urdf_path, "joint '" + p->parent_joint->name + "' between flange and probe is not fixed");
    T = toIsometry(p->parent_joint->parent_to_joint_origin_transform) * T;
    p = model.getLink(p->parent_joint->parent_link_name);
  }
  return T;
}

}  // namespace

Kinematics Kinematics::fromUrdf(const std::string& urdf_path, const std::string& base,
                                const std::string& flange, const std::string& probe) {
  urdf::ModelInterfaceSharedPtr model = parseUrdf(urdf_path);
  Kinematics k;
  k.source_ = urdf_path;
  if (!model->getLink(base)) fail(urdf_path, "no base link '" + base + "'");
  const std::vector<urdf::JointConstSharedPtr> chain = chainToFlange(*model, urdf_path, base, flange);

  int n = 0;
  for (const auto& j : chain) {
    Joint jj;
    jj.parent_T_joint = toIsometry(j->parent_to_joint_origin_transform);
    jj.axis = Eigen::Vector3d(j->axis.x, j->axis.y, j->axis.z);
    if (j->type == urdf::Joint::REVOLUTE) {
      if (n >= kDof) fail(urdf_path, "more than 7 revolute joints between base and flange");
      if (!j->limits) fail(urdf_path, "joint '" + j->name + "' has no <limit>");
      jj.q_index = n;
      k.q_min_[n] = j->limits->lower;
      k.q_max_[n] = j->limits->upper;
      k.dq_max_[n] = j->limits->velocity;
      k.tau_max_[n] = j->limits->effort;
      k.joint_names_.push_back(j->name);
      ++n;
    } else if (j->type == urdf::Joint::FIXED) {
      jj.q_index = -1;
    } else {
      fail(urdf_path, "joint '" + j->name + "' is neither revolute nor fixed");
    }
    k.joints_.push_back(jj);
    k.link_names_.push_back(j->child_link_name);
  }
  if (n != kDof) {
    std::ostringstream os;
    os << "expected 7 revolute joints between '" << base << "' and '" << flange << "', found " << n;
    fail(urdf_path, os.str());
  }

  if (!probe.empty()) k.fTu_ = probeInFlange(*model, urdf_path, flange, probe);
  return k;
}

std::vector<Eigen::Isometry3d> Kinematics::linkPoses(const Vec7& q) const {
  std::vector<Eigen::Isometry3d> out;
  out.reserve(joints_.size());
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (const Joint& j : joints_) {
    T = T * j.parent_T_joint;
    if (j.q_index >= 0) T = T * Eigen::AngleAxisd(q[j.q_index], j.axis);
    out.push_back(T);
  }
  return out;
}

Eigen::Isometry3d Kinematics::forward(const Vec7& q) const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (const Joint& j : joints_) {
    T = T * j.parent_T_joint;
    if (j.q_index >= 0) T = T * Eigen::AngleAxisd(q[j.q_index], j.axis);
  }
  return T;
}

Jac Kinematics::jacobian(const Vec7& q) const { return jacobian(q, Eigen::Isometry3d::Identity()); }

Jac Kinematics::jacobian(const Vec7& q, const Eigen::Isometry3d& fTp) const {
  Eigen::Matrix<double, 3, kDof> z, o;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (const Joint& j : joints_) {
    T = T * j.parent_T_joint;
    if (j.q_index >= 0) {
      z.col(j.q_index) = T.linear() * j.axis;
      o.col(j.q_index) = T.translation();
      T = T * Eigen::AngleAxisd(q[j.q_index], j.axis);
    }
  }
  const Eigen::Vector3d p = (T * fTp).translation();
  Jac J;
  for (int i = 0; i < kDof; ++i) {
    J.block<3, 1>(0, i) = z.col(i).cross(p - o.col(i));
    J.block<3, 1>(3, i) = z.col(i);
  }
  return J;
}

void Kinematics::forwardAndJacobian(const Vec7& q, Eigen::Isometry3d& sTf, Jac& J) const {
  Eigen::Matrix<double, 3, kDof> z, o;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (const Joint& j : joints_) {
    T = T * j.parent_T_joint;
    if (j.q_index >= 0) {
      z.col(j.q_index) = T.linear() * j.axis;
      o.col(j.q_index) = T.translation();
      T = T * Eigen::AngleAxisd(q[j.q_index], j.axis);
    }
  }
  sTf = T;
  const Eigen::Vector3d p = T.translation();
  for (int i = 0; i < kDof; ++i) {
    J.block<3, 1>(0, i) = z.col(i).cross(p - o.col(i));
    J.block<3, 1>(3, i) = z.col(i);
  }
}

Eigen::Vector3d rotationError(const Eigen::Matrix3d& R_goal, const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R_goal * R.transpose());
  return aa.angle() * aa.axis();
}

Vec6 poseError(const Eigen::Isometry3d& goal, const Eigen::Isometry3d& current) {
  Vec6 e;
  e.head<3>() = goal.translation() - current.translation();
  e.tail<3>() = rotationError(goal.linear(), current.linear());
  return e;
}

}  // namespace vhmmt::ctrl

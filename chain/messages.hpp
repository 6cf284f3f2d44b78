// Filling the link's LCM messages from simulator and robot state (shared by the runs).
#pragma once

#include <Eigen/Geometry>

#include "controllers/robot_api.hpp"
#include "sim/ultrasound.hpp"
#include "vhmmt_msgs/robot_state_t.hpp"
#include "vhmmt_msgs/us_frame_t.hpp"

namespace vhmmt::chain {

inline void putPose(const Eigen::Isometry3d& T, double* pos, double* quat_wxyz) {
  const Eigen::Quaterniond q(T.linear());
  for (int i = 0; i < 3; ++i) pos[i] = T.translation()[i];
  quat_wxyz[0] = q.w();
  quat_wxyz[1] = q.x();
  quat_wxyz[2] = q.y();
  quat_wxyz[3] = q.z();
}

inline Eigen::Isometry3d getPose(const double* pos, const double* q) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(pos[0], pos[1], pos[2]);
  return T;
}

/// ROBOT_STATE from a libfranka-shaped state sampled at utime.
inline void fillRobotState(vhmmt_msgs::robot_state_t& m, const ctrl::RobotState& st, utime_t utime, int64_t seq,
                           int64_t goals_rejected) {
  m.utime = utime;
  m.seq = seq;
  for (int i = 0; i < 7; ++i) {
    m.q[i] = st.q[i];
    m.dq[i] = st.dq[i];
    m.tau_J[i] = st.tau_J[i];
  }
  putPose(st.sTf(), m.position, m.orientation);
  for (int i = 0; i < 6; ++i) m.wrench_ext[i] = st.O_F_ext_hat_K[i];
  for (int i = 0; i < 3; ++i) m.contact_force[i] = st.O_F_ext_hat_K[i];
  m.controller_state = 4;
  m.goal_seq = -1;
  m.goals_rejected = goals_rejected;
}

/// US_FRAME from a simulated frame whose image plane is sTu (follower base frame).
inline void fillUsFrame(vhmmt_msgs::us_frame_t& m, const sim::UltrasoundFrame& f, const Eigen::Isometry3d& sTu,
                        utime_t utime, int64_t seq) {
  m.utime = utime;
  m.seq = seq;
  m.width = f.image.cols;
  m.height = f.image.rows;
  m.spacing[0] = f.pixel_spacing_lateral_m;
  m.spacing[1] = f.pixel_spacing_axial_m;
  putPose(sTu, m.sTi.position, m.sTi.orientation);
  m.contact_force = f.normal_force_n;
  m.num_pixels = m.width * m.height;
  m.pixels.assign(f.image.data, f.image.data + m.num_pixels);
}

}  // namespace vhmmt::chain

// Light test harness for the simulated sonographer until the chain lands: a kinematic plant.
// The follower reaches the commanded probe pose sTu after the one-way delay d; the live image is
// simulated (sim::UltrasoundSimulator) at the follower pose one return delay old (so it reflects
// commands 2 d old); the VH-MMT preview is simulated at the commanded pose without compression
// (like a re-sliced sweep: it never shows the probe's pressure). The device is kinematic (the
// handle is at the hand target); it renders the point-cloud fixture force of the true top
// surface (stiffness 600 N/m) on the hand. Indexing freezes the follower and re-offsets sTm on
// release (the paper's T_off update). Frames: s = world; tests may use sim/, the operator not.
#pragma once

#include <chrono>
#include <ctime>
#include <malloc.h>
#include <deque>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "chain/operator.hpp"
#include "expert/haptic_device.hpp"
#include "sim/phantom.hpp"
#include "sim/ultrasound.hpp"

#include <opencv2/core/utility.hpp>

namespace vhmmt::op::test {

inline std::string phantomPath() { return std::string(VHMMT_SOURCE_DIR) + "/models/phantom/branched_vessel.yaml"; }

struct HarnessConfig {
  expert::ConsoleMode mode = expert::ConsoleMode::kMMT;
  double delay_s = 0.0;              ///< one-way delay
  double act_period_s = 1.0 / 30.0;  ///< operator rate
  double live_period_s = 1.0 / 15.0; ///< live ultrasound stream rate
  double preview_period_s = 1.0 / 15.0;  ///< preview re-slice rate
  double duration_s = 900.0;         ///< task timeout
  double fixture_stiffness_n_per_m = 600.0;
  double max_device_force_n = 7.9;
  /// Phantom moved/rotated relative to its file pose (s = w): applied as wTp = wTp_file * offset.
  Eigen::Isometry3d phantom_offset = Eigen::Isometry3d::Identity();
  /// The point cloud the console shows is of the block at this pose if set (a stand-in operator
  /// that trusts the nominal pose instead of the 3D panel); identity offset = the real block.
  bool cloud_at_nominal_pose = false;
  Eigen::Vector3d start_in_p{-0.040, -0.030, 0.030};  ///< probe start (nominal p frame), above the gel
  /// Simulate the device (expert::HapticDevice: linkage, the hand's impedance, end stops) at 1 kHz
  /// with the fixture force; false = kinematic handle at the hand target.
  bool device_dynamics = false;
};

struct HarnessResult {
  nlohmann::json task;
  double sim_s = 0.0, wall_s = 0.0, cpu_s = 0.0;  ///< cpu: this thread's CPU time
  bool finished = false;
};

class KinematicPlant {
 public:
  explicit KinematicPlant(const HarnessConfig& cfg);
  HarnessResult run(chain::Operator& op);
  std::function<void(double)> debug_;
  /// The commanded probe in the true phantom frame (for logs).
  Eigen::Vector3d commandedInP() const { return ph_.wTp.inverse() * sTu_cmd_.translation(); }
  Eigen::Vector3d hand() const { return mTh_.translation(); }

  const sim::PhantomSpec& phantom() const { return ph_; }
  /// Renders at sTu with the contact the kinematic follower would have there.
  const cv::Mat& render(const Eigen::Isometry3d& sTu, bool compress, std::uint64_t seed);

 private:
  chain::Percept percept(double t);
  void apply(const chain::Action& a, double t);
  Eigen::Isometry3d commandedAt(double t) const;
  double penetration(const Eigen::Isometry3d& sTu) const;

  HarnessConfig cfg_;
  sim::PhantomSpec ph_;
  std::unique_ptr<sim::UltrasoundSimulator> us_;
  sim::UltrasoundFrame frame_;
  std::vector<Eigen::Vector3d> points_s_;
  Eigen::Isometry3d sTm_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d mTh_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d sTu_cmd_ = Eigen::Isometry3d::Identity();
  bool indexing_ = false;
  expert::HapticDevice device_;
  Eigen::Vector3d device_force_m_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d fixtureForce(const Eigen::Isometry3d& mTh) const;
  std::deque<std::pair<double, Eigen::Isometry3d>> history_;  ///< commanded sTu over time
  chain::ShownImage live_, preview_;
  double next_live_s_ = 0.0, next_preview_s_ = 0.0;
  std::int64_t live_seq_ = 0, preview_seq_ = 0;
};

// ---------------------------------------------------------------- implementation (inline)

inline std::vector<Eigen::Vector3d> blockCloud(const sim::PhantomSpec& ph, const Eigen::Isometry3d& wTp) {
  std::vector<Eigen::Vector3d> pts;
  const double hx = 0.5 * ph.size_m.x(), hy = 0.5 * ph.size_m.y(), h = ph.size_m.z();
  for (double x = -hx; x <= hx + 1e-9; x += 0.002)
    for (double y = -hy; y <= hy + 1e-9; y += 0.002) pts.push_back(wTp * Eigen::Vector3d(x, y, 0.0));
  for (double z = -h; z < 0; z += 0.004)  // the sides visible to the camera
    for (double x = -hx; x <= hx + 1e-9; x += 0.004) pts.push_back(wTp * Eigen::Vector3d(x, -hy, z));
  for (double x = -0.15; x <= 0.15; x += 0.005)  // the board around the block
    for (double y = -0.12; y <= 0.12; y += 0.005)
      if (std::fabs(x) > hx + 0.005 || std::fabs(y) > hy + 0.005) pts.push_back(wTp * Eigen::Vector3d(x, y, -h));
  return pts;
}

inline Eigen::Isometry3d probeDown(const Eigen::Vector3d& p, double psi) {
  Eigen::Matrix3d R;
  R.col(0) << std::cos(psi), std::sin(psi), 0;
  R.col(1) << std::sin(psi), -std::cos(psi), 0;
  R.col(2) << 0, 0, -1;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = p;
  return T;
}

inline KinematicPlant::KinematicPlant(const HarnessConfig& cfg) : cfg_(cfg) {
  cv::setNumThreads(1);  // one subject-condition per core (OpenCV's thread pool only adds overhead)
  // image-sized temporaries are reused from the heap instead of mmap/munmap (page faults) per call
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  ph_ = sim::PhantomSpec::load(phantomPath());
  const Eigen::Isometry3d wTp_nominal = ph_.wTp;
  ph_.wTp = ph_.wTp * cfg_.phantom_offset;
  us_ = std::make_unique<sim::UltrasoundSimulator>(ph_);
  points_s_ = blockCloud(ph_, cfg_.cloud_at_nominal_pose ? wTp_nominal : ph_.wTp);
  // start: above the gel, lateral axis along p y; the hand at the workspace centre
  sTu_cmd_ = wTp_nominal * probeDown(cfg_.start_in_p, M_PI / 2);
  Eigen::Isometry3d R = Eigen::Isometry3d::Identity();
  R.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();  // camera view
  sTm_ = Eigen::Translation3d(sTu_cmd_.translation()) * R;
  mTh_ = sTm_.inverse() * sTu_cmd_;
  device_.reset(mTh_);
  history_.emplace_back(-1e9, sTu_cmd_);
}

inline double KinematicPlant::penetration(const Eigen::Isometry3d& sTu) const {
  const Eigen::Vector3d p = ph_.wTp.inverse() * sTu.translation();
  if (std::fabs(p.x()) > 0.5 * ph_.size_m.x() || std::fabs(p.y()) > 0.5 * ph_.size_m.y()) return -1.0;
  return -p.z();
}

inline Eigen::Isometry3d KinematicPlant::commandedAt(double t) const {
  for (auto it = history_.rbegin(); it != history_.rend(); ++it)
    if (it->first <= t) return it->second;
  return history_.front().second;
}

inline const cv::Mat& KinematicPlant::render(const Eigen::Isometry3d& sTu, bool compress, std::uint64_t seed) {
  sim::UltrasoundInput in;
  in.wTp = ph_.wTp;
  in.wTu = sTu;
  const double pen = penetration(sTu);
  in.contact.in_contact = pen > -0.0003;
  in.contact.indentation_m = std::max(0.0, pen);
  in.contact.normal_force_n = compress ? ph_.contact.stiffness_n_per_m * std::max(0.0, pen) : 0.0;
  in.contact.lateral_coupling.resize(9);
  for (int k = 0; k < 9; ++k) {  // face columns over the block's footprint
    const Eigen::Vector3d c = ph_.wTp.inverse() * (sTu * Eigen::Vector3d(-0.02 + 0.005 * k, 0, 0));
    in.contact.lateral_coupling[size_t(k)] =
        std::fabs(c.x()) <= 0.5 * ph_.size_m.x() && std::fabs(c.y()) <= 0.5 * ph_.size_m.y() ? 1.0 : 0.0;
  }
  in.noise_seed = seed;
  us_->simulate(in, &frame_);
  return frame_.image;
}

inline chain::Percept KinematicPlant::percept(double t) {
  chain::Percept p;
  p.utime = fromSeconds(t);
  p.mode = cfg_.mode;
  p.delay_s_shown = cfg_.delay_s;
  const double d = cfg_.delay_s;
  if (t + 1e-9 >= next_live_s_) {  // a new live frame arrives (captured d ago, at a pose 2 d old)
    next_live_s_ += cfg_.live_period_s;
    live_.image = render(commandedAt(t - 2 * d), true, std::uint64_t(live_seq_)).clone();
    live_.spacing_lateral_m = frame_.pixel_spacing_lateral_m;
    live_.spacing_axial_m = frame_.pixel_spacing_axial_m;
    live_.age_s = d;
    live_.seq = ++live_seq_;
  }
  p.live_us = live_;
  if (cfg_.mode == expert::ConsoleMode::kVHMMT && t + 1e-9 >= next_preview_s_) {
    next_preview_s_ += cfg_.preview_period_s;
    Eigen::Isometry3d plane = sTu_cmd_;  // the re-sliced plane: on or below the surface
    const double pen = penetration(plane);
    if (pen > -1.0 && pen < 0) plane.translation() += (ph_.wTp.linear() * Eigen::Vector3d::UnitZ()) * pen;
    preview_.image = render(plane, false, 7).clone();
    preview_.spacing_lateral_m = frame_.pixel_spacing_lateral_m;
    preview_.spacing_axial_m = frame_.pixel_spacing_axial_m;
    preview_.seq = ++preview_seq_;
  }
  if (cfg_.mode == expert::ConsoleMode::kVHMMT) p.preview = preview_;
  p.device.utime = p.utime;
  p.device.mTh = mTh_;
  p.device.force_n = cfg_.device_dynamics ? device_force_m_ : fixtureForce(mTh_);
  p.fsm_state = indexing_ ? expert::TeleopState::Indexing : expert::TeleopState::Teleoperation;
  p.points_s = &points_s_;
  p.sTu_commanded = sTu_cmd_;
  p.sTu_measured = commandedAt(t - 2 * d);
  p.sTm = sTm_;
  p.workspace_center_m = Eigen::Vector3d::Zero();
  p.workspace_half_extent_m = Eigen::Vector3d(0.080, 0.060, 0.060);
  return p;
}

inline Eigen::Vector3d KinematicPlant::fixtureForce(const Eigen::Isometry3d& mTh) const {
  const double pen = indexing_ ? -1.0 : penetration(sTm_ * mTh);
  if (pen <= 0) return Eigen::Vector3d::Zero();
  const Eigen::Vector3d f_s =
      ph_.wTp.linear().col(2) * std::min(cfg_.max_device_force_n, cfg_.fixture_stiffness_n_per_m * pen);
  return sTm_.linear().transpose() * f_s;
}

inline void KinematicPlant::apply(const chain::Action& a, double t) {
  if (cfg_.device_dynamics) {  // 1 kHz servo ticks until the next operator call
    const int n = int(std::lround(cfg_.act_period_s / device_.config().servo_period_s));
    for (int k = 0; k < n; ++k) device_.step(a.hand, fixtureForce(device_.state().mTh));
    mTh_ = device_.state().mTh;
    device_force_m_ = device_.state().force_n;
  } else {
    Eigen::Vector3d pos = a.hand.position_m;
    const Eigen::Vector3d half(0.080, 0.060, 0.060);
    pos = pos.cwiseMax(-half).cwiseMin(half);  // end stops
    mTh_ = Eigen::Translation3d(pos) * a.hand.orientation.normalized();
  }
  const bool idx = (a.hand.buttons & expert::kButtonIndex) != 0;
  if (!idx && indexing_) sTm_ = sTu_cmd_ * mTh_.inverse();  // T_off update: no jump
  indexing_ = idx;
  if (!indexing_) sTu_cmd_ = sTm_ * mTh_;
  history_.emplace_back(t, sTu_cmd_);
  while (history_.size() > 2 && history_[1].first < t - 2 * cfg_.delay_s - 1.0) history_.pop_front();
}

inline HarnessResult KinematicPlant::run(chain::Operator& op) {
  const auto w0 = std::chrono::steady_clock::now();
  timespec c0{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
  HarnessResult r;
  double t = 0.0;
  for (; t < cfg_.duration_s; t += cfg_.act_period_s) {
    const chain::Action a = op.act(percept(t));
    if (debug_) debug_(t);
    apply(a, t);
    if (a.finished) {
      r.finished = true;
      break;
    }
  }
  r.sim_s = t;
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
  r.task = op.summary();
  timespec c1{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
  r.cpu_s = double(c1.tv_sec - c0.tv_sec) + 1e-9 * double(c1.tv_nsec - c0.tv_nsec);
  return r;
}

}  // namespace vhmmt::op::test

#include "controllers/joint_impedance.hpp"

#include <concurrentqueue/blockingconcurrentqueue.h>

#include "controllers/goal_queue.hpp"

#include <chrono>
#include <cmath>

namespace vhmmt::ctrl {

struct JointImpedanceController::Queues {
  moodycamel::BlockingConcurrentQueue<GoalIn> in;  ///< goal poses -> thread 1 (threaded mode)
  NewestQueue<JointGoal> out;                      ///< q_g -> thread 2
};

namespace {
IkConfig withMargin(IkConfig ik, double margin) {
  ik.joint_margin_rad = std::max(ik.joint_margin_rad, margin);
  return ik;
}
/// The seeded runs of `ik` only (Newton, SLSQP when Newton fails): stays on the seed's branch.
IkConfig localOnly(IkConfig ik) {
  ik.max_attempts = 1;
  ik.use_sqp = true;
  return ik;
}
}  // namespace

JointImpedanceController::JointImpedanceController(Kinematics kin, const ModelInterface& model,
                                                   JointImpedanceConfig cfg)
    : kin_(std::move(kin)),
      model_(model),
      cfg_(std::move(cfg)),
      ik_(kin_, withMargin(cfg_.ik, cfg_.safety.joint_margin_rad)),
      ik_local_(kin_, localOnly(withMargin(cfg_.ik, cfg_.safety.joint_margin_rad))),
      safety_(cfg_.safety),
      otg_(cfg_.period_s),
      otg_stop_(cfg_.period_s),
      queues_(std::make_unique<Queues>()) {
  otg_in_.limits = cfg_.otg_limits;
  otg_in_.synchronize = cfg_.otg_synchronize;
  if (cfg_.threaded) {
    running_ = true;
    thread_ = std::thread([this] { ikThread(); });
  }
}

JointImpedanceController::~JointImpedanceController() { stop(); }

void JointImpedanceController::stop() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
}

void JointImpedanceController::submitGoal(int64_t utime, const Eigen::Isometry3d& sTf_goal,
                                          int64_t tag) {
  if (cfg_.threaded) {
    queues_->in.enqueue(GoalIn{utime, sTf_goal, tag});
  } else {
    processGoal(GoalIn{utime, sTf_goal, tag});
  }
}

void JointImpedanceController::ikThread() {
  GoalIn g{0, Eigen::Isometry3d::Identity(), -1}, newer{0, Eigen::Isometry3d::Identity(), -1};
  while (running_) {
    if (!queues_->in.wait_dequeue_timed(g, std::chrono::milliseconds(5))) continue;
    // only the newest pose matters: skip the ones that queued up during the last solve
    while (queues_->in.try_dequeue(newer)) {
      ++c_received_;  // the skipped one counts as received, superseded
      g = newer;
    }
    processGoal(g);
  }
}

void JointImpedanceController::processGoal(const GoalIn& g) {
  Vec7 q_m;
  int64_t now;
  const bool valid = sharedMeasured(q_m, now);
  ++c_received_;
  if (!valid) {  // no robot state yet: nothing to seed the IK with
    ++c_stale_;
    ++c_no_state_;
    return;
  }
  if (!admitGoal(g, q_m, now)) return;
  const Vec7 seed = ikSeed(q_m);
  IkResult r;
  if (!solveGuarded(g, seed, q_m, r)) {
    if (r.success) {  // an arm-branch switch: hold instead of swinging the arm over
      JointGoal hold;
      hold.hold = true;
      emit(hold, now);
    }
    return;
  }
  acceptSolution(g, r, now);
}

bool JointImpedanceController::sharedMeasured(Vec7& q_m, int64_t& now) {
  std::lock_guard<std::mutex> lk(state_mtx_);
  q_m = shared_q_;
  now = shared_time_us_;
  return shared_valid_;
}

bool JointImpedanceController::admitGoal(const GoalIn& g, const Vec7& q_m, int64_t now) {
  // a jump is a break in the goal stream: measured from the previous accepted goal, not from
  // where the robot is (a robot held back re-approaches instead of rejecting every goal)
  const Safety::GoalVerdict v = safety_.checkGoal(g.utime, g.sTf, stream_.reference(kin_.forward(q_m)), now, nullptr);
  switch (v) {
    case Safety::GoalVerdict::kInvalid: ++c_invalid_; return false;
    case Safety::GoalVerdict::kStale: ++c_stale_; return false;
    case Safety::GoalVerdict::kJump:
      if (stream_.confirm(g.sTf)) break;  // a new continuous stream: re-approached
      ++c_jump_;
      return false;
    default: break;
  }
  if (!safety_.guardGoal(g.sTf, kin_.fTu(), nullptr)) {
    ++c_guard_;
    return false;
  }
  return true;
}

Vec7 JointImpedanceController::ikSeed(const Vec7& q_m) const {
  Vec7 seed = q_m;
  if (cfg_.seed_with_previous_solution && have_prev_solution_ &&
      (prev_solution_ - q_m).cwiseAbs().maxCoeff() <= cfg_.seed_previous_max_rad)
    seed = prev_solution_;
  return seed;
}

void JointImpedanceController::acceptSolution(const GoalIn& g, const IkResult& r, int64_t now) {
  ++c_accepted_;
  stream_.accepted(g.sTf);
  prev_solution_ = r.q;
  have_prev_solution_ = true;
  JointGoal jg;
  jg.seq = ++seq_;
  jg.tag = g.tag;
  last_accepted_tag_ = g.tag;
  jg.goal_utime = g.utime;
  jg.q = r.q;
  emit(jg, now);
}

bool JointImpedanceController::solveGuarded(const GoalIn& g, const Vec7& seed, const Vec7& q_m,
                                            IkResult& r) {
  const auto t0 = std::chrono::steady_clock::now();
  r = ik_.solve(g.sTf, seed, static_cast<uint64_t>(g.utime));
  // a solution on another arm branch: retry on the branch of the previous solution, then of q_m
  if (r.success && branchSwitch(r.q, q_m)) {
    for (const Vec7* s : {have_prev_solution_ ? static_cast<const Vec7*>(&prev_solution_) : nullptr, &q_m}) {
      if (!s) continue;
      const IkResult local = ik_local_.solve(g.sTf, *s, static_cast<uint64_t>(g.utime));
      if (local.success && !branchSwitch(local.q, q_m)) {
        r = local;
        break;
      }
    }
  }
  last_ik_ns_ = std::chrono::duration_cast<std::chrono::nanoseconds>(
                    std::chrono::steady_clock::now() - t0)
                    .count();
  if (!cfg_.threaded) tel_.last_ik = r;
  if (!r.success) {
    ++c_ik_;  // the caller keeps the last goal
    return false;
  }
  if (branchSwitch(r.q, q_m)) {
    ++c_branch_;
    return false;
  }
  return true;
}

bool JointImpedanceController::branchSwitch(const Vec7& q, const Vec7& q_m) const {
  const double lim = cfg_.safety.max_ik_step_rad;
  if (!(lim > 0)) return false;
  const double from_m = (q - q_m).cwiseAbs().maxCoeff();
  const double from_prev = have_prev_solution_ ? (q - prev_solution_).cwiseAbs().maxCoeff() : from_m;
  return std::min(from_m, from_prev) > lim;
}

void JointImpedanceController::emit(JointGoal jg, int64_t now) {
  if (cfg_.threaded) {
    jg.ready_us = now;
    queues_->out.push(jg);
  } else {
    jg.ready_us = now + cfg_.ik_latency_us;
    delay_.push_back(jg);
  }
}

void JointImpedanceController::hold() {
  if (tel_.holding) return;
  tel_.holding = true;
  q_goal_ = otg_in_.current_position;
  v_goal_.setZero();
}

OtgResult JointImpedanceController::stepOtg(const Vec7& target, const Vec7& target_v) {
  otg_in_.target_position = target;
  otg_in_.target_velocity = target_v;
  if (!(target_v.squaredNorm() > 0)) return otg_.update(otg_in_, otg_out_);
  // Arriving at a moving goal WITH its velocity needs a loop when the trajectory is already
  // (slightly) ahead of it; then stopping at the goal (target velocity 0) is faster and
  // smoother. Plan both (each planner keeps the warm start of its own problem), step the shorter.
  OtgInput stop_in = otg_in_;
  stop_in.target_velocity.setZero();
  const OtgResult res = otg_.plan(otg_in_, otg_out_);
  if (otg_stop_.plan(stop_in, otg_stop_out_) == OtgResult::kWorking &&
      (res != OtgResult::kWorking || otg_stop_out_.trajectory.duration < otg_out_.trajectory.duration)) {
    otg_in_.target_velocity.setZero();
    ++c2_.feedforward_stops;
    std::swap(otg_out_, otg_stop_out_);
    return otg_.step(otg_out_);
  }
  return res == OtgResult::kWorking ? otg_.step(otg_out_) : res;
}

void JointImpedanceController::startReapproach(const Vec7& q_new) {
  const SafetyConfig& sc = cfg_.safety;
  if (sc.reapproach_scale <= 0 || sc.reapproach_scale >= 1) return;
  // far from the goal in use (the trajectory itself may sit off it by the force back-off)
  const bool far = (q_new - q_goal_).cwiseAbs().maxCoeff() > sc.reapproach_threshold_rad;
  if (!(tel_.holding || far) || tel_.reapproach) return;
  slowDown();
}

bool JointImpedanceController::slowDown() {
  const SafetyConfig& sc = cfg_.safety;
  const JointMotionLimits slow = cfg_.otg_limits.scaled(sc.reapproach_scale, sc.reapproach_scale,
                                                        sc.reapproach_scale);
  // only from (nearly) rest: the OTG limits must contain the current state
  if ((otg_in_.current_velocity.cwiseAbs() - slow.v_max).maxCoeff() > 0 ||
      (otg_in_.current_acceleration.cwiseAbs() - slow.a_max).maxCoeff() > 0)
    return false;
  tel_.reapproach = true;
  otg_in_.limits = slow;
  ++c2_.reapproaches;
  return true;
}

void JointImpedanceController::restartAtMeasured(const RobotState& s) {
  const SafetyConfig& sc = cfg_.safety;
  if (!(sc.reapproach_tracking_rad > 0) || sc.reapproach_scale <= 0 || sc.reapproach_scale >= 1 ||
      !((otg_in_.current_position - s.q).cwiseAbs().maxCoeff() > sc.reapproach_tracking_rad))
    return;
  // the trajectory restarts where the robot is, at most at the re-approach speed
  const Vec7 v_slow = sc.reapproach_scale * cfg_.otg_limits.v_max;
  otg_in_.current_position = s.q;
  otg_in_.current_velocity =
      s.dq.allFinite() ? Vec7(s.dq.cwiseMax(-v_slow).cwiseMin(v_slow)) : Vec7(Vec7::Zero());
  otg_in_.current_acceleration.setZero();
  q_last_ = s.q;
  ++c2_.tracking_reapproaches;
  tel_.reapproach = false;
  slowDown();
}

SafetyCounters JointImpedanceController::counters() const {
  SafetyCounters c = c2_;
  c.goals_received = c_received_;
  c.goals_accepted = c_accepted_;
  c.rejected_invalid = c_invalid_;
  c.rejected_stale = c_stale_;
  c.rejected_jump = c_jump_;
  c.rejected_ik = c_ik_;
  c.rejected_no_state = c_no_state_;
  c.rejected_guard = c_guard_;
  c.rejected_ik_branch = c_branch_;
  return c;
}

void JointImpedanceController::shareMeasured(const RobotState& s) {
  std::unique_lock<std::mutex> lk(state_mtx_, std::try_to_lock);  // never block the control loop
  if (!lk.owns_lock()) return;
  shared_q_ = s.q;
  shared_time_us_ = s.time_us;
  shared_valid_ = true;
}

void JointImpedanceController::initialize(const RobotState& s) {
  initialized_ = true;
  q_last_ = s.q;
  q_goal_ = s.q;
  otg_in_.current_position = s.q;
  otg_in_.current_velocity.setZero();
  otg_in_.current_acceleration.setZero();
  otg_out_.new_position = s.q;
  otg_out_.new_velocity.setZero();
  otg_out_.new_acceleration.setZero();
  last_goal_us_ = s.time_us;
  // continue from the last command (rate limit), or from gravity compensation
  safety_.resetTorque(s.tau_J_d.allFinite() && s.tau_J_d.squaredNorm() > 0 ? s.tau_J_d : model_.gravity(s));
}

void JointImpedanceController::estimateGoalVelocity(const JointGoal& newest) {
  hist_[hist_head_] = Past{newest.goal_utime, newest.q};
  hist_head_ = (hist_head_ + 1) % int(hist_.size());
  hist_n_ = std::min(hist_n_ + 1, int(hist_.size()));
  v_goal_.setZero();
  if (!cfg_.feedforward_goal_velocity || hist_n_ < 2) {
    v_filt_.setZero();
    return;
  }
  // the oldest goal within feedforward_window_s (and not older than the timeout)
  const int64_t win = int64_t(cfg_.feedforward_window_s * 1e6);
  const Past* ref = nullptr;
  for (int k = 1; k < hist_n_; ++k) {
    const Past& p = hist_[(hist_head_ - 1 - k + 2 * int(hist_.size())) % int(hist_.size())];
    if (newest.goal_utime - p.utime > int64_t(cfg_.feedforward_timeout_s * 1e6)) break;
    ref = &p;
    if (newest.goal_utime - p.utime >= win) break;
  }
  if (!ref || newest.goal_utime <= ref->utime) return;
  const double dtg = 1e-6 * double(newest.goal_utime - ref->utime);
  const Vec7 v_raw = (newest.q - ref->q) / dtg;
  // low-pass over the goal stream: a jittery (incoherent) goal stream averages out
  const double tau = cfg_.feedforward_filter_s;
  const double step = 1e-6 * double(newest.goal_utime - prev_goal_utime_);
  const double alpha = tau > 0 ? std::min(1.0, step / (tau + step)) : 1.0;
  v_filt_ += alpha * (v_raw - v_filt_);
  v_goal_ = v_filt_;
  double scale = 1.0;
  for (int i = 0; i < kDof; ++i)
    scale = std::min(scale, 0.9 * cfg_.otg_limits.v_max[i] / std::max(std::fabs(v_goal_[i]), 1e-12));
  v_goal_ *= scale;
}

void JointImpedanceController::takeNewestGoal(int64_t now) {
  // lockstep: release the IK solutions whose simulated latency has elapsed
  while (!delay_.empty() && delay_.front().ready_us <= now) {
    queues_->out.push(delay_.front());
    delay_.pop_front();
  }
  JointGoal newest;
  if (!queues_->out.popNewest(newest)) return;
  last_goal_us_ = now;
  if (newest.hold) return hold();  // the IK switched arm branches: no goal to go to
  estimateGoalVelocity(newest);
  startReapproach(newest.q);
  goal_utime_ = newest.goal_utime;
  prev_goal_utime_ = newest.goal_utime;
  q_goal_ = newest.q;
  tel_.goal_seq = newest.seq;
  tel_.goal_tag = newest.tag;
  tel_.goal_utime = newest.goal_utime;
  tel_.holding = false;
}

void JointImpedanceController::watchdog(const RobotState& s) {
  // no goal for too long: hold compliantly where the trajectory stops
  const SafetyConfig& sc = cfg_.safety;
  const double silent_s = 1e-6 * double(s.time_us - last_goal_us_);
  if (sc.goal_timeout_s > 0 && !tel_.holding && silent_s > sc.goal_timeout_s) {
    ++c2_.watchdog_holds;
    hold();
  }
  if (silent_s > cfg_.feedforward_timeout_s) v_goal_.setZero();
  restartAtMeasured(s);  // held back or slowed down: never wind the spring up into a jump
}

Vec7 JointImpedanceController::shapeTarget(const RobotState& s, double dt, Vec7& target_v) {
  // force limit: compliant back-off of the goal along the contact force
  Vec7 target = q_goal_;
  const Eigen::Vector3d off = safety_.updateBackoff(s.O_F_ext_hat_K.head<3>(), dt, c2_);
  if (off.squaredNorm() > 0) {
    const Jac J = kin_.jacobian(s.q);
    const Eigen::Matrix<double, 3, kDof> Jp = J.topRows<3>();
    Eigen::Matrix3d A = Jp * Jp.transpose();
    A.diagonal().array() += 1e-4;
    target += Jp.transpose() * A.ldlt().solve(off);
  }
  target_v = tel_.reapproach ? Vec7::Zero() : v_goal_;
  // while the force limit pushes the goal back, stop at the goal: no feed-forward
  if (off.squaredNorm() > 1e-12) target_v.setZero();
  if (target_v.squaredNorm() > 0) {
    // extrapolate the goal over its age (IK latency + transport)
    const double age = std::min(cfg_.feedforward_max_horizon_s, std::max(0.0, 1e-6 * double(s.time_us - goal_utime_)));
    target += age * target_v;
  }
  if (safety_.clampJoints(target, kin_.qMin(), kin_.qMax())) {
    ++c2_.joint_margin_clips;
    target_v.setZero();
  }
  return target;
}

void JointImpedanceController::advanceTrajectory(const Vec7& target, const Vec7& target_v) {
  if (stepOtg(target, target_v) == OtgResult::kErrorInvalidInput) {
    // cannot happen with finite targets; stay where the trajectory is
    otg_out_.new_position = otg_in_.current_position;
    otg_out_.new_velocity.setZero();
    otg_out_.new_acceleration.setZero();
  }
  otg_out_.passToInput(otg_in_);
  if (tel_.reapproach &&
      (target - otg_out_.new_position).cwiseAbs().maxCoeff() < 0.2 * cfg_.safety.reapproach_threshold_rad) {
    tel_.reapproach = false;  // reached: full limits again
    otg_in_.limits = cfg_.otg_limits;
  }
}

Vec7 JointImpedanceController::torques(const RobotState& s, double dt, const Vec7& q_d, const Vec7& dq_d) {
  const SafetyConfig& sc = cfg_.safety;
  Vec7 kp = cfg_.k, kd = cfg_.d;
  if (tel_.holding) {
    kp *= sc.hold_stiffness_scale;
    kd *= std::sqrt(sc.hold_stiffness_scale);
  }
  Vec7 tau = kp.cwiseProduct(q_d - s.q) + kd.cwiseProduct(dq_d - s.dq);
  tau += cfg_.friction.torque(cfg_.friction.use_desired_velocity ? dq_d : s.dq);
  // the force limit where the torques are made: cap the push at the probe face
  const Eigen::Isometry3d sTu = kin_.forward(s.q) * kin_.fTu();
  if (safety_.capNeeded(sTu, s.O_F_ext_hat_K.head<3>()))
    tau = safety_.capForce(tau, kin_.jacobian(s.q, kin_.fTu()), model_.mass(s), s.dq, sTu,
                           s.O_F_ext_hat_K.head<3>(), c2_);
  tau += model_.gravity(s);
  if (cfg_.compensate_coriolis) tau += model_.coriolis(s);
  return safety_.limitTorque(tau, dt, c2_);
}

Torques JointImpedanceController::update(const RobotState& s, double period_s) {
  const double dt = period_s > 0 ? period_s : cfg_.period_s;
  shareMeasured(s);
  if (!initialized_) initialize(s);
  takeNewestGoal(s.time_us);
  watchdog(s);
  Vec7 target_v;
  const Vec7 target = shapeTarget(s, dt, target_v);
  advanceTrajectory(target, target_v);
  const Vec7& q_n = otg_out_.new_position;
  const Vec7& dq_n = otg_out_.new_velocity;
  // ---- Algorithm 1 ----
  Vec7 dq_d = dq_n + cfg_.k_e.cwiseProduct(q_n - s.q);
  if (safety_.saturateVelocity(dq_d)) ++c2_.velocity_clips;
  const Vec7 q_d = q_last_ + dt * dq_d;
  q_last_ = q_n;
  const Vec7 tau = torques(s, dt, q_d, dq_d);

  tel_.q_goal = target;
  tel_.v_goal = otg_in_.target_velocity;
  tel_.otg_duration = otg_out_.trajectory.duration;
  tel_.q_n = q_n;
  tel_.dq_n = dq_n;
  tel_.q_d = q_d;
  tel_.dq_d = dq_d;
  tel_.tau = tau;
  Torques out;
  out.tau = tau;
  out.q_d = q_d;
  out.dq_d = dq_d;
  return out;
}

}  // namespace vhmmt::ctrl

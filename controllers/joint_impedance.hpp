// The paper's Algorithm 1: motion-limited joint impedance control with drift compensation.
//
//   Thread 1 (IK): goal pose T_g (sTf) -> checks -> {q_gi} = IK(T_g) seeded at q_m ->
//                  q_g = argmin ||q - q_m|| -> push q_g to a lock-free queue (moodycamel)
//   Thread 2 (1 kHz control, update()):
//     q_g <- newest goal from the queue (else the last one)
//     (q_n, dq_n) <- jerk-limited OTG step towards q_g
//     dq_d = dq_n + K_e (q_n - q_m), saturated;  q_d = q_last + dt dq_d;  q_last = q_n
//     tau = K_p (q_d - q_m) + K_d (dq_d - dq_m) + tau_g + tau_cf
//   with tau_cf = Coriolis (from the Model) + friction estimate (imperfect sigmoid model), then
//   the safety layer (torque and torque-rate limits, force back-off, watchdog).
//
// The same code runs in two modes:
//  - threaded (real time): a std::thread runs thread 1; submitGoal() may be called from any
//    thread; IK latency is whatever the solve takes.
//  - lockstep (deterministic, default): no thread; submitGoal() solves the IK at once (seeded
//    with the q_m of the last control cycle, time t_last) and the solution enters the queue for
//    the first cycle with time >= t_last + `ik_latency_us`. Call submitGoal() and update() from the
//    same thread. Bit-reproducible.
#pragma once

#include <atomic>
#include <deque>
#include <memory>
#include <mutex>
#include <thread>

#include "controllers/friction.hpp"
#include "controllers/ik.hpp"
#include "controllers/otg.hpp"
#include "controllers/safety.hpp"

namespace vhmmt::ctrl {

struct JointImpedanceConfig {
  /// Joint stiffness K_p (Nm/rad) and damping K_d (Nm s/rad): libfranka's example gains.
  Vec7 k = (Vec7() << 600, 600, 600, 600, 250, 150, 50).finished();
  Vec7 d = (Vec7() << 50, 50, 50, 50, 30, 25, 15).finished();
  /// Drift compensation gain K_e (1/s). The paper gives no value; 10 1/s is our assumption.
  Vec7 k_e = Vec7::Constant(10.0);
  /// OTG limits: the paper uses "relatively high jerk and acceleration limits". Default: the
  /// Panda's own limits (half of them doubles the circle-tracking error, ~1.1 mm at 0.1 m/s).
  JointMotionLimits otg_limits;
  /// Track a moving goal without the lag of stopping at every goal: the goal's joint velocity
  /// v_g is estimated from the goal history (difference over >= `feedforward_window_s` of goal
  /// timestamps), the goal is extrapolated over its age (target = q_g + v_g age), and v_g is
  /// the OTG target velocity -- unless stopping at the goal is the shorter plan (when the
  /// trajectory is ahead of the goal; counted in SafetyCounters::feedforward_stops).
  /// Not in the paper's Algorithm 1 (there the OTG target velocity is 0 and the arm lags a
  /// moving goal by its stopping distance): set false for the paper's behaviour. v_g drops to 0
  /// when no goal arrived for `feedforward_timeout_s`; it is scaled into the OTG limits.
  bool feedforward_goal_velocity = true;
  double feedforward_window_s = 0.01;
  double feedforward_filter_s = 0.02;  ///< low-pass time constant of the v_g estimate (s)
  double feedforward_timeout_s = 0.05;
  double feedforward_max_horizon_s = 0.1;  ///< cap on the extrapolation over the goal age (s)
  /// IK seed (and argmin reference): the measured q_m (the paper), or the previous IK solution
  /// when it is within `seed_previous_max_rad` (inf-norm) of q_m. q_m lags the trajectory, and
  /// seeding at it lets consecutive solutions wander along the self-motion manifold (joint-space
  /// jitter of a few mrad per goal); the previous solution keeps the joint path smooth.
  bool seed_with_previous_solution = true;
  double seed_previous_max_rad = 0.3;
  bool otg_synchronize = true;  ///< time-synchronise the joints in the OTG
  bool compensate_coriolis = true;
  FrictionCompensationConfig friction;
  IkConfig ik;          ///< joint_margin_rad is raised to safety.joint_margin_rad
  SafetyConfig safety;
  bool threaded = false;        ///< true: real IK thread; false: lockstep
  int64_t ik_latency_us = 2000; ///< lockstep: simulated IK latency (us of robot time)
  double period_s = 0.001;      ///< used when the callback's period is 0 (first libfranka call)
};

/// One IK solution travelling from thread 1 to thread 2.
struct JointGoal {
  uint64_t seq = 0;         ///< 1, 2, ... in submission order of accepted goals
  int64_t tag = -1;         ///< the caller's id of the goal (e.g. goal_pose_t.seq), -1 none
  int64_t goal_utime = 0;   ///< timestamp of the goal pose (us)
  int64_t ready_us = 0;     ///< robot time at which thread 2 may use it (lockstep)
  Vec7 q = Vec7::Zero();    ///< q_g (rad)
  bool hold = false;        ///< no goal: the IK switched arm branches, hold compliantly (q unused)
};

class JointImpedanceController {
 public:
  /// `model` must outlive the controller (it is the robot's Model).
  JointImpedanceController(Kinematics kin, const ModelInterface& model,
                           JointImpedanceConfig cfg = {});
  ~JointImpedanceController();
  JointImpedanceController(const JointImpedanceController&) = delete;
  JointImpedanceController& operator=(const JointImpedanceController&) = delete;

  /// Thread 1 input: a goal flange pose sTf (base frame) stamped utime (us, robot clock).
  /// `tag` is the caller's id of the goal (e.g. goal_pose_t.seq), reported back by goalTag().
  void submitGoal(int64_t utime, const Eigen::Isometry3d& sTf_goal, int64_t tag = -1);
  /// What the robot will really do: the tag of the goal in use by the control loop (-1 none).
  /// Publish this as ROBOT_STATE.goal_seq, never the tag of a goal merely received: a goal the
  /// checks, the guards or the IK dropped is not acknowledged. Control thread.
  int64_t goalTag() const { return tel_.goal_tag; }
  /// Tag of the newest goal thread 1 accepted (checks + IK passed; it will be used). Any thread.
  int64_t lastAcceptedTag() const { return last_accepted_tag_; }
  /// Thread 2: one control cycle (the ctrl::ControlCallback body).
  Torques update(const RobotState& s, double period_s);
  /// A ControlCallback bound to this controller (for RobotInterface::control / controlOnce).
  ControlCallback callback() {
    return [this](const RobotState& s, double p) { return update(s, p); };
  }
  /// Stop the IK thread (threaded mode); also done by the destructor.
  void stop();

  /// All counters (thread-1 and thread-2), a consistent-enough snapshot.
  SafetyCounters counters() const;
  /// Goals held because their IK solution switched arm branches (counters().rejected_ik_branch).
  uint64_t branchSwitches() const { return c_branch_; }
  /// Goals the motion guard rejected (counters().rejected_guard), without building the counters.
  uint64_t guardRejections() const { return c_guard_; }

  struct Telemetry {
    Vec7 q_goal = Vec7::Zero();  ///< current OTG target q_g (+ back-off, extrapolation), rad
    Vec7 v_goal = Vec7::Zero();  ///< OTG target velocity used this cycle (rad/s)
    double otg_duration = 0;     ///< planned OTG duration this cycle (s)
    Vec7 q_n = Vec7::Zero(), dq_n = Vec7::Zero();
    Vec7 q_d = Vec7::Zero(), dq_d = Vec7::Zero();
    Vec7 tau = Vec7::Zero();
    bool holding = false;        ///< watchdog hold active
    uint64_t goal_seq = 0;       ///< seq of the goal in use (0: none yet)
    int64_t goal_tag = -1;       ///< caller's tag of the goal in use (-1: none yet)
    bool reapproach = false;     ///< approaching a far goal with limited velocity
    int64_t goal_utime = 0;
    IkResult last_ik;            ///< lockstep only (thread-1 result of the last goal)
  };
  /// Thread-2 telemetry of the last cycle (read it from the control thread).
  const Telemetry& telemetry() const { return tel_; }
  /// Wall-clock duration of the last IK solve (ns); any thread.
  int64_t lastIkNanos() const { return last_ik_ns_; }
  const JointImpedanceConfig& config() const { return cfg_; }
  const InverseKinematics& ik() const { return ik_; }

 private:
  struct GoalIn {
    int64_t utime;
    Eigen::Isometry3d sTf;
    int64_t tag;
  };
  struct Queues;  // moodycamel queues (kept out of the header)
  void processGoal(const GoalIn& g);  // thread 1 body for one goal
  // thread 1, the steps of processGoal():
  bool sharedMeasured(Vec7& q_m, int64_t& now);  // q_m and its time (us); false: no state yet
  bool admitGoal(const GoalIn& g, const Vec7& q_m, int64_t now);  // safety checks (counted)
  Vec7 ikSeed(const Vec7& q_m) const;  // q_m, or the previous solution if near it (rad)
  void acceptSolution(const GoalIn& g, const IkResult& r, int64_t now);  // count, remember, emit
  // thread 1: the IK solution for g seeded at seed; false (counted) if none or a branch switch
  bool solveGuarded(const GoalIn& g, const Vec7& seed, const Vec7& q_m, IkResult& r);
  bool branchSwitch(const Vec7& q, const Vec7& q_m) const;  // too far from prev solution and q_m
  void emit(JointGoal jg, int64_t now);  // thread 1: a joint goal (or hold) towards thread 2
  void hold();  // thread 2: hold compliantly where the trajectory stops
  void ikThread();
  void startReapproach(const Vec7& q_new);  // thread 2: limited-velocity approach of a far goal
  bool slowDown();  // thread 2: OTG limits scaled by reapproach_scale (false: moving too fast)
  void restartAtMeasured(const RobotState& s);  // thread 2: robot far from the trajectory
  /// thread 2: one OTG cycle towards (target, target_v) from otg_in_ into otg_out_.
  OtgResult stepOtg(const Vec7& target, const Vec7& target_v);
  // thread 2, the steps of update():
  void shareMeasured(const RobotState& s);         // q_m for thread 1, if its lock is free
  void initialize(const RobotState& s);            // first cycle: trajectory and goal at q_m
  void takeNewestGoal(int64_t now);                // newest IK solution (or hold) from the queue
  void estimateGoalVelocity(const JointGoal& newest);  // feed-forward v_g from the goal history
  void watchdog(const RobotState& s);              // goal timeout -> hold; tracking restart
  Vec7 shapeTarget(const RobotState& s, double dt, Vec7& target_v);  // back-off, extrapolation, clip
  void advanceTrajectory(const Vec7& target, const Vec7& target_v);  // OTG step, re-approach end
  Vec7 torques(const RobotState& s, double dt, const Vec7& q_d, const Vec7& dq_d);  // impedance + safety

  Kinematics kin_;
  const ModelInterface& model_;
  JointImpedanceConfig cfg_;
  InverseKinematics ik_;
  InverseKinematics ik_local_;  // seeded runs only (no random restarts): the arm-branch retry
  Safety safety_;
  GoalStream stream_{safety_.config()};
  Otg otg_;
  Otg otg_stop_;  // thread 2: the stop-at-the-goal candidate while the goal moves (stepOtg)
  std::unique_ptr<Queues> queues_;

  // shared measured state (q_m on both threads)
  mutable std::mutex state_mtx_;
  Vec7 shared_q_ = Vec7::Zero();
  int64_t shared_time_us_ = 0;
  bool shared_valid_ = false;

  // thread-1 counters
  std::atomic<uint64_t> c_received_{0}, c_accepted_{0}, c_invalid_{0}, c_stale_{0}, c_jump_{0},
      c_ik_{0}, c_no_state_{0}, c_guard_{0}, c_branch_{0};
  std::atomic<int64_t> last_accepted_tag_{-1};
  std::atomic<uint64_t> seq_{0};
  std::atomic<int64_t> last_ik_ns_{0};
  std::atomic<bool> running_{false};
  std::thread thread_;

  // thread-1 state: previous IK solution (the jump reference is stream_)
  Vec7 prev_solution_ = Vec7::Zero();
  bool have_prev_solution_ = false;

  // lockstep delay line (thread 1 output not yet released)
  std::deque<JointGoal> delay_;

  // thread-2 state
  bool initialized_ = false;
  OtgInput otg_in_;
  OtgOutput otg_out_, otg_stop_out_;
  Vec7 q_goal_ = Vec7::Zero(), q_last_ = Vec7::Zero();
  Vec7 v_goal_ = Vec7::Zero();  // feed-forward goal velocity (rad/s)
  int64_t goal_utime_ = 0, prev_goal_utime_ = 0;
  Vec7 v_filt_ = Vec7::Zero();
  struct Past {
    int64_t utime;
    Vec7 q;
  };
  std::array<Past, 64> hist_{};  // ring of accepted goals (thread 2)
  int hist_n_ = 0, hist_head_ = 0;
  int64_t last_goal_us_ = 0;
  SafetyCounters c2_;
  Telemetry tel_;
};

}  // namespace vhmmt::ctrl

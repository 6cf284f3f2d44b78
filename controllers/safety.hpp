// Safety layer shared by the follower controllers: goal checks, a watchdog, joint velocity
// saturation, joint-limit margins, torque and torque-rate limits, and a probe contact-force
// limit with a compliant back-off. Every rejection and clip is counted (SafetyCounters).
//
// Frames/units: base frame s, SI (m, rad, N, Nm, s); times are microseconds of robot time.
#pragma once

#include <cstdint>
#include <string>

#include "controllers/robot_api.hpp"

namespace vhmmt::ctrl {

struct SafetyConfig {
  /// Joint torque limits on the TOTAL command (gravity included), Nm. Panda: 87 (j1-4), 12 (j5-7).
  Vec7 tau_max = (Vec7() << 87, 87, 87, 87, 12, 12, 12).finished();
  double tau_rate_max = 1000.0;  ///< Nm/s (Panda 1000)
  /// Fraction of tau_max / tau_rate_max the controller itself allows (leaves the robot's own
  /// reflex limits untouched).
  double limit_fraction = 0.95;
  /// Saturation of the desired joint velocity dq_d (rad/s). Default: 80 % of the Panda limits.
  Vec7 dq_max = 0.8 * (Vec7() << 2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61).finished();
  /// Joint targets are kept this far inside the URDF limits (rad).
  double joint_margin_rad = 0.05;
  /// Probe contact-force limit (N) on |O_F_ext_hat_K force|; above it the goal is shifted along
  /// the force (away from the surface) at `backoff_rate` (m/s per N of excess), up to
  /// `backoff_max_m`; below it the shift relaxes back with time constant `backoff_release_s`.
  double force_limit_n = 30.0;
  double backoff_rate_m_per_ns = 0.01;
  double backoff_max_m = 0.10;
  double backoff_release_s = 0.5;
  /// Watchdog: goals older than this at arrival are rejected (s); <= 0 disables.
  double goal_max_age_s = 0.25;
  /// Watchdog: with no accepted goal for this long the controller holds (s); <= 0 disables.
  double goal_timeout_s = 0.5;
  /// While holding, the stiffness is multiplied by this (compliant hold).
  double hold_stiffness_scale = 0.5;
  /// Goals farther than this from the goal stream's last accepted goal (before the first one:
  /// the current flange pose) are jumps (m, rad); <= 0 disables. A jump is accepted only once
  /// stream_confirm_goals further goals have stayed continuous with it (a new stream: after an
  /// outage, or a robot held behind its goals); the controller then re-approaches with limited
  /// velocity. A lone outlier is never confirmed.
  double max_goal_jump_m = 0.15;
  double max_goal_jump_rad = 1.0;
  int stream_confirm_goals = 20;

  // ---- torque-level force cap (holds whatever the goal generator does) ----
  /// The push the commanded task torques exert at the probe face along the contact normal is
  /// capped at force_cap_fraction * force_limit_n; each newton the measured force exceeds that
  /// cap removes force_cap_gain newtons more (the cap turns into a force regulator that backs
  /// off). false: only the goal back-off above acts.
  bool force_cap = true;
  double force_cap_fraction = 0.8;
  double force_cap_gain = 2.0;
  /// |F| above this (N) defines the contact normal n = F/|F| (else the surface plane's normal
  /// within approach_zone_m above the plane, else no cap).
  double contact_detect_n = 0.3;
  /// Above the surface plane (height h > 0, no contact) the allowed push grows by
  /// approach_push_per_m * h: a funnel without a boundary the arm could bounce on.
  double approach_push_per_m = 2000.0;
  /// Inward probe speed allowed along n (m/s): in contact the smaller of approach_speed_mps and
  /// approach_speed_per_n * force_limit_n, growing by approach_speed_per_m * h above the plane.
  /// Faster inward motion is braked with contact_damping_ns_per_m (N s/m) per m/s of excess.
  double approach_speed_mps = 0.03;
  double approach_speed_per_n = 0.002;
  double approach_speed_per_m = 5.0;
  double contact_damping_ns_per_m = 1000.0;
  /// Stiffness of the surface (N/m; the follower sets the phantom's; 0: unknown). Meeting a
  /// surface of stiffness k at inward speed v adds a force peak of ~ v sqrt(k m_n), m_n the
  /// arm's effective mass along n, which no torque can cap within the impact. So the inward
  /// speed near and in contact is also limited to (1 - force_cap_fraction) force_limit_n /
  /// sqrt(k m_n): the capped push plus the impact peak stay within the limit.
  double surface_stiffness_n_per_m = 0.0;
  /// Anti-windup: while the cap pulls, the goal backs off along n at this rate per N of pull
  /// (m/s per N), so the impedance spring does not wind up behind the cap.
  double cap_windup_rate_m_per_ns = 0.002;

  // ---- motion guards: surface plane, floor, reach, base keep-out (base frame s, m) ----
  /// The surface the probe presses on (phantom top), a plane through surface_point with
  /// outward normal surface_normal; disabled unless surface_plane. Goals whose probe face is
  /// more than max_penetration_m below it are rejected; within approach_zone_m above it the
  /// inward speed is limited as in contact. chain::Follower raises max_penetration_m (here: the
  /// floor) to the depth at which the controller's spring presses force_limit_n on the surface,
  /// its stretch plus the surface's compression (pressDepthAtLimit): a compliant controller may
  /// press up to the limit, not beyond.
  bool surface_plane = false;
  Eigen::Vector3d surface_point = Eigen::Vector3d::Zero();
  Eigen::Vector3d surface_normal = Eigen::Vector3d::UnitZ();
  double max_penetration_m = 0.02;
  /// The plane may be penetrated only over its footprint: |x|, |y| of the probe face from
  /// surface_point within these half extents (m), x along surface_x_axis (the block's long
  /// axis, base frame; taken into the plane) and y = surface_normal x x, so a block turned or
  /// tilted on the board keeps its own footprint; elsewhere (beside the block, where the probe
  /// would hit its side) goals must keep the probe face above the plane.
  Eigen::Vector2d surface_half_extent = Eigen::Vector2d::Constant(1e9);
  Eigen::Vector3d surface_x_axis = Eigen::Vector3d::UnitX();
  double approach_zone_m = 0.10;
  /// Goals with the probe face below this height (the table/floor) are rejected.
  double floor_z_m = -0.05;
  /// Goals with the flange farther than reach_max_m from the shoulder point are rejected.
  Eigen::Vector3d shoulder = Eigen::Vector3d(0, 0, 0.333);
  double reach_max_m = 0.855;
  /// Base keep-out: a vertical cylinder around the base axis (radius, top height); goals with
  /// the flange or the probe face inside it are rejected (the arm would fold into itself).
  double base_keepout_radius_m = 0.15;
  double base_keepout_top_m = 0.45;

  // ---- re-approach: after a watchdog hold or a far goal, move with limited velocity ----
  /// A new goal farther than reapproach_threshold_rad (joint inf-norm) from the trajectory
  /// (or the first goal after a hold) is approached with the OTG velocity and acceleration
  /// limits scaled by reapproach_scale, until reached.
  double reapproach_threshold_rad = 0.05;
  double reapproach_scale = 0.1;
  /// Algorithm 1: a measured configuration farther than reapproach_tracking_rad (joint
  /// inf-norm) from the trajectory (the robot was held or slowed down) restarts the trajectory
  /// at the measured state and re-approaches the goal with limited velocity: the impedance
  /// spring never winds up into a jump.
  double reapproach_tracking_rad = 0.1;
  /// Cartesian impedance: the first goal after a watchdog hold (link silence) and any accepted
  /// goal farther than reapproach_distance_m / reapproach_angle_rad from the pose the impedance
  /// tracks (e.g. the first goal of the fresh controller after a reflex recovery, which starts
  /// at the measured pose) are re-approached: that pose
  /// restarts at the measured flange pose and moves to the goal along a straight line (slerp in
  /// rotation), the probe face at most at reapproach_speed_mps and reapproach_rate_radps, reaching it
  /// smoothly (smoothstep) over reapproach_ramp_s and slowing down the same way to the goal.
  double reapproach_distance_m = 0.03;
  double reapproach_angle_rad = 0.1;
  double reapproach_speed_mps = 0.05;
  double reapproach_rate_radps = 0.3;
  double reapproach_ramp_s = 0.5;
  /// The tracked pose moves at this share of those limits: the probe follows it through the
  /// compliant (underdamped, unit-mass damping law) impedance against friction, and overshoots
  /// the tracked pose's speed (by 16 % in CartesianGuard.AGoalAfterSilenceIsReapproachedAtTheLimitedSpeed).
  double reapproach_speed_share = 0.8;

  // ---- IK arm-branch guard (Algorithm 1) ----
  /// An IK solution farther than max_ik_step_rad (joint inf-norm) from the previous solution and
  /// from the measured q is an arm-branch switch (e.g. q2 1.6 -> -1.7 rad for a goal a few mm
  /// from the last one): it is not used. The IK retries locally (no random restarts) seeded at
  /// the previous solution, then at the measured q; a retry within the bound is used. Otherwise
  /// the goal is counted (SafetyCounters::rejected_ik_branch) and the robot holds compliantly
  /// until a goal with a solution within the bound arrives. <= 0 disables.
  double max_ik_step_rad = 1.0;

  // ---- reflex recovery (chain::Follower; libfranka's automaticErrorRecovery) ----
  /// After a robot reflex the follower recovers automatically, at most max_reflex_recoveries
  /// times per run (0: the first reflex ends the run): a fresh controller holds compliantly
  /// from the measured pose and ignores goals until |F| has stayed below force_limit_n for
  /// reflex_quiet_s; then it takes goals again (re-approached with limited velocity). Not quiet
  /// within reflex_recovery_timeout_s, or one reflex too many: the run ends with the cause.
  int max_reflex_recoveries = 3;
  double reflex_quiet_s = 0.5;
  double reflex_recovery_timeout_s = 5.0;
};

struct SafetyCounters {
  uint64_t goals_received = 0;
  uint64_t goals_accepted = 0;
  uint64_t rejected_invalid = 0;      ///< non-finite or non-rotation goals
  uint64_t rejected_stale = 0;        ///< older than goal_max_age_s (includes rejected_no_state)
  uint64_t rejected_no_state = 0;     ///< arrived before the first control cycle (no q_m yet)
  uint64_t rejected_jump = 0;         ///< too far from the previous accepted goal
  uint64_t rejected_ik = 0;           ///< IK found no solution (the last goal is kept)
  uint64_t watchdog_holds = 0;        ///< times the watchdog started a hold
  uint64_t velocity_clips = 0;        ///< cycles where dq_d was saturated
  uint64_t joint_margin_clips = 0;    ///< cycles where a joint target was clamped to the margin
  uint64_t torque_clips = 0;          ///< cycles where |tau| was clipped
  uint64_t torque_rate_clips = 0;     ///< cycles where the torque rate was clipped
  uint64_t force_limit_cycles = 0;    ///< cycles with |F| above the force limit
  uint64_t nonfinite_commands = 0;    ///< cycles where a non-finite torque was replaced
  uint64_t feedforward_stops = 0;     ///< Alg. 1: cycles where stopping at the goal was faster
  uint64_t rejected_guard = 0;        ///< below the surface/floor, out of reach, base keep-out
  uint64_t force_cap_cycles = 0;      ///< cycles where the torque-level force cap acted
  uint64_t approach_brake_cycles = 0; ///< cycles where the inward speed was braked
  uint64_t reapproaches = 0;          ///< goals approached with limited velocity
  uint64_t tracking_reapproaches = 0; ///< trajectory restarted at the measured (held-back) state
  uint64_t reflex_recoveries = 0;     ///< reflexes recovered from (chain::Follower)
  uint64_t goals_dropped_recovering = 0;  ///< goals ignored while recovering from a reflex
  uint64_t rejected_ik_branch = 0;    ///< IK solution switched arm branches (robot held)
  std::string summary() const;
  /// Goals the controller did not use: invalid, stale, jump, motion guard, IK failure, IK
  /// branch switch. Not counted: goals that arrived before the first control cycle
  /// (rejected_no_state, the chain's own start-up) and goals dropped while recovering from a reflex.
  uint64_t goalsRejected() const {
    return rejected_invalid + (rejected_stale - rejected_no_state) + rejected_jump + rejected_guard + rejected_ik +
           rejected_ik_branch;
  }
  /// Adds every counter of `o` (the counters of a controller that was replaced).
  SafetyCounters& operator+=(const SafetyCounters& o);
};

/// The goal depth below the surface plane (m) at which a controller of normal stiffness
/// k_controller_n_per_m (N/m; +inf: stiff, it holds its goal exactly) presses force_n on a
/// surface of stiffness k_surface_n_per_m (N/m; <= 0: unknown, no compression counted): the
/// spring's stretch force_n / k_controller plus the surface's compression force_n / k_surface.
/// k_controller <= 0 never reaches force_n: +inf.
double pressDepthAtLimit(double force_n, double k_controller_n_per_m, double k_surface_n_per_m);

/// The coordinates (m) of d, an offset from a surface's centre (base frame), along the
/// footprint's axes: x_axis taken into the plane of `normal`, and normal x x_axis. A level block
/// that is not turned (normal s z, x_axis s x): d's x and y.
Eigen::Vector2d footprintCoordinates(const Eigen::Vector3d& d, const Eigen::Vector3d& normal,
                                     const Eigen::Vector3d& x_axis);

/// The penetration below the surface plane the motion guard allows for a probe face at p_u
/// (base frame): max_penetration_m over the footprint (surface_half_extent), 0 beside it.
double allowedPenetration(const SafetyConfig& c, const Eigen::Vector3d& p_u);

/// How far a probe-face goal at p_u (base frame) may still move inward along the surface normal
/// before the surface guard rejects it (m): its height above the plane plus
/// allowedPenetration (< 0: rejected already; +inf without a surface plane).
double guardRoom(const SafetyConfig& c, const Eigen::Vector3d& p_u);

/// True if pose a is farther than max_m (m) or max_rad (rad) from b (a bound <= 0 is off); the
/// distances go to dp, dr when given.
bool isJump(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double max_m, double max_rad, double* dp,
            double* dr);

/// The continuity of a goal stream (one per controller): jumps are measured from the last
/// accepted goal, and a jump starts a candidate stream that is accepted after
/// SafetyConfig::stream_confirm_goals continuous goals. Not thread-safe.
class GoalStream {
 public:
  explicit GoalStream(const SafetyConfig& cfg)
      : max_m_(cfg.max_goal_jump_m), max_rad_(cfg.max_goal_jump_rad), confirm_n_(cfg.stream_confirm_goals) {}
  /// The pose jumps are measured from: the last accepted goal, else sTf_now.
  const Eigen::Isometry3d& reference(const Eigen::Isometry3d& sTf_now) const {
    return have_ref_ ? ref_ : sTf_now;
  }
  /// A goal that checkGoal() called a jump from reference(): true once it confirms a candidate
  /// stream (the caller then treats it as accepted).
  bool confirm(const Eigen::Isometry3d& sTf_goal);
  /// The goal was accepted: it becomes the reference.
  void accepted(const Eigen::Isometry3d& sTf_goal);

 private:
  double max_m_, max_rad_;
  int confirm_n_;
  bool have_ref_ = false;
  Eigen::Isometry3d ref_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d candidate_ = Eigen::Isometry3d::Identity();
  int candidate_n_ = 0;
};

/// Stateless checks and stateful limiters. Not thread-safe (one per control loop), except
/// checkGoal, which is const.
class Safety {
 public:
  explicit Safety(SafetyConfig cfg = {}) : cfg_(std::move(cfg)) {}

  enum class GoalVerdict { kAccept, kInvalid, kStale, kJump, kGuard };
  /// Check a goal sTf_goal stamped goal_utime against the robot time now_us and the jump
  /// reference sTf_ref (the previous accepted goal, else the flange pose). Does not count (the
  /// caller counts via count()).
  GoalVerdict checkGoal(int64_t goal_utime, const Eigen::Isometry3d& sTf_goal,
                        const Eigen::Isometry3d& sTf_ref, int64_t now_us, std::string* why) const;
  void count(GoalVerdict v, SafetyCounters& c) const;
  /// Motion guards on a goal flange pose sTf_goal whose probe face is sTf_goal * fTu: surface
  /// plane penetration, floor, reach, base keep-out. Returns true if the goal passes.
  bool guardGoal(const Eigen::Isometry3d& sTf_goal, const Eigen::Isometry3d& fTu,
                 std::string* why) const;

  /// True if capForce may act at this probe pose and force (the caller then computes M).
  bool capNeeded(const Eigen::Isometry3d& sTu, const Eigen::Vector3d& force) const;
  /// Inward probe speed allowed along n in contact (m/s); Linv_p: the translational block of
  /// J M^-1 J^T at the probe face.
  double inwardSpeedLimit(const Eigen::Vector3d& n, const Eigen::Matrix3d& Linv_p) const;
  /// Torque-level contact-force cap. tau_task: the task torques (impedance part, without
  /// gravity and Coriolis), Nm; J_u: 6x7 Jacobian of the probe face (base frame); M: joint
  /// mass matrix; dq: joint velocities; sTu: probe face pose; force: the measured force on the
  /// probe (N, base frame, applied by the environment). The push is the dynamically consistent
  /// force the torques exert at u, F = Lambda J M^-1 tau. Returns the corrected task torques.
  /// The pull it added is remembered: the next updateBackoff() shifts the goal back along n by
  /// it too (anti-windup: the impedance spring does not wind up behind the cap).
  Vec7 capForce(const Vec7& tau_task, const Jac& J_u, const Mat7& M, const Vec7& dq,
                const Eigen::Isometry3d& sTu, const Eigen::Vector3d& force, SafetyCounters& c);

  /// Clamp joint targets into [q_min + margin, q_max - margin]. Returns true if clipped.
  bool clampJoints(Vec7& q, const Vec7& q_min, const Vec7& q_max) const;
  /// Saturate |dq_i| <= dq_max_i. Returns true if clipped.
  bool saturateVelocity(Vec7& dq) const;
  /// Limit |tau| and |tau - tau_last| / dt; replaces non-finite entries by tau_last.
  /// Updates the counters and remembers the result as the next tau_last.
  Vec7 limitTorque(const Vec7& tau, double dt, SafetyCounters& c);
  void resetTorque(const Vec7& tau_last) {
    tau_last_ = tau_last;
    have_last_ = true;
  }

  /// Update the compliant back-off from the force on the probe (N, base frame, as applied by
  /// the environment). Returns the translation (m, base frame) to add to the goal.
  Eigen::Vector3d updateBackoff(const Eigen::Vector3d& force, double dt, SafetyCounters& c);
  const Eigen::Vector3d& backoff() const { return backoff_; }

  const SafetyConfig& config() const { return cfg_; }

 private:
  SafetyConfig cfg_;
  Vec7 tau_last_ = Vec7::Zero();
  bool have_last_ = false;
  Eigen::Vector3d backoff_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d cap_pull_ = Eigen::Vector3d::Zero();  // last cap/brake force added (N, base)
};

}  // namespace vhmmt::ctrl

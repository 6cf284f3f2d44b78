// Jerk-limited online trajectory generation (OTG) for the 7 joints, Ruckig-shaped API.
//
// From any current state (position, velocity, acceleration) to a target position with a target
// velocity (acceleration 0 at the target) under per-joint velocity, acceleration and jerk limits.
// Every joint follows a profile of at most 7 constant-jerk segments: a velocity change to a peak
// velocity vp (ending with acceleration 0), an optional cruise at vp, and a velocity change to
// the target velocity. Each joint's time-optimal profile (within this family, which contains the
// classic time-optimal double-S profiles) is found by a root search on vp; then the joints are
// TIME-SYNCHRONISED: every joint is re-planned to arrive at the same time as the slowest one
// (lower peak velocity plus a cruise). When that is impossible for a joint (rare: e.g. a joint
// that must brake through its target anyway), that joint keeps its time-optimal profile and
// OtgOutput::synchronized is false.
//
// Designed to be called every cycle (1 ms) with a possibly moving target, from the previous
// output state: the state is then continuous (position and velocity exactly, acceleration with
// steps of at most j_max * dt), and limits hold as long as the current state is within them.
//
// Units: rad, rad/s, rad/s^2, rad/s^3, s.
#pragma once

#include <array>
#include <limits>

#include "controllers/robot_api.hpp"

namespace vhmmt::ctrl {

/// Panda joint limits (docs/facts.md, vendor data).
struct JointMotionLimits {
  Vec7 v_max = (Vec7() << 2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61).finished();   ///< rad/s
  Vec7 a_max = (Vec7() << 15, 7.5, 10, 12.5, 15, 20, 20).finished();                   ///< rad/s^2
  Vec7 j_max = (Vec7() << 7500, 3750, 5000, 6250, 7500, 10000, 10000).finished();      ///< rad/s^3
  /// Same limits scaled by factors (e.g. 0.5, 0.5, 0.5 for a gentler follower).
  JointMotionLimits scaled(double fv, double fa, double fj) const {
    JointMotionLimits l = *this;
    l.v_max *= fv;
    l.a_max *= fa;
    l.j_max *= fj;
    return l;
  }
};

struct OtgInput {
  Vec7 current_position = Vec7::Zero();
  Vec7 current_velocity = Vec7::Zero();
  Vec7 current_acceleration = Vec7::Zero();
  Vec7 target_position = Vec7::Zero();
  Vec7 target_velocity = Vec7::Zero();  ///< |target_velocity| <= v_max; target accel is 0
  JointMotionLimits limits;
  bool synchronize = true;  ///< time-synchronise the joints (else each is time-optimal)
};

enum class OtgResult {
  kWorking = 0,             ///< trajectory computed, target not yet reached
  kFinished = 1,            ///< the new state is the target state
  kErrorInvalidInput = -1,  ///< non-finite values, non-positive limits or |v_target| > v_max
};
const char* toString(OtgResult r);

/// One joint's profile: up to 7 constant-jerk segments from (p0, v0, a0).
struct JointProfile {
  struct Segment {
    double jerk = 0;      ///< rad/s^3
    double duration = 0;  ///< s
  };
  std::array<Segment, 7> seg{};
  int n = 0;
  double p0 = 0, v0 = 0, a0 = 0;
  double duration = 0;  ///< total (s)
  double vf = 0;        ///< velocity after the end (continues at vf)
  double pf = 0;        ///< target position
  /// State at time t >= 0 from the start; beyond the end: p = pf + vf (t - duration).
  void at(double t, double& p, double& v, double& a) const;
};

struct OtgTrajectory {
  std::array<JointProfile, kDof> joints;
  double duration = 0;  ///< of the slowest joint (s)
  void at(double t, Vec7& p, Vec7& v, Vec7& a) const;
};

struct OtgOutput {
  Vec7 new_position = Vec7::Zero();
  Vec7 new_velocity = Vec7::Zero();
  Vec7 new_acceleration = Vec7::Zero();
  OtgTrajectory trajectory;  ///< the plan from the input state (t = 0)
  bool synchronized = true;  ///< all joints arrive together
  int root_iterations = 0;   ///< profile evaluations spent in root searches (all joints)
  /// Ruckig's pattern: the new state becomes the next cycle's current state.
  void passToInput(OtgInput& in) const {
    in.current_position = new_position;
    in.current_velocity = new_velocity;
    in.current_acceleration = new_acceleration;
  }
};

/// Not thread-safe: an instance keeps the previous cycle's peak velocities as hints for the
/// root searches (a warm start: same result to ~1e-11 rad, deterministic for the same sequence
/// of calls). Use one instance per control loop.
class Otg {
 public:
  explicit Otg(double cycle_s = 0.001) : dt_(cycle_s) { reset(); }
  /// Plan from the input state and step the output one cycle ahead.
  OtgResult update(const OtgInput& in, OtgOutput& out);
  /// Plan only (no stepping); returns kErrorInvalidInput or kWorking.
  OtgResult plan(const OtgInput& in, OtgOutput& out);
  /// Step a planned output one cycle along its trajectory (update() = plan() + step()): for a
  /// caller that planned several candidates and keeps one. kFinished if the plan ends within
  /// the cycle, else kWorking.
  OtgResult step(OtgOutput& out) const;
  /// Forget the warm-start hints.
  void reset() {
    hint_opt_.fill(std::numeric_limits<double>::quiet_NaN());
    hint_sync_.fill(std::numeric_limits<double>::quiet_NaN());
  }
  double cycle() const { return dt_; }

 private:
  double dt_;
  std::array<double, kDof> hint_opt_, hint_sync_;
};

}  // namespace vhmmt::ctrl

// Inverse kinematics of the Panda flange: several solvers, the solution closest to the seed.
//
// As the paper (after trac_ik, Beeson & Ames 2015): a damped Newton-Raphson (damped least
// squares, Levenberg-Marquardt step) with random restarts inside the joint limits, and a
// sequential quadratic programme (NLopt SLSQP) on the squared pose error with the joint limits
// as bounds. Solutions are collected and the one minimising ||q - q_seed||^2 is returned (the
// paper's argmin over {q_gi} with q_seed = q_m).
//
// Deterministic: the random restarts use an own generator seeded per call from
// IkConfig::seed and the caller's call_seed, and the work is bounded by iteration budgets.
// A wall-clock cap (IkConfig::time_budget_s) exists for the threaded real-time mode only; it is
// off by default because it makes the result depend on the machine's speed.
#pragma once

#include <cstdint>
#include <string>

#include "controllers/kinematics.hpp"

namespace vhmmt::ctrl {

enum class IkSolverKind { kNone, kNewton, kSqp };
const char* toString(IkSolverKind k);

enum class IkStatus {
  kSolved,       ///< q reaches the goal within tolerance
  kInvalidGoal,  ///< goal is non-finite or its rotation is not orthonormal
  kNotFound,     ///< budget exhausted (unreachable, or outside the joint limits)
};
const char* toString(IkStatus s);

struct IkConfig {
  double tolerance_pos_m = 1e-5;     ///< position error norm at a solution (m)
  double tolerance_rot_rad = 1e-5;   ///< orientation error angle at a solution (rad)
  /// kSpeed: return the first solution. kDistance: collect the solutions found from the seed
  /// (Newton; SLSQP too when it failed or `sqp_always_from_seed`) and, when restarts were needed,
  /// of `extra_restarts` further restarts after the first hit; return the one closest to the seed.
  enum class Mode { kSpeed, kDistance };
  Mode mode = Mode::kDistance;
  int max_attempts = 400;            ///< Newton attempts: the seed, then random restarts
  int newton_max_iterations = 40;    ///< per Newton attempt
  double newton_damping = 1e-4;      ///< initial LM damping lambda^2 (m^2)
  bool use_sqp = true;               ///< run SLSQP from the seed and on every `sqp_every`-th restart
  int sqp_every = 8;
  int sqp_max_evaluations = 150;     ///< objective evaluations per SLSQP run
  /// kDistance: run SLSQP from the seed even when Newton converged from it (costs ~50 us; both
  /// converge to the same local solution in nearly all teleoperation cases).
  bool sqp_always_from_seed = false;
  int extra_restarts = 0;            ///< kDistance: restarts after the first restart solution
  double joint_margin_rad = 0.0;     ///< solutions stay this far inside the URDF limits (rad)
  double time_budget_s = 0.0;        ///< wall-clock cap per solve (s); 0 = none (deterministic)
  uint64_t seed = 0x5EEDu;           ///< base seed of the restart generator
};

struct IkResult {
  bool success = false;
  IkStatus status = IkStatus::kNotFound;
  Vec7 q = Vec7::Zero();        ///< solution (rad); on failure the best iterate found
  double pos_error_m = 0.0;     ///< |p_goal - p(q)| (m)
  double rot_error_rad = 0.0;   ///< angle of R_goal R(q)^T (rad)
  IkSolverKind solver = IkSolverKind::kNone;  ///< solver that produced q
  int iterations = 0;           ///< Newton iterations + SLSQP evaluations, all attempts
  int attempts = 0;             ///< solver runs (seeded runs and restarts)
  int solutions = 0;            ///< solutions collected before the argmin
  std::string message;          ///< why it failed, with the offending values
};

class InverseKinematics {
 public:
  explicit InverseKinematics(Kinematics kin, IkConfig cfg = {});

  /// Solve sTf(q) = sTf_goal for the flange pose sTf_goal (base frame). q_seed is the current
  /// (measured) configuration; call_seed (e.g. the goal's timestamp) makes every call's restart
  /// sequence distinct but reproducible. Thread-safe for concurrent const calls.
  IkResult solve(const Eigen::Isometry3d& sTf_goal, const Vec7& q_seed,
                 uint64_t call_seed = 0) const;

  const Kinematics& kinematics() const { return kin_; }
  const IkConfig& config() const { return cfg_; }
  const Vec7& lower() const { return lo_; }
  const Vec7& upper() const { return hi_; }

 private:
  friend struct SqpProblem;
  /// One damped Newton run from q (in/out). Returns true on convergence.
  bool newton(const Eigen::Isometry3d& goal, Vec7& q, int& iters, double& ep, double& er) const;
  bool sqp(const Eigen::Isometry3d& goal, Vec7& q, int& evals, double& ep, double& er) const;
  Vec7 usableSeed(const Vec7& q_seed_in) const;  // clamped into the limits; NaN joints at mid-range
  bool within(double ep, double er) const {
    return ep <= cfg_.tolerance_pos_m && er <= cfg_.tolerance_rot_rad;
  }

  Kinematics kin_;
  IkConfig cfg_;
  Vec7 lo_, hi_;
};

}  // namespace vhmmt::ctrl

#include "controllers/ik.hpp"

#include <nlopt.h>

#include <chrono>
#include <cmath>
#include <sstream>

#include "controllers/rng.hpp"

namespace vhmmt::ctrl {

const char* toString(IkSolverKind k) {
  switch (k) {
    case IkSolverKind::kNewton: return "newton";
    case IkSolverKind::kSqp: return "sqp";
    default: return "none";
  }
}

const char* toString(IkStatus s) {
  switch (s) {
    case IkStatus::kSolved: return "solved";
    case IkStatus::kInvalidGoal: return "invalid_goal";
    default: return "not_found";
  }
}

namespace {
using Mat6 = Eigen::Matrix<double, 6, 6>;

void errorNorms(const Vec6& e, double& ep, double& er) {
  ep = e.head<3>().norm();
  er = e.tail<3>().norm();
}
}  // namespace

InverseKinematics::InverseKinematics(Kinematics kin, IkConfig cfg)
    : kin_(std::move(kin)), cfg_(cfg) {
  lo_ = kin_.qMin().array() + cfg_.joint_margin_rad;
  hi_ = kin_.qMax().array() - cfg_.joint_margin_rad;
  for (int i = 0; i < kDof; ++i) {
    if (!(lo_[i] < hi_[i])) {
      std::ostringstream os;
      os << "IkConfig.joint_margin_rad = " << cfg_.joint_margin_rad << " leaves no range for joint "
         << i + 1 << " [" << kin_.qMin()[i] << ", " << kin_.qMax()[i] << "]";
      throw std::invalid_argument(os.str());
    }
  }
}

bool InverseKinematics::newton(const Eigen::Isometry3d& goal, Vec7& q, int& iters, double& ep,
                               double& er) const {
  Eigen::Isometry3d T;
  Jac J;
  kin_.forwardAndJacobian(q, T, J);
  Vec6 e = poseError(goal, T);
  double cost = e.squaredNorm();
  double lambda = cfg_.newton_damping;
  errorNorms(e, ep, er);
  for (int k = 0; k < cfg_.newton_max_iterations; ++k) {
    if (within(ep, er)) return true;
    ++iters;
    Mat6 A = J * J.transpose();
    A.diagonal().array() += lambda;
    Vec7 dq = J.transpose() * A.ldlt().solve(e);
    const double step = dq.cwiseAbs().maxCoeff();
    if (!(step < 1e6)) break;  // NaN or blow-up
    if (step > 0.6) dq *= 0.6 / step;
    Vec7 qn = (q + dq).cwiseMax(lo_).cwiseMin(hi_);
    Eigen::Isometry3d Tn;
    Jac Jn;
    kin_.forwardAndJacobian(qn, Tn, Jn);
    const Vec6 en = poseError(goal, Tn);
    const double cn = en.squaredNorm();
    if (cn < cost) {
      q = qn;
      J = Jn;
      e = en;
      cost = cn;
      errorNorms(e, ep, er);
      lambda = std::max(lambda * 0.2, 1e-12);
    } else {
      lambda *= 8.0;
      if (lambda > 10.0) break;  // stuck (joint limit or local minimum): restart
    }
  }
  return within(ep, er);
}

struct SqpProblem {
  const InverseKinematics* ik = nullptr;
  const Eigen::Isometry3d* goal = nullptr;
  nlopt_opt opt = nullptr;
  int evals = 0;
  bool done = false;
  double best_cost = std::numeric_limits<double>::infinity();
  Vec7 best_q;
  double ep = 0, er = 0;

  static double objective(unsigned n, const double* x, double* grad, void* data) {
    auto* p = static_cast<SqpProblem*>(data);
    ++p->evals;
    Eigen::Map<const Vec7> q(x);
    Eigen::Isometry3d T;
    Jac J;
    p->ik->kin_.forwardAndJacobian(q, T, J);
    const Vec6 e = poseError(*p->goal, T);
    const double f = 0.5 * e.squaredNorm();
    if (grad) {
      // d(0.5|e|^2)/dq with de/dq ~= -J (exact for the position part, first order for the
      // rotation vector near the goal)
      Eigen::Map<Vec7> g(grad);
      g = -J.transpose() * e;
    }
    if (f < p->best_cost) {
      p->best_cost = f;
      p->best_q = q;
      errorNorms(e, p->ep, p->er);
      if (p->ik->within(p->ep, p->er)) {
        p->done = true;
        nlopt_force_stop(p->opt);
      }
    }
    return f;
  }
};

bool InverseKinematics::sqp(const Eigen::Isometry3d& goal, Vec7& q, int& evals, double& ep,
                            double& er) const {
  nlopt_opt opt = nlopt_create(NLOPT_LD_SLSQP, kDof);
  if (!opt) return false;
  SqpProblem p;
  p.ik = this;
  p.goal = &goal;
  p.opt = opt;
  p.best_q = q;
  nlopt_set_lower_bounds(opt, lo_.data());
  nlopt_set_upper_bounds(opt, hi_.data());
  nlopt_set_min_objective(opt, &SqpProblem::objective, &p);
  nlopt_set_maxeval(opt, cfg_.sqp_max_evaluations);
  nlopt_set_xtol_abs1(opt, 1e-14);
  nlopt_set_ftol_abs(opt, 1e-20);
  double x[kDof];
  for (int i = 0; i < kDof; ++i) x[i] = std::min(std::max(q[i], lo_[i]), hi_[i]);
  double f = 0;
  nlopt_optimize(opt, x, &f);
  nlopt_destroy(opt);
  evals += p.evals;
  q = p.best_q;
  ep = p.ep;
  er = p.er;
  return p.done;
}

namespace {

// what makes a goal unusable (empty: a finite rigid transform)
std::string goalDefect(const Eigen::Isometry3d& goal) {
  const Eigen::Matrix4d& M = goal.matrix();
  const Eigen::Matrix3d R = goal.linear();
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (M.allFinite() && orth <= 1e-6 && R.determinant() >= 0) return {};
  std::ostringstream os;
  os << "invalid goal: finite=" << M.allFinite() << " |R^T R - I|max=" << orth << " det(R)=" << R.determinant()
     << " p=(" << goal.translation().transpose() << ")";
  return os.str();
}

/// The runs of one solve: the solution closest to the seed goes into r, the best failure is kept.
struct Candidates {
  IkResult& r;
  const Vec7& q_seed;
  double best_d = std::numeric_limits<double>::infinity();
  double best_fail = std::numeric_limits<double>::infinity();
  Vec7 fail_q;
  double fail_ep = 0, fail_er = 0;

  Candidates(IkResult& result, const Vec7& seed) : r(result), q_seed(seed), fail_q(seed) {}

  void consider(bool ok, const Vec7& q, double ep, double er, IkSolverKind kind) {
    ++r.attempts;
    if (ok) {
      ++r.solutions;
      const double d = (q - q_seed).squaredNorm();
      if (d < best_d) {
        best_d = d;
        r.q = q;
        r.pos_error_m = ep;
        r.rot_error_rad = er;
        r.solver = kind;
      }
    } else if (ep + er < best_fail) {
      best_fail = ep + er;
      fail_q = q;
      fail_ep = ep;
      fail_er = er;
    }
  }
};

}  // namespace

Vec7 InverseKinematics::usableSeed(const Vec7& q_seed_in) const {
  Vec7 q = q_seed_in;
  for (int i = 0; i < kDof; ++i)
    q[i] = std::isfinite(q[i]) ? std::min(std::max(q[i], lo_[i]), hi_[i]) : 0.5 * (lo_[i] + hi_[i]);
  return q;
}

IkResult InverseKinematics::solve(const Eigen::Isometry3d& goal, const Vec7& q_seed_in,
                                  uint64_t call_seed) const {
  IkResult r;
  const auto t0 = std::chrono::steady_clock::now();
  r.message = goalDefect(goal);
  if (!r.message.empty()) {
    r.status = IkStatus::kInvalidGoal;
    r.q = q_seed_in;
    return r;
  }
  const Vec7 q_seed = usableSeed(q_seed_in);
  uint64_t mix = cfg_.seed ^ (call_seed * 0xD1B54A32D192ED03ull);
  Rng rng(splitmix64(mix));
  Candidates c(r, q_seed);
  auto out_of_time = [&]() {
    if (cfg_.time_budget_s <= 0) return false;
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > cfg_.time_budget_s;
  };
  double ep, er;
  // ---- seeded runs ----
  Vec7 q = q_seed;
  const bool ok = newton(goal, q, r.iterations, ep, er);
  c.consider(ok, q, ep, er, IkSolverKind::kNewton);
  const bool distance = cfg_.mode == IkConfig::Mode::kDistance;
  if (cfg_.use_sqp && (r.solutions == 0 || (distance && cfg_.sqp_always_from_seed)) && !out_of_time()) {
    q = q_seed;
    const bool ok_sqp = sqp(goal, q, r.iterations, ep, er);
    c.consider(ok_sqp, q, ep, er, IkSolverKind::kSqp);
  }
  // ---- random restarts, when the seeded runs found nothing ----
  const bool seeded_failed = r.solutions == 0;
  for (int a = 1, extra = -1; seeded_failed && a < cfg_.max_attempts && !out_of_time(); ++a) {
    for (int i = 0; i < kDof; ++i) q[i] = rng.uniform(lo_[i], hi_[i]);
    const bool use_sqp = cfg_.use_sqp && cfg_.sqp_every > 0 && a % cfg_.sqp_every == 0;
    const bool ok_a = use_sqp ? sqp(goal, q, r.iterations, ep, er) : newton(goal, q, r.iterations, ep, er);
    c.consider(ok_a, q, ep, er, use_sqp ? IkSolverKind::kSqp : IkSolverKind::kNewton);
    // the first solution ends the search, or extra_restarts more in the distance mode
    if (r.solutions > 0 && (!distance || ++extra >= cfg_.extra_restarts)) break;
  }
  if (r.solutions > 0) {
    r.success = true;
    r.status = IkStatus::kSolved;
    return r;
  }
  r.q = c.fail_q;
  r.pos_error_m = c.fail_ep;
  r.rot_error_rad = c.fail_er;
  std::ostringstream os;
  os << "no solution within tolerance (" << cfg_.tolerance_pos_m << " m, " << cfg_.tolerance_rot_rad << " rad) after "
     << r.attempts << " attempts; best error " << c.fail_ep << " m, " << c.fail_er << " rad; goal p=("
     << goal.translation().transpose() << ")";
  r.message = os.str();
  return r;
}

}  // namespace vhmmt::ctrl

#include "controllers/otg.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace vhmmt::ctrl {

const char* toString(OtgResult r) {
  switch (r) {
    case OtgResult::kWorking: return "working";
    case OtgResult::kFinished: return "finished";
    default: return "error_invalid_input";
  }
}

namespace {

using Segment = JointProfile::Segment;

/// Integrate one constant-jerk segment.
inline void integrate(double j, double t, double& p, double& v, double& a) {
  p += t * (v + t * (0.5 * a + t * j / 6.0));
  v += t * (a + 0.5 * t * j);
  a += t * j;
}

/// Time-optimal velocity change from (v0, a0) to (v1, a = 0) under |a| <= A, |jerk| <= J:
/// up to 3 segments (ramp the acceleration to a peak, hold, ramp it to 0).
struct VelChange {
  Segment s[3];
  int n = 0;
  double t = 0;   ///< duration
  double dp = 0;  ///< displacement
};

inline void velChange(double v0, double a0, double v1, double A, double J, VelChange& out) {
  out.n = 0;
  out.t = 0;
  const double vr = v0 + a0 * std::fabs(a0) / (2 * J);  // velocity when a0 is ramped to 0
  const double dv = v1 - vr;
  if (dv == 0) {
    if (a0 != 0) out.s[out.n++] = {a0 > 0 ? -J : J, std::fabs(a0) / J};
  } else {
    const double sg = dv > 0 ? 1.0 : -1.0;
    const double a = sg * a0, D = sg * (v1 - v0);
    double ap = std::sqrt(std::max(0.0, (2 * J * D + a * a) * 0.5));
    double th = 0;
    if (ap > A) {
      ap = A;
      const double g1 = (a + ap) * std::fabs(ap - a) / (2 * J);
      th = std::max(0.0, (D - g1 - ap * ap / (2 * J)) / ap);
    }
    if (ap != a) out.s[out.n++] = {sg * (ap > a ? J : -J), std::fabs(ap - a) / J};
    if (th > 0) out.s[out.n++] = {0.0, th};
    if (ap > 0) out.s[out.n++] = {-sg * J, ap / J};
  }
  double p = 0, v = v0, acc = a0;
  for (int i = 0; i < out.n; ++i) {
    integrate(out.s[i].jerk, out.s[i].duration, p, v, acc);
    out.t += out.s[i].duration;
  }
  out.dp = p;
}

struct Joint1D {
  double p0, v0, a0, pf, vf, V, A, J;
  int evals = 0;
  /// Profile through peak velocity vp (no cruise): displacement and duration.
  void eval(double vp, VelChange& acc, VelChange& dec) {
    ++evals;
    velChange(v0, a0, vp, A, J, acc);
    velChange(vp, 0.0, vf, A, J, dec);
  }
  double D(double vp, double* t = nullptr) {
    VelChange acc, dec;
    eval(vp, acc, dec);
    if (t) *t = acc.t + dec.t;
    return acc.dp + dec.dp;
  }
};

/// Anderson-Bjoerck (modified regula falsi) on a bracket where f(lo) and f(hi) differ in sign.
template <class F>
double findRoot(F&& f, double lo, double flo, double hi, double fhi, double ftol) {
  if (std::fabs(flo) <= ftol) return lo;
  if (std::fabs(fhi) <= ftol) return hi;
  int side = 0;
  double c = lo;
  for (int k = 0; k < 100; ++k) {
    c = (lo * fhi - hi * flo) / (fhi - flo);
    if (!(c > std::min(lo, hi) && c < std::max(lo, hi))) c = 0.5 * (lo + hi);
    const double fc = f(c);
    if (std::fabs(fc) <= ftol || std::fabs(hi - lo) <= 1e-15 * (1 + std::fabs(c))) return c;
    if ((fc > 0) == (fhi > 0)) {
      if (side == -1) {
        const double m = 1 - fc / fhi;
        flo *= m > 0 ? m : 0.5;
      }
      hi = c;
      fhi = fc;
      side = -1;
    } else {
      if (side == +1) {
        const double m = 1 - fc / flo;
        fhi *= m > 0 ? m : 0.5;
      }
      lo = c;
      flo = fc;
      side = +1;
    }
  }
  return c;
}

/// Root search from a hint h (the previous cycle's solution) towards `end`, given f(h) = fh:
/// steps growing from 1e-3 of |end - h| find a sign change, then the bracket is solved. The value
/// at `end` is computed only if the steps reach it. Returns false if f has no sign change
/// between h and end (then `root` = end and `fend` = f(end)).
template <class F>
bool searchFrom(F&& f, double h, double fh, double end, double ftol, double& root, double& fend) {
  double step = 1e-3 * (end - h);
  double x = h, fx = fh;
  for (int k = 0; k < 8; ++k) {
    const double y = h + step;
    if ((y - end) * (end - h) >= 0) break;  // reached the end
    const double fy = f(y);
    if (std::fabs(fy) <= ftol) {
      root = y;
      return true;
    }
    if ((fy > 0) != (fx > 0)) {
      root = findRoot(f, x, fx, y, fy, ftol);
      return true;
    }
    x = y;
    fx = fy;
    step *= 4;
  }
  fend = f(end);
  if (std::fabs(fend) <= ftol) {
    root = end;
    return true;
  }
  if ((fend > 0) == (fx > 0)) {
    root = end;
    return false;
  }
  root = findRoot(f, x, fx, end, fend, ftol);
  return true;
}

constexpr double kPosTol = 1e-11;  // rad: displacement residual of a profile

void build(Joint1D& j, double vp, double tc, JointProfile& prof) {
  VelChange acc, dec;
  j.eval(vp, acc, dec);
  prof.n = 0;
  for (int i = 0; i < acc.n; ++i) prof.seg[prof.n++] = acc.s[i];
  if (tc > 0) prof.seg[prof.n++] = {0.0, tc};
  for (int i = 0; i < dec.n; ++i) prof.seg[prof.n++] = dec.s[i];
  prof.p0 = j.p0;
  prof.v0 = j.v0;
  prof.a0 = j.a0;
  prof.pf = j.pf;
  prof.vf = j.vf;
  prof.duration = acc.t + std::max(tc, 0.0) + dec.t;
}

/// Time-optimal profile when the target velocity is not zero. Then D(vp) is not monotone (a
/// lower peak can cover more distance by taking longer), so there can be several roots: scan
/// vp over breakpoints where the two velocity changes switch monotonicity (v_r/3, v_r, vf/3,
/// vf, 0) plus midpoints, solve every bracketed root and keep the fastest profile.
double timeOptimalScan(Joint1D& j, double& vp, double& tc) {
  const double d = j.pf - j.p0;
  const double vr = j.v0 + j.a0 * std::fabs(j.a0) / (2 * j.J);
  double x[16];
  int n = 0;
  auto add = [&](double v) {
    if (v > -j.V && v < j.V) x[n++] = v;
  };
  x[n++] = -j.V;
  add(vr);
  add(vr / 3);
  add(j.vf);
  add(j.vf / 3);
  add(0.0);
  x[n++] = j.V;
  std::sort(x, x + n);
  // midpoints
  const int n0 = n;
  for (int i = 0; i + 1 < n0; ++i)
    if (x[i + 1] - x[i] > 1e-9) x[n++] = 0.5 * (x[i] + x[i + 1]);
  std::sort(x, x + n);
  double fx[16], tx[16];
  for (int i = 0; i < n; ++i) fx[i] = j.D(x[i], &tx[i]) - d;
  double best_t = std::numeric_limits<double>::infinity();
  tc = 0;
  // cruise at +-V
  if (fx[n - 1] <= 0) {
    best_t = tx[n - 1] + (-fx[n - 1]) / j.V;
    vp = j.V;
    tc = -fx[n - 1] / j.V;
  }
  if (fx[0] >= 0) {
    const double t = tx[0] + fx[0] / j.V;
    if (t < best_t) {
      best_t = t;
      vp = -j.V;
      tc = fx[0] / j.V;
    }
  }
  auto f = [&](double v) { return j.D(v) - d; };
  for (int i = 0; i + 1 < n; ++i) {
    if ((fx[i] > 0) == (fx[i + 1] > 0) && std::fabs(fx[i]) > kPosTol) continue;
    const double r = findRoot(f, x[i], fx[i], x[i + 1], fx[i + 1], kPosTol);
    double t;
    j.D(r, &t);
    if (t < best_t) {
      best_t = t;
      vp = r;
      tc = 0;
    }
  }
  return best_t;
}

/// Time-optimal peak velocity and cruise time. Returns the duration.
double timeOptimal(Joint1D& j, double& vp, double& tc, double hint) {
  const double d = j.pf - j.p0;
  tc = 0;
  if (std::fabs(d) <= kPosTol && j.v0 == j.vf && j.a0 == 0) {
    vp = j.vf;
    return 0;
  }
  auto f = [&](double x) { return j.D(x) - d; };
  double t;
  if (j.vf != 0) return timeOptimalScan(j, vp, tc);
  if (hint > -j.V && hint < j.V) {
    // warm start: D is increasing in vp, so the root is above the hint if D(hint) < d
    const double fh = f(hint);
    if (std::fabs(fh) <= kPosTol) {
      vp = hint;
    } else {
      const double end = fh < 0 ? j.V : -j.V;
      double fend = 0;
      if (!searchFrom(f, hint, fh, end, kPosTol, vp, fend)) {
        // no root inside: cruise at +-V
        const double Dend = j.D(end, &t);
        vp = end;
        tc = (d - Dend) / end;
        return t + tc;
      }
    }
    j.D(vp, &t);
    return t;
  }
  double tp, tm;
  const double Dp = j.D(j.V, &tp);
  if (d >= Dp) {
    vp = j.V;
    tc = (d - Dp) / j.V;
    return tp + tc;
  }
  const double Dm = j.D(-j.V, &tm);
  if (d <= Dm) {
    vp = -j.V;
    tc = (d - Dm) / -j.V;
    return tm + tc;
  }
  vp = findRoot(f, -j.V, Dm - d, j.V, Dp - d, kPosTol);
  j.D(vp, &t);
  return t;
}

/// Re-plan joint j to take exactly T (> its optimum) with a lower peak velocity and a cruise.
/// Returns false if not possible (then vp/tc are left unchanged).
bool stretch(Joint1D& j, double T, double& vp, double& tc, double hint) {
  const double d = j.pf - j.p0;
  auto f = [&](double x) {
    double t;
    const double D = j.D(x, &t);
    return D + x * std::max(0.0, T - t) - d;
  };
  double x;
  const double lo = std::min(0.0, vp), hi = std::max(0.0, vp);
  if (hint > lo && hint < hi) {
    const double fh = f(hint);
    double fend = 0;
    bool ok = std::fabs(fh) <= kPosTol;
    x = hint;
    if (!ok) {
      // f is increasing in x (more displacement for a higher peak velocity)
      const double end = fh < 0 ? hi : lo;
      ok = searchFrom(f, hint, fh, end, kPosTol, x, fend);
    }
    if (!ok) return false;
  } else {
    const double f0 = f(0.0), fo = f(vp);
    if ((f0 > kPosTol && fo > kPosTol) || (f0 < -kPosTol && fo < -kPosTol)) return false;
    x = findRoot(f, 0.0, f0, vp, fo, kPosTol);
  }
  double t;
  j.D(x, &t);
  if (t > T + 1e-9) return false;
  vp = x;
  tc = std::max(0.0, T - t);
  return true;
}

bool validInput(const OtgInput& in) {
  const auto& L = in.limits;
  if (!in.current_position.allFinite() || !in.current_velocity.allFinite() ||
      !in.current_acceleration.allFinite() || !in.target_position.allFinite() ||
      !in.target_velocity.allFinite())
    return false;
  for (int i = 0; i < kDof; ++i) {
    if (!(L.v_max[i] > 0 && L.a_max[i] > 0 && L.j_max[i] > 0)) return false;
    if (!(std::isfinite(L.v_max[i]) && std::isfinite(L.a_max[i]) && std::isfinite(L.j_max[i])))
      return false;
    if (std::fabs(in.target_velocity[i]) > L.v_max[i]) return false;
  }
  return true;
}

}  // namespace

void JointProfile::at(double t, double& p, double& v, double& a) const {
  if (t >= duration) {
    p = pf + vf * (t - duration);
    v = vf;
    a = 0;
    return;
  }
  p = p0;
  v = v0;
  a = a0;
  for (int i = 0; i < n && t > 0; ++i) {
    const double dt = std::min(t, seg[i].duration);
    integrate(seg[i].jerk, dt, p, v, a);
    t -= dt;
  }
}

void OtgTrajectory::at(double t, Vec7& p, Vec7& v, Vec7& a) const {
  for (int i = 0; i < kDof; ++i) joints[i].at(t, p[i], v[i], a[i]);
}

OtgResult Otg::plan(const OtgInput& in, OtgOutput& out) {
  if (!validInput(in)) return OtgResult::kErrorInvalidInput;
  Joint1D j[kDof];
  double vp[kDof], tc[kDof], T[kDof];
  double Tmax = 0;
  out.root_iterations = 0;
  for (int i = 0; i < kDof; ++i) {
    j[i] = Joint1D{in.current_position[i], in.current_velocity[i], in.current_acceleration[i],
                   in.target_position[i],  in.target_velocity[i],  in.limits.v_max[i],
                   in.limits.a_max[i],     in.limits.j_max[i]};
    T[i] = timeOptimal(j[i], vp[i], tc[i], hint_opt_[i]);
    hint_opt_[i] = vp[i];
    Tmax = std::max(Tmax, T[i]);
  }
  out.synchronized = true;
  if (in.synchronize) {
    for (int i = 0; i < kDof; ++i) {
      if (T[i] >= Tmax - 1e-9) continue;
      if (!stretch(j[i], Tmax, vp[i], tc[i], hint_sync_[i])) out.synchronized = false;
      hint_sync_[i] = vp[i];
    }
  } else {
    out.synchronized = false;
  }
  out.trajectory.duration = 0;
  for (int i = 0; i < kDof; ++i) {
    build(j[i], vp[i], tc[i], out.trajectory.joints[i]);
    out.trajectory.duration = std::max(out.trajectory.duration, out.trajectory.joints[i].duration);
    out.root_iterations += j[i].evals;
  }
  return OtgResult::kWorking;
}

OtgResult Otg::update(const OtgInput& in, OtgOutput& out) {
  const OtgResult r = plan(in, out);
  return r == OtgResult::kWorking ? step(out) : r;
}

OtgResult Otg::step(OtgOutput& out) const {
  out.trajectory.at(dt_, out.new_position, out.new_velocity, out.new_acceleration);
  return out.trajectory.duration <= dt_ ? OtgResult::kFinished : OtgResult::kWorking;
}

}  // namespace vhmmt::ctrl

#include "operator/reaching.hpp"

#include <cmath>
#include <random>
#include <stdexcept>

#include "operator/motor.hpp"

namespace vhmmt::op {

ReachTrial simulateReach(const SubjectParams& s, double D, double W, double lag, std::uint64_t seed) {
  MotorSystem motor(s, seed);
  std::mt19937_64 rng(seed ^ 0x7EA7ull);
  std::normal_distribution<double> n01(0.0, 1.0);
  motor.reset(Eigen::Vector3d::Zero(), 0.0, 0.0);
  ReachTrial r;
  double t = 0.0;
  for (int k = 0; k < 50; ++k) {
    const double pos = motor.q(t).x();
    const double T = motor.moveBy(Eigen::Vector3d(D - pos, 0, 0), W, t);
    ++r.submovements;
    const double t_end = t + T;
    const double end = pos + (motor.q(t_end + 1e-9).x() - pos);
    motor.update(t_end + 1e-9, 0.0, true);
    const double seen = t_end + lag;  // the display shows the end point
    const double judged = end - D + s.perception_noise_m * n01(rng);
    if (std::fabs(judged) <= 0.5 * W) {
      r.movement_time_s = seen;
      r.error = std::fabs(end - D) > 0.5 * W;
      return r;
    }
    t = seen + s.reaction_time_s;  // the correction starts after a visual reaction time
  }
  r.movement_time_s = t;
  r.error = true;
  return r;
}

LineFit fitLine(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.size() != y.size() || x.size() < 2) throw std::invalid_argument("fitLine: need >= 2 points");
  const double n = double(x.size());
  double sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    sx += x[i], sy += y[i], sxx += x[i] * x[i], sxy += x[i] * y[i], syy += y[i] * y[i];
  }
  const double vx = sxx - sx * sx / n, vy = syy - sy * sy / n, cxy = sxy - sx * sy / n;
  if (vx <= 0) throw std::invalid_argument("fitLine: x has no spread");
  LineFit f;
  f.slope = cxy / vx;
  f.intercept = (sy - f.slope * sx) / n;
  f.r2 = vy > 0 ? cxy * cxy / (vx * vy) : 1.0;
  return f;
}

}  // namespace vhmmt::op

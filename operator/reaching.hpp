// Fitts'-law reaching with the operator's motor and perception model: a 1-D aimed movement of
// amplitude D to a target of width W on a display that lags the hand by lag_s. The primary
// submovement has a Fitts duration; when it ends, the subject sees the result lag_s later (plus the
// visual reaction time) and corrects if the perceived end point is outside the target. Movement
// time = from movement onset until the display shows the hand inside the target (the click).
// The reaching benchmark fits MT = a + b ID per lag (MacKenzie & Ware 1993's design).
#pragma once

#include <cstdint>
#include <vector>

#include "operator/subject.hpp"

namespace vhmmt::op {

struct ReachTrial {
  double movement_time_s = 0.0;
  int submovements = 0;
  bool error = false;  ///< accepted while actually outside the target
};

ReachTrial simulateReach(const SubjectParams& s, double distance_m, double width_m, double lag_s,
                         std::uint64_t seed);

struct LineFit {
  double intercept = 0.0, slope = 0.0, r2 = 0.0;
};
/// Least-squares y = intercept + slope x. Needs >= 2 distinct x.
LineFit fitLine(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace vhmmt::op

#include "operator/task.hpp"

#include <algorithm>
#include <cmath>

namespace vhmmt::op {

const char* stepName(TaskStep s) {
  switch (s) {
    case TaskStep::kLongLarge: return "longitudinal_large";
    case TaskStep::kSweepLarge: return "sweep_large";
    case TaskStep::kCentreBif: return "centre_bifurcation";
    case TaskStep::kSweepBranch: return "sweep_branch";
    case TaskStep::kLongBranch: return "longitudinal_branch";
    case TaskStep::kDone: return "done";
  }
  return "?";
}

bool isFinding(TaskStep s) {
  return s == TaskStep::kLongLarge || s == TaskStep::kCentreBif || s == TaskStep::kLongBranch;
}

TaskRecorder::TaskRecorder(const PhantomLayout& layout, const TaskConfig& cfg)
    : layout_(layout), cfg_(cfg) {
  r_large_ = layout_.vessel(cfg_.large_vessel).radius_m;
  const VesselLayout& b = layout_.vessel(cfg_.branch_vessel);
  r_branch_ = b.radius_m;
  bif_x_ = b.centerline.front().x();
}

void TaskRecorder::start(double t) {
  step_ = TaskStep::kLongLarge;
  steps_[0].start_s = t;
}

bool TaskRecorder::longitudinalOk(const ImageObservation& o, double r) const {
  return o.longitudinal && 2 * o.lumen[0].half_height_m >= cfg_.band_min_thickness * 2 * r;
}

const Lumen* TaskRecorder::sweptLumen(const ImageObservation& o, TaskStep s) const {
  if (o.n_lumens == 0 || o.longitudinal) return nullptr;
  const bool merged = o.n_lumens == 1 && o.bifurcation;
  if (s == TaskStep::kSweepBranch || s == TaskStep::kLongBranch) {
    if (merged) return nullptr;
    if (o.n_lumens == 2)
      return o.lumen[1].ellipse.semi_major_m < o.lumen[0].ellipse.semi_major_m ? &o.lumen[1] : &o.lumen[0];
    return o.lumen[0].ellipse.semi_major_m < 0.5 * (r_large_ + r_branch_) ? &o.lumen[0] : nullptr;
  }
  if (merged) return nullptr;
  return &o.lumen[0];
}

bool TaskRecorder::predicate(const ImageObservation& o, const ProbeInP& m) const {
  if (!o.coupled) return false;
  const double half_w = 0.5 * o.width_m;
  switch (step_) {
    case TaskStep::kLongLarge:
      return longitudinalOk(o, r_large_) && m.x + half_w <= layout_.view_switch_x_m;
    case TaskStep::kSweepLarge: return sweep_start_seen_ && o.bifurcation;
    case TaskStep::kCentreBif: {
      if (!o.bifurcation) return false;
      if (o.n_lumens == 2 && lumenGap(o) > cfg_.bif_max_gap_m) return false;
      const double c = o.n_lumens == 2 ? 0.5 * (o.lumen[0].lateral_m + o.lumen[1].lateral_m)
                                       : o.lumen[0].lateral_m;
      return std::fabs(c) <= cfg_.guide_half_spacing_m;
    }
    case TaskStep::kSweepBranch:
      return m.x >= layout_.sweep_min_x_m[1] && sweptLumen(o, step_) != nullptr;
    case TaskStep::kLongBranch:
      return longitudinalOk(o, r_branch_) && std::fabs(m.x - cfg_.branch_view_x_m) <= 0.01 &&
             m.x - half_w >= bif_x_;
    case TaskStep::kDone: return false;
  }
  return false;
}

bool TaskRecorder::onLive(const ImageObservation& o, const ProbeInP& m, bool sweeping, double t) {
  if (finished()) return false;
  if (step_ == TaskStep::kSweepLarge && m.x <= layout_.sweep_min_x_m[0] + 1e-3) sweep_start_seen_ = true;
  if (sweeping && (step_ == TaskStep::kSweepLarge || step_ == TaskStep::kSweepBranch)) {
    if (const Lumen* l = sweptLumen(o, step_))
      sweep_[step_ == TaskStep::kSweepBranch].push_back(
          {l->ellipse.lateral_offset_px, l->lateral_m, l->ellipse.eccentricity});
  }
  if (!predicate(o, m)) {
    since_ = -1;
    return false;
  }
  if (since_ < 0) since_ = t;
  if (t - since_ + 1e-9 < cfg_.hold_s) return false;
  advance(t);
  return true;
}

void TaskRecorder::advance(double t) {
  StepRecord& r = steps_[int(step_)];
  r.end_s = t;
  r.success = true;
  since_ = -1;
  step_ = TaskStep(int(step_) + 1);
  if (step_ == TaskStep::kDone) {
    completed_ = true;
    return;
  }
  steps_[int(step_)].start_s = t;
}

bool TaskRecorder::checkTimeout(double t) {
  if (finished() || t - stepStart() < cfg_.step_timeout_s) return false;
  giveUp(t, std::string("timeout in ") + stepName(step_));
  return true;
}

void TaskRecorder::giveUp(double t, const std::string& why) {
  if (finished()) return;
  steps_[int(step_)].end_s = t;
  failure_ = why;
  step_ = TaskStep::kDone;
}

}  // namespace vhmmt::op

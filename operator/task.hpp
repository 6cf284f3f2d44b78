// The paper's five-step scanning task (Sec. II-C) as a state machine whose success predicates are
// evaluated on the live image (and the probe drawn in the delayed 3D view), never on truth:
//   1 longitudinal_large  (finding)  a band of the large vessel across the live image, the image
//                                    wholly left of the view-switch landmark;
//   2 sweep_large         (sweeping) transverse, started at or left of the board line
//                                    sweep_min_x_m[0], until the bifurcation is in the live image;
//   3 centre_bifurcation  (finding)  the bifurcation (merged lumen, or two lumens at most
//                                    bif_max_gap_m apart) centred between the guide lines;
//   4 sweep_branch        (sweeping) transverse along the branch until the probe is at or right of
//                                    the board line sweep_min_x_m[1] with the branch in view;
//   5 longitudinal_branch (finding)  a band of the branch across the live image, the image wholly
//                                    right of the bifurcation (the default phantom's branch exists
//                                    only right of it; docs/operator.md).
// Each predicate must hold on consecutive live frames for hold_s. Per-step timeouts end the task.
// Metrics (Tables I, III, IV) come from the live frames recorded during the sweeps.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "operator/layout.hpp"
#include "operator/perception.hpp"

namespace vhmmt::op {

enum class TaskStep { kLongLarge = 0, kSweepLarge, kCentreBif, kSweepBranch, kLongBranch, kDone };
const char* stepName(TaskStep s);
bool isFinding(TaskStep s);

struct TaskConfig {
  double step_timeout_s = 240.0;      ///< a step not done in this time fails the task
  double hold_s = 0.5;                ///< a predicate must hold this long on the live image
  double guide_half_spacing_m = 0.005;  ///< the red guides (expert::ConsoleConfig default)
  double view_margin_m = 0.003;       ///< longitudinal views this far inside the landmark
  double band_min_thickness = 0.5;    ///< band thickness >= this x the vessel's diameter
  double bif_max_gap_m = 0.003;       ///< two lumens at most this far apart count as the bifurcation
  double branch_view_x_m = 0.035;     ///< step 5: centre of the longitudinal branch view (p x)
  std::string large_vessel = "large";
  std::string branch_vessel = "branch";
};

/// Probe as drawn on the console, in the estimated phantom frame: (x, y, psi).
struct ProbeInP {
  double x = 0, y = 0, psi = 0;
};

class TaskRecorder {
 public:
  TaskRecorder(const PhantomLayout& layout, const TaskConfig& cfg);

  void start(double t_s);
  /// One new live frame (exact reading) with the probe as drawn in the delayed 3D view and
  /// whether the operator is sweeping. Returns true if the step advanced.
  bool onLive(const ImageObservation& o, const ProbeInP& measured, bool sweeping, double t_s);
  /// Fails the task if the current step ran out of time. Returns true if it did.
  bool checkTimeout(double t_s);
  void giveUp(double t_s, const std::string& why);

  TaskStep step() const { return step_; }
  bool finished() const { return step_ == TaskStep::kDone; }
  bool completed() const { return completed_; }
  double stepStart() const { return steps_[size_t(std::min(int(step_), 4))].start_s; }

  /// The lumen of the vessel being swept in a live/preview reading (nullptr if not identified).
  const Lumen* sweptLumen(const ImageObservation& o, TaskStep s) const;
  bool predicate(const ImageObservation& o, const ProbeInP& m) const;

  // workload proxies
  void addWaiting(double dt) { waiting_s_ += dt; }
  void addPath(double d) { path_m_ += d; }
  void addCorrection() { ++corrections_; }
  void addIndexing() { ++indexing_; }
  void setSubmovements(int n) { submovements_ = n; }

  nlohmann::json summary() const;
  double radius(bool branch) const { return branch ? r_branch_ : r_large_; }

 private:
  struct StepRecord {
    double start_s = -1, end_s = -1;
    bool success = false;
  };
  struct SweepSample {
    double lateral_px, lateral_m, ecc;
  };
  void advance(double t_s);
  bool longitudinalOk(const ImageObservation& o, double radius) const;

  PhantomLayout layout_;
  TaskConfig cfg_;
  double r_large_ = 0, r_branch_ = 0, bif_x_ = 0;
  TaskStep step_ = TaskStep::kLongLarge;
  StepRecord steps_[5];
  double since_ = -1;  ///< time the current predicate became true (-1 = false)
  bool sweep_start_seen_ = false;
  bool completed_ = false;
  std::string failure_;
  std::vector<SweepSample> sweep_[2];  ///< large, branch
  double waiting_s_ = 0, path_m_ = 0;
  int corrections_ = 0, indexing_ = 0, submovements_ = 0;
};

}  // namespace vhmmt::op

// The scripted operator: today's waypoint script behind the Operator port. During alignment it
// holds the stylus at the workspace centre, turned like the probe it sees on the console; in
// teleoperation it follows probe waypoints given in the phantom frame p, through the
// visual-motor mapping sTm it has learned (waypoints at or below the surface aim press_depth
// deeper, so the fixture is pressed). It is a script, not a model of a person: it is told where
// the phantom is (sTp_script) and never looks at the images.
#pragma once

#include <vector>

#include "chain/operator.hpp"
#include "chain/spec.hpp"

namespace vhmmt::chain {

class ScriptedOperator : public Operator {
 public:
  /// The hand's move from where it holds the stylus at the end of alignment to the first
  /// waypoint: a smoothstep at these mean speeds (a person repositions a stylus at ~0.1-0.2 m/s;
  /// the move took the device's own slew before, ~10 cm in 60 ms). The script's clock starts
  /// when the hand arrives, so every waypoint keeps its spacing.
  static constexpr double kLeadInSpeedMps = 0.15;
  static constexpr double kLeadInRateRadps = 1.0;

  ScriptedOperator(std::vector<Waypoint> waypoints, const Eigen::Isometry3d& sTp_script, double align_time_s,
                   double press_depth_m);
  Action act(const Percept& p) override;
  bool looksAtPreview() const override { return false; }  ///< a script never looks at images

 private:
  /// The stylus target of the script at script time t (s), through the mapping sTm.
  Eigen::Isometry3d scriptHand(const Eigen::Isometry3d& sTm, double t) const;
  /// The hand target at time t since teleoperation began: lead-in, then the script.
  Eigen::Isometry3d handAt(const Percept& p, double t);

  std::vector<Waypoint> wps_;
  Eigen::Isometry3d sTp_;
  double align_s_, press_m_;
  utime_t start_ = -1;
  Eigen::Isometry3d lead_from_ = Eigen::Isometry3d::Identity();  ///< stylus at teleop start (m)
  double lead_s_ = -1.0;  ///< lead-in duration; < 0 until teleoperation begins
};

/// The paper's alignment phase as the person at the console performs it, for any operator: while
/// the FSM is idle or aligning, the stylus is held at the workspace centre and turned like the
/// probe shown on the console (the expert is asked to do this at the start); from then on the
/// inner operator's hand. The inner operator sees every percept.
class AligningOperator : public Operator {
 public:
  explicit AligningOperator(OperatorPtr inner) : inner_(std::move(inner)) {}
  Action act(const Percept& p) override;
  nlohmann::json summary() const override { return inner_->summary(); }
  std::string trace() const override { return inner_->trace(); }
  bool looksAtPreview() const override { return inner_->looksAtPreview(); }

 private:
  OperatorPtr inner_;
};

/// The alignment hand target: workspace centre, oriented like the probe on the screen.
expert::HandTarget alignmentHand(const Percept& p);

}  // namespace vhmmt::chain

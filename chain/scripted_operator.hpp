// The scripted operator: today's waypoint script behind the Operator port. During alignment it
// holds the stylus at the workspace centre, turned like the probe it sees on the console; in
// teleoperation it follows probe waypoints given in the phantom frame p, through the
// visual-motor mapping sTm it has learned (waypoints at or below the surface aim press_depth
// deeper, so the fixture is pressed). Where the stylus would leave the device's workspace it
// indexes (the paper's clutch) instead of pressing the handle into the end stop. It is a
// script, not a model of a person: it is told where the phantom is (sTp_script) and never looks
// at the images.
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
  /// Indexing: a stylus target beyond this fraction of the workspace half extents (any axis) is
  /// not handed to the device (whose end stop would hold the handle off the scripted path: the
  /// path then bent along the device's axes, into the gel of a tilted phantom). The script holds
  /// the index button, moves the stylus (at kLeadInSpeedMps, orientation kept) so that the target
  /// comes to the workspace centre as far as the workspace allows, waits for the handle to settle
  /// within kIndexSettleM (at most kIndexSettleTimeoutS), releases, and goes on. Its clock stops
  /// while it indexes: the follower is held, and the probe resumes where it stopped.
  static constexpr double kIndexAtFraction = 0.9;
  static constexpr double kIndexSettleM = 0.001;
  static constexpr double kIndexSettleTimeoutS = 1.0;
  /// A smaller move makes no room (the stylus is at the workspace's edge already): no indexing.
  static constexpr double kMinIndexMoveM = 0.005;

  ScriptedOperator(std::vector<Waypoint> waypoints, const Eigen::Isometry3d& sTp_script, double align_time_s,
                   double press_depth_m);
  Action act(const Percept& p) override;
  bool looksAtPreview() const override { return false; }  ///< a script never looks at images

 private:
  /// An indexing move in progress.
  struct Clutch {
    int stage = 0;                ///< 0 none, 1 button held and the stylus moving, 2 released
    double t0_s = 0.0;            ///< station time (since the first percept) the button went down
    double move_s = 0.0;          ///< duration of the stylus move
    Eigen::Vector3d from_m = Eigen::Vector3d::Zero(), to_m = Eigen::Vector3d::Zero();
    Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  };

  /// The probe pose (s) of the script at script time t.
  Eigen::Isometry3d scriptProbe(double t) const;
  /// The probe pose (s) wanted at time t since teleoperation began: lead-in, then the script.
  Eigen::Isometry3d probeAt(const Percept& p, double t);
  /// Starts indexing if the stylus target mTh lies outside the workspace (and a move makes room).
  bool startClutch(const Percept& p, const Eigen::Isometry3d& mTh, double now_s);
  /// The hand while indexing; false until the released clutch has been taken by the station.
  bool clutchStep(const Percept& p, double now_s, Action& a);

  std::vector<Waypoint> wps_;
  Eigen::Isometry3d sTp_;
  double align_s_, press_m_;
  utime_t start_ = -1;
  Eigen::Isometry3d lead_from_ = Eigen::Isometry3d::Identity();  ///< probe the stylus commanded at teleop start (s)
  double lead_s_ = -1.0;  ///< lead-in duration; < 0 until teleoperation begins
  double paused_s_ = 0.0; ///< time spent indexing (the script's clock stood still)
  double teleop_start_s_ = -1.0;  ///< when teleoperation began (since the first percept); < 0 before
  Clutch clutch_;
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

// The simulated sonographer (issue 10): an Operator that perceives only the console (chain::Percept)
// and acts only through the haptic device, performing the paper's five-step scanning task.
//
//  Perception  observeImage() on the preview (VH-MMT) and the delayed live image; exact readings
//              enter a queue and become usable after the subject's visual reaction time, with
//              perception noise added when used. Gross positioning: sTp from the 3D panel's point
//              cloud (estimatePhantomPose) and the phantom's published layout.
//  Motor       MotorSystem: Fitts/minimum-jerk submovements with signal-dependent noise, tremor,
//              pressing from the felt device force, indexing near the workspace edge.
//  Strategy    closed loop on the preview where it is shown; move-and-wait (Ferrell) on the live
//              image otherwise (the next correction waits until a live frame captured at least
//              wait_factor x the shown delay after the move ended is seen); search patterns when
//              the vessel is lost.
//  Task        TaskRecorder: the five steps with success predicates on the live image, timeouts,
//              per-step times, the paper's metrics and workload proxies (task_schema.md).
#pragma once

#include <cstdint>
#include <deque>
#include <random>
#include <string>

#include "chain/operator.hpp"
#include "operator/layout.hpp"
#include "operator/motor.hpp"
#include "operator/perception.hpp"
#include "operator/subject.hpp"
#include "operator/task.hpp"

namespace vhmmt::op {

struct SonographerConfig {
  SubjectParams subject;
  std::uint64_t seed = 1;          ///< motor/perception noise realisation (and the subject draw)
  TaskConfig task;
  PerceptionConfig perception;
  /// Fraction of the workspace half extent beyond which a move is not started (indexing first).
  double workspace_use = 0.85;
  /// Search pattern step across the image (m): offsets +s, -2s, +3s, ... from the search origin.
  double search_step_m = 0.008;
  int search_max_steps = 8;
  /// Coupling: when a live image captured after the pressing settled shows no tissue (gel gap),
  /// the aimed felt force rises by this step (N), up to max_felt_force_n (a Touch X renders
  /// 1.75 N continuously); the image must then show the effect before the next step.
  double coupling_force_step_n = 0.1;
  double max_felt_force_n = 1.5;
  /// The pressing loop's settling time after a change of the aimed force (s).
  double press_settle_s = 0.6;
  /// Of the two equivalent rolls, one that leaves the arm's last joint (as the console shows
  /// it) at least this far inside its range (rad).
  double wrist_margin_rad = 0.3;
};

class Sonographer : public chain::Operator {
 public:
  Sonographer(const PhantomLayout& layout, const SonographerConfig& cfg);
  chain::Action act(const chain::Percept& p) override;
  nlohmann::json summary() const override;

  const TaskRecorder& recorder() const { return rec_; }
  const MotorSystem& motor() const { return motor_; }
  const Eigen::Isometry3d& sTpEstimate() const { return sTp_; }
  /// One line of the operator's state (step, phase, plan, pressing) for logs.
  std::string debugLine(double t) const;
  /// debugLine at the last act() plus the felt and the console's measured force.
  std::string trace() const override;

 private:
  enum class Phase { kGross, kRotateT, kGotoStart, kCentreT, kRotateL, kCheckL, kSweep, kCentreBif, kIdle };
  struct Timed {
    double avail_s;
    bool preview;
    ImageObservation o;
  };
  struct Indexing {
    int stage = 0;  ///< 0 none, 1 button held and hand returning, 2 released (settling)
    double t0_s = 0.0, duration_s = 0.0;
    Eigen::Vector3d from_m = Eigen::Vector3d::Zero(), to_m = Eigen::Vector3d::Zero();
    Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  };

  bool init(const chain::Percept& p, double t);
  void perceive(const chain::Percept& p, double t);
  const ImageObservation* usable(double t, bool preview, double reflect_after_s) const;
  void decide(const chain::Percept& p, double t, double dt);
  void regulateCoupling(double felt_n, double t);
  const ImageObservation* observation(double t, bool* from_preview) const;
  void stepIndexing(double t);
  const std::string& stepVessel() const;
  void enterStep(TaskStep s, double t);
  // phases
  void gross(double t);
  double longitudinalX(bool branch) const;
  void rotateTo(double psi, Phase next, double t);
  void centreTransverse(const ImageObservation& o, bool from_preview, double t);
  void checkLongitudinal(const ImageObservation& o, bool from_preview, double t);
  void sweep(const ImageObservation& o, bool from_preview, const chain::Percept& p, double t);
  void startSweep();
  void centreBifurcation(const ImageObservation& o, bool from_preview, double t);
  void accept(bool from_preview, double t);
  void search(double t);
  void uncoupled(double t);
  // helpers
  bool moveTo(const Eigen::Vector3d& q_goal, double width_m, double t);
  bool moveBy(const Eigen::Vector3d& dq, double width_m, double t);
  void correctLateral(double offset_m, double width_m, double t);
  Eigen::Isometry3d pTu(const Eigen::Vector3d& q, double depth) const;
  Eigen::Vector3d handOf(const Eigen::Vector3d& q, double depth) const;
  bool insideWorkspace(const Eigen::Vector3d& m, double use) const;
  void startIndexing(double t);
  chain::Action handAction(double t);
  double noisy(double v) { return v + subject_.perception_noise_m * n01_(rng_); }
  const Lumen* targetLumen(const ImageObservation& o) const;
  Eigen::Vector3d beliefPoint(const std::string& vessel, double x, double psi) const;
  Eigen::Vector2d beliefDirection(const std::string& vessel) const;
  double vesselAngle(const std::string& vessel) const;
  double transverseAngle(const std::string& vessel) const;
  Eigen::Vector3d probeInP(const Eigen::Isometry3d& sTu) const;
  /// psi, or the equivalent roll psi -+ pi if only that one keeps the wrist inside its range.
  double rollTheWristCanFollow(double psi_now, double psi) const;

  PhantomLayout layout_;
  SonographerConfig cfg_;
  SubjectParams subject_;
  MotorSystem motor_;
  TaskRecorder rec_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> n01_{0.0, 1.0};

  bool initialised_ = false;
  double t0_s_ = 0.0, last_t_ = 0.0;
  Eigen::Isometry3d sTp_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d sTm_ = Eigen::Isometry3d::Identity();
  Eigen::Vector3d ws_centre_ = Eigen::Vector3d::Zero(), ws_half_ = Eigen::Vector3d::Zero();
  double delay_shown_s_ = 0.0;
  double last_width_m_ = 0.0;  ///< image width seen on the live panel (m)
  bool vh_ = false;
  bool seen_console_ = false;  // a percept arrived (mode and delay_shown_s_ are the console's)
  double belief_offset_[2] = {0.0, 0.0};  ///< lateral error of the believed large / branch path (m)
  double belief_yaw_[2] = {0.0, 0.0};     ///< direction error of the believed paths (rad)

  std::deque<Timed> obs_;
  std::int64_t last_live_seq_ = -1, last_preview_seq_ = -1;

  Phase phase_ = Phase::kIdle;
  bool confirm_live_ = false;    ///< VH-MMT: centred on the preview, now confirming on the live image
  double awaiting_s_ = -1.0;     ///< end time of the move whose effect the next decision must see
  double not_before_s_ = 0.0;    ///< earliest time of the next decision (view checks)
  int search_k_ = 0;
  Eigen::Vector3d search_origin_ = Eigen::Vector3d::Zero();
  int check_tries_ = 0;
  bool sweep_stopped_ = false;
  double stopped_at_s_ = 0.0;
  Eigen::Vector3d check_origin_ = Eigen::Vector3d::Zero();
  Indexing idx_;
  double psi0_ = 0.0;             ///< probe roll when teleoperation started (rad, p frame)
  /// The wrist as last seen on the console: joint angle, range, axis (s), and the measured
  /// probe roll it belongs to (rad, p frame).
  double wrist_q_ = 0, wrist_min_ = 0, wrist_max_ = 0, wrist_psi_ = 0;
  Eigen::Vector3d wrist_axis_s_ = Eigen::Vector3d::Zero();
  double press_changed_s_ = 0.0;  ///< last change of the aimed force (coupling)
  int coupling_steps_ = 0;
  expert::TeleopState fsm_state_ = expert::TeleopState::Idle;
  double felt_n_ = 0.0, seen_force_n_ = -1.0;  ///< last act(): device force, console force
  Eigen::Vector3d last_hand_ = Eigen::Vector3d::Constant(std::nan(""));
  Eigen::Quaterniond hand_q_ = Eigen::Quaterniond::Identity();
  std::string status_;
};

}  // namespace vhmmt::op

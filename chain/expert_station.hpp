// ExpertStation: the expert side as one part with LCM ports, the same in lockstep and real time.
//   In:  ROBOT_STATE, US_FRAME, RGB_FRAME (validated against the link's freshness window).
//   Out: GOAL_POSE at the goal rate.
// Per haptic tick: the Operator's hand target (refreshed at the operator rate from a Percept of
// what the console shows) -> expert::TeleopLoop (device -> FSM -> mapping -> fixture -> force);
// at the console rate the console is composed (preview | delayed live US | delayed RGB | 3D).
// The device is a port (expert::InputDevice): the simulated Touch X + hand, or a real device
// bridged over HAPTIC_DEVICE_STATE (LcmInputDevice).
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "chain/operator.hpp"
#include "chain/scheduler.hpp"
#include "chain/spec.hpp"
#include "chain/summary.hpp"
#include "comm/transport.hpp"
#include "comm/validate.hpp"
#include "expert/calibration.hpp"
#include "expert/console.hpp"
#include "expert/point_cloud_model.hpp"
#include "expert/sweep_volume.hpp"
#include "expert/teleop_fsm.hpp"
#include "expert/virtual_fixture.hpp"
#include "vhmmt_msgs/haptic_device_state_t.hpp"

namespace vhmmt::chain {

/// What the expert station has before teleoperation (results of the phases).
struct ExpertModels {
  expert::StationCalibration cal;               ///< sTr, fTu as the station believes them
  std::shared_ptr<expert::PointCloudModel> pcm; ///< the patient model (octree)
  std::shared_ptr<expert::SweepVolume> volume;  ///< the pre-acquired sweep (live frames added)
  std::shared_ptr<const ctrl::Kinematics> kin;  ///< URDF model for the robot ghost
  /// The probe's image geometry (the scenario's `ultrasound:` size and depth): the preview's.
  expert::ImageGeometry probe = expert::ImageGeometry::defaultProbe();
};

/// A hook called with each console preview (for evaluation against the simulator; never seen by
/// the operator).
using PreviewHook = std::function<void(utime_t, const Eigen::Isometry3d& sTu, const cv::Mat& preview,
                                       const cv::Mat& mask, double coverage, bool teleoperating)>;

struct ExpertFigures {
  double haptic_force_max_n = 0.0;
  uint64_t goals_sent = 0, console_frames = 0, inputs_rejected = 0, live_frames = 0;
  std::string fsm_state;
  bool operator_finished = false;
};

class ExpertStation {
 public:
  /// Everything referenced must outlive the station. `recorder` may be null (headless).
  ExpertStation(const TeleopSpec& t, const ExpertModels& m, comm::Transport& bus, const Clock& clock,
                expert::InputDevice& device, Operator& op, expert::ConsoleRecorder* recorder);
  /// One tick of the expert's clock (the haptic rate; tasks at lower rates run when due).
  void tick(utime_t now);
  bool finished() const { return fig_.operator_finished; }
  const ExpertFigures& figures() const { return fig_; }
  const expert::TeleopFsm& fsm() const { return fsm_; }
  void setPreviewHook(PreviewHook h) { hook_ = std::move(h); }
  /// Benchmarks: CPU time per task (operator, haptics, goal, console) and of the live frames'
  /// integration into the sweep volume goes to `p` (null: off).
  void setProfile(CpuProfile* p) {
    prof_ = p;
    sched_.setProfile(p);
  }
  const AgeStats& stateAge() const { return state_age_; }  ///< ROBOT_STATE ages as received
  /// Commanded goals (utime, sTf) for command-tracking evaluation.
  std::function<void(utime_t, const Eigen::Isometry3d&)> on_goal;
  /// Each Action of the operator, after it is applied (traces, overlays).
  std::function<void(utime_t, const Action&)> on_action;

 private:
  void subscribe();
  void haptics(utime_t now);
  void decide(utime_t now);
  void sendGoal(utime_t now);
  void console(utime_t now);
  /// The probe pose the station commands (s): through the mapping from the stylus, and while
  /// indexing the goal held since the button went down (the console, the preview and the
  /// operator's percept show the probe where the follower is held, not where the free stylus
  /// would put it).
  Eigen::Isometry3d commandedProbe() const;
  /// The preview of tick `now` is resliced at the commanded pose as it was when first asked for
  /// in that tick (the operator perceives before the haptic step; the console shows the same).
  void notePreviewPose(utime_t now);
  void updatePreview(utime_t now);
  /// The probe face's depth below the patient model along the beam, for the volume's compression
  /// model (0 when it is off or the model has no surface there).
  double indentation(const Eigen::Isometry3d& sTu) const;
  Percept percept(utime_t now);

  const TeleopSpec& t_;
  /// VH-MMT: the station keeps its visual model (live frames compounded into the sweep volume,
  /// the preview re-sliced). Conventional MMT covers the preview, as the paper covered its
  /// laptop: nobody sees the model, so it is neither updated nor re-sliced.
  const bool visual_model_;
  expert::ConsoleMode consoleMode() const {
    return visual_model_ ? expert::ConsoleMode::kVHMMT : expert::ConsoleMode::kMMT;
  }
  ExpertModels m_;
  comm::Transport& bus_;
  const Clock& clock_;
  expert::InputDevice& dev_;
  Operator& op_;
  expert::ConsoleRecorder* rec_;
  expert::TeleopFsm fsm_;
  expert::VirtualFixture fixture_;
  expert::TeleopLoop loop_;
  expert::ExpertConsole console_;
  comm::InputValidator iv_;
  Scheduler sched_;
  PreviewHook hook_;
  CpuProfile* prof_ = nullptr;
  expert::HandTarget hand_;
  expert::TeleopLoop::Tick tick_;
  ExpertFigures fig_;
  AgeStats state_age_;
  // the latest delayed follower data
  bool have_state_ = false;
  Eigen::Isometry3d sTf_meas_ = Eigen::Isometry3d::Identity();
  ctrl::Vec7 q_meas_ = ctrl::Vec7::Zero();
  double force_meas_ = -1.0;
  ShownImage live_, preview_;
  cv::Mat rgb_;
  utime_t live_time_ = 0;
  utime_t preview_time_ = -1, preview_pose_time_ = -1;
  Eigen::Isometry3d preview_sTu_ = Eigen::Isometry3d::Identity();
  double preview_cov_ = 0.0;
  int64_t goal_seq_ = 0;
  std::string step_;
};

/// A real haptic device's bridge: the device state arrives as HAPTIC_DEVICE_STATE messages (any
/// rate), the force command leaves as haptic_force_t on `force_channel`.
/// A stale or invalid state is counted and the last good one is held (buttons released).
class LcmInputDevice : public expert::InputDevice {
 public:
  LcmInputDevice(comm::Transport& bus, const Clock& clock, const expert::HapticDeviceConfig& cfg = {},
                 const std::string& state_channel = "HAPTIC_STATE",
                 const std::string& force_channel = "HAPTIC_FORCE", utime_t max_age_us = 100000);
  const expert::HapticDeviceState& step(const expert::HandTarget&, const Eigen::Vector3d& force_cmd_n) override;
  const expert::HapticDeviceState& state() const override { return state_; }
  Eigen::Vector3d workspaceCenter() const override { return cfg_.workspace_center_m; }
  Eigen::Vector3d workspaceHalfExtent() const override { return cfg_.workspace_half_extent_m; }
  uint64_t rejected() const { return rejected_; }

 private:
  comm::Transport& bus_;
  const Clock& clock_;
  expert::HapticDeviceConfig cfg_;
  std::string force_channel_;
  utime_t max_age_us_;
  expert::HapticDeviceState state_;
  utime_t last_rx_ = -1;
  uint64_t rejected_ = 0;
};

}  // namespace vhmmt::chain

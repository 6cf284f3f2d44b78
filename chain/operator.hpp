// The Operator port of the expert station: the person (scripted, simulated or human) at the
// console. It receives what a person at the console perceives and returns what their hand does.
// It never receives simulator truth: everything in a Percept is either drawn on the console,
// felt through the haptic device, or known to a trained sonographer before the scan (the
// phantom's published layout, expressed in the phantom's own frame p).
//
// Frames (paper names): s follower base, m master (device) base, h handle, u probe image plane,
// p phantom (top-surface centre, x along the long axis, z up; see models/phantom/*.yaml).
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "comm/time.hpp"
#include "expert/console.hpp"
#include "expert/haptic_device.hpp"
#include "expert/teleop_fsm.hpp"

namespace vhmmt::chain {

/// An ultrasound image as the console shows it. `image` is empty when the panel shows nothing
/// (no signal yet, or the preview covered in MMT).
struct ShownImage {
  cv::Mat image;                  ///< CV_8UC1, rows axial (depth), cols lateral
  cv::Mat mask;                   ///< preview only: 255 = covered by the sweep, 0 = empty
  double spacing_lateral_m = 0.0; ///< pixel size across the array (m)
  double spacing_axial_m = 0.0;   ///< pixel size in depth (m)
  double age_s = 0.0;             ///< how old the shown content is (live: one delay or more)
  std::int64_t seq = 0;           ///< changes when new content is shown
};

/// What the person at the console perceives at one instant.
struct Percept {
  utime_t utime = 0;                         ///< expert-station time
  expert::ConsoleMode mode = expert::ConsoleMode::kVHMMT;
  double delay_s_shown = 0.0;                ///< half the round trip printed in the status bar (s)
  /// Re-sliced at the commanded pose (VH-MMT only), as the console last drew it (console_hz).
  ShownImage preview;
  ShownImage live_us;                        ///< the delayed live image
  cv::Mat rgb;                               ///< the delayed RGB stream (BGR), may be empty
  /// Proprioception and touch: the stylus pose and the force the device renders on the hand.
  expert::HapticDeviceState device;
  expert::TeleopState fsm_state = expert::TeleopState::Idle;
  double alignment_error_rad = 0.0;          ///< printed on screen during alignment
  double measured_force_n = -1.0;            ///< delayed follower force shown on the console; < 0 unknown
  /// The 3D panel: the patient model (point cloud, s) and the commanded probe plane drawn on it.
  const std::vector<Eigen::Vector3d>* points_s = nullptr;
  Eigen::Isometry3d sTu_commanded = Eigen::Isometry3d::Identity();
  /// Where the probe is drawn in the delayed camera/3D view (measured, one delay old).
  Eigen::Isometry3d sTu_measured = Eigen::Isometry3d::Identity();
  /// The visual-motor mapping a practised operator has learned: a handle motion in m moves the
  /// drawn probe by sTm (= T_off sTr, shown by the console's aligned views).
  Eigen::Isometry3d sTm = Eigen::Isometry3d::Identity();
  /// The arm as the console draws it (measured, one delay old): the last joint's angle, its
  /// published range and its axis (s). A practised operator turns the probe the way the wrist
  /// can follow. wrist_max_rad <= wrist_min_rad: unknown.
  double wrist_q_rad = 0.0;
  double wrist_min_rad = 0.0, wrist_max_rad = 0.0;
  Eigen::Vector3d wrist_axis_s = Eigen::Vector3d::Zero();
  /// The device workspace the hand can reach (m, device base), for indexing decisions.
  Eigen::Vector3d workspace_center_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d workspace_half_extent_m = Eigen::Vector3d::Zero();
};

/// What the hand does at one instant.
struct Action {
  expert::HandTarget hand;  ///< intended stylus position/orientation (m) and held buttons
  bool finished = false;    ///< the operator considers the task done (or has given up)
  std::string step;         ///< current task step label, for overlays and logs
};

/// The person at the console. Called at the operator's own rate (perception rate); between
/// calls the device holds the last Action's hand target.
class Operator {
 public:
  virtual ~Operator() = default;
  virtual Action act(const Percept& p) = 0;
  /// Whether this operator looks at the re-sliced preview (Percept::preview). One that does not
  /// (a script) gets an empty preview; the console shows the preview either way.
  virtual bool looksAtPreview() const { return true; }
  /// Per-run results for summary.json (task steps, times, workload proxies, ...).
  virtual nlohmann::json summary() const { return nlohmann::json::object(); }
  /// One line of the operator's internal state (plan, beliefs, pressing) for the run's
  /// operator_trace.tsv; empty when the operator has none to tell.
  virtual std::string trace() const { return {}; }
};

using OperatorPtr = std::unique_ptr<Operator>;

}  // namespace vhmmt::chain

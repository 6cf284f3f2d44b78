// Simulated Touch X-like haptic device held by a simulated hand.
//
// Device (docs/facts.md "Touch X"): 6 DoF sensed (position + gimbal orientation), 3 DoF actuated
// (forces only, the wrist is passive), stylus with two buttons, 1 kHz servo loop, peak force
// 7.9 N, continuous ~1.75 N (unconfirmed: modelled as an RMS limit over a thermal time
// constant), workspace ~160 x 120 x 120 mm (unconfirmed: modelled as a box with stiff end stops).
//
// Hand: the operator's hand grips the stylus and is modelled as a mass-spring-damper pulled
// towards a target handle trajectory (waypoints). The device's motor force acts on the same
// mass, so the virtual fixture force really resists the hand: the handle stops at the surface
// while the hand's intended position goes below it.
//
// Frames: everything in the device (master) base m; the handle frame h is the stylus tip.
// Units: SI (m, s, N). The vendor SDK works in mm: use toSdk/fromSdk at that boundary only.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "comm/time.hpp"
#include "vhmmt_msgs/haptic_device_state_t.hpp"

namespace vhmmt::expert {

/// Stylus button bits (haptic_device_state_t.buttons).
enum ButtonBit : std::uint32_t {
  kButtonIndex = 1u << 0,  ///< first stylus button: hold to freeze the follower (indexing)
  kButtonMode = 1u << 1,   ///< second stylus button: start alignment / stop
};

struct HapticDeviceConfig {
  /// Workspace box half extents (m) around workspace_center_m: 160 x 120 x 120 mm.
  Eigen::Vector3d workspace_half_extent_m{0.080, 0.060, 0.060};
  Eigen::Vector3d workspace_center_m = Eigen::Vector3d::Zero();
  double peak_force_n = 7.9;          ///< instantaneous force magnitude limit (N)
  double continuous_force_n = 1.75;   ///< RMS force limit (N) (assumption)
  double thermal_time_constant_s = 20.0;  ///< RMS averaging window of the continuous limit (assumption)
  double servo_period_s = 0.001;      ///< 1 kHz servo loop
  int substeps = 4;                   ///< integration substeps per servo period
  double linkage_mass_kg = 0.045;     ///< apparent moving mass at the stylus tip (assumption)
  double viscous_damping_n_s_per_m = 0.3;  ///< mechanism friction / back-EMF (assumption)
  double endstop_stiffness_n_per_m = 5000.0;  ///< mechanical end stops of the workspace box
  double endstop_damping_n_s_per_m = 20.0;
  /// Encoder resolution of the reported position (m); 0 = exact. Touch X ~0.055 mm (unconfirmed).
  double position_resolution_m = 0.0;
  std::string device_name = "sim-touch-x";
};

struct HandConfig {
  double mass_kg = 0.25;               ///< effective hand/forearm mass at the grip (assumption)
  double stiffness_n_per_m = 300.0;    ///< arm impedance towards the intended position
  double damping_n_s_per_m = 8.0;
  /// The passive gimbal follows the hand's intended orientation with this first-order lag (s).
  double orientation_time_constant_s = 0.02;
};

/// What the hand intends at one instant (device base m).
struct HandTarget {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity_mps = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  std::uint32_t buttons = 0;
};

/// Piecewise minimum-jerk trajectory through timed waypoints (for scripted operators and tests).
class HandTrajectory {
 public:
  struct Waypoint {
    double t_s;                      ///< time (s), strictly increasing
    Eigen::Vector3d position_m;      ///< device base
    Eigen::Quaterniond orientation;  ///< device base
    std::uint32_t buttons;           ///< held from this waypoint until the next
  };
  /// @throws std::invalid_argument if empty, times not increasing, or non-finite values.
  explicit HandTrajectory(std::vector<Waypoint> waypoints);
  /// Target at time t (s); clamps before the first / after the last waypoint.
  HandTarget sample(double t_s) const;
  double endTime() const { return wp_.back().t_s; }
  const std::vector<Waypoint>& waypoints() const { return wp_; }

 private:
  std::vector<Waypoint> wp_;
};

/// Device state; mirrors vhmmt_msgs::haptic_device_state_t (HAPTIC_STATE).
struct HapticDeviceState {
  utime_t utime = 0;
  std::int64_t seq = 0;
  Eigen::Isometry3d mTh = Eigen::Isometry3d::Identity();  ///< handle pose, device base
  Eigen::Vector3d velocity_mps = Eigen::Vector3d::Zero();
  std::uint32_t buttons = 0;
  Eigen::Vector3d force_n = Eigen::Vector3d::Zero();  ///< force rendered in the last servo tick
  bool force_saturated = false;  ///< the command was clipped by the peak or continuous limit
  bool thermal_limited = false;  ///< the continuous (RMS) limit is active
  bool at_endstop = false;       ///< the handle touches the workspace boundary
};

vhmmt_msgs::haptic_device_state_t toMsg(const HapticDeviceState& s, const std::string& device);
/// @throws std::invalid_argument naming the field for non-finite values or a quaternion whose
/// norm is not within 1e-3 of 1.
HapticDeviceState fromMsg(const vhmmt_msgs::haptic_device_state_t& m);

/// Vendor-SDK view (OpenHaptics-like): 4x4 column-major transform with translation in mm.
struct SdkFrame {
  double transform_mm[16];
  double velocity_mm_s[3];
  int buttons;
};
SdkFrame toSdk(const HapticDeviceState& s);
/// Pose and buttons from an SDK frame (mm -> m).
HapticDeviceState fromSdk(const SdkFrame& f, utime_t utime);

/// The expert station's input device port: the simulated Touch X held by a simulated hand, or a
/// bridge to a real device (HAPTIC_DEVICE_STATE messages over LCM). One servo tick: render
/// `force_cmd_n` (N, device base m) and return the new device state; a real device ignores the
/// hand target (the hand is real).
class InputDevice {
 public:
  virtual ~InputDevice() = default;
  virtual const HapticDeviceState& step(const HandTarget& target, const Eigen::Vector3d& force_cmd_n) = 0;
  virtual const HapticDeviceState& state() const = 0;
  /// Workspace box (device base m) the hand can reach.
  virtual Eigen::Vector3d workspaceCenter() const = 0;
  virtual Eigen::Vector3d workspaceHalfExtent() const = 0;
};

class HapticDevice : public InputDevice {
 public:
  /// @throws std::invalid_argument naming the field for non-positive masses, periods, limits.
  HapticDevice(const HapticDeviceConfig& cfg = {}, const HandConfig& hand = {});

  /// Puts handle and hand at rest at mTh (position clamped into the workspace).
  void reset(const Eigen::Isometry3d& mTh, utime_t utime = 0);
  /// One servo period: the motor renders force_cmd_n (N, device base; clipped to the peak and
  /// continuous limits) while the hand pulls towards `target`. Returns the new state.
  const HapticDeviceState& step(const HandTarget& target, const Eigen::Vector3d& force_cmd_n) override;

  const HapticDeviceState& state() const override { return state_; }
  Eigen::Vector3d workspaceCenter() const override { return cfg_.workspace_center_m; }
  Eigen::Vector3d workspaceHalfExtent() const override { return cfg_.workspace_half_extent_m; }
  const HapticDeviceConfig& config() const { return cfg_; }
  /// Force clipping alone (no state change): what the motors would render for `cmd`.
  Eigen::Vector3d clipForce(const Eigen::Vector3d& cmd, bool* saturated = nullptr) const;
  /// Current RMS force estimate (N) of the continuous-limit model.
  double rmsForce() const { return std::sqrt(force_sq_avg_); }

 private:
  HapticDeviceConfig cfg_;
  HandConfig hand_;
  HapticDeviceState state_;
  Eigen::Vector3d x_ = Eigen::Vector3d::Zero(), v_ = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_ = Eigen::Quaterniond::Identity();
  double force_sq_avg_ = 0.0;
};

}  // namespace vhmmt::expert

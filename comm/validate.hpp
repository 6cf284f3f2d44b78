// Validation of live messages at the boundary.
//
// Follower: GoalValidator accepts a goal pose only if it decodes strictly, is current (age within
// expected_delay + max_age, not from the future, seq strictly increasing) and sane (finite, unit
// quaternion within tolerance, inside the workspace box and/or sphere, no jump beyond the limit
// from the last accepted goal). Expert: InputValidator applies the same style of checks to robot
// state, contact force, images, point clouds and sweep frames. Rejections are counted per reason
// and logged with rate-limited lines; the caller reacts safely (hold, ignore the frame).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <functional>
#include <map>
#include <memory>
#include <string>

#include "comm/config.hpp"
#include "comm/time.hpp"
#include "comm/transport.hpp"
#include "vhmmt_msgs/contact_force_t.hpp"
#include "vhmmt_msgs/depth_frame_t.hpp"
#include "vhmmt_msgs/goal_pose_t.hpp"
#include "vhmmt_msgs/point_cloud_t.hpp"
#include "vhmmt_msgs/rgb_frame_t.hpp"
#include "vhmmt_msgs/robot_state_t.hpp"
#include "vhmmt_msgs/sweep_frame_t.hpp"
#include "vhmmt_msgs/us_frame_t.hpp"

namespace vhmmt::comm {

enum class Reject : int {
  None = 0,    ///< accepted
  Corrupt,     ///< did not decode: wrong fingerprint (type), truncated, or trailing bytes
  Stale,       ///< older than expected_delay + max_age
  Future,      ///< time stamp ahead of the receiver's clock by more than max_future
  Sequence,    ///< seq not strictly increasing (duplicate, replay or reordered)
  NonFinite,   ///< NaN or Inf in a field
  Quaternion,  ///< orientation not a unit quaternion within tolerance
  Workspace,   ///< position outside the workspace box or sphere
  Jump,        ///< too far from the last accepted goal
  Field,       ///< an out-of-range field (size, dimension, spacing, index, mode)
  Guard,       ///< probe below the surface plane or the floor, or inside the base keep-out
  kCount
};
const char* rejectName(Reject r);

/// Log lines limited to one per key per interval; suppressed lines are counted and reported on
/// the next line that gets through.
class RateLimitedLog {
 public:
  using Sink = std::function<void(const std::string&)>;
  explicit RateLimitedLog(utime_t min_interval_us = 1000000, Sink sink = {});
  /// Returns true if the line was emitted.
  bool log(const std::string& key, const std::string& line, utime_t now);
  uint64_t emitted() const { return emitted_; }
  uint64_t suppressed() const { return suppressed_total_; }

 private:
  struct Entry {
    utime_t last = INT64_MIN;
    uint64_t suppressed = 0;
  };
  utime_t interval_;
  Sink sink_;
  std::map<std::string, Entry> keys_;
  uint64_t emitted_ = 0, suppressed_total_ = 0;
};

/// Per-reason counters plus the log.
class RejectCounter {
 public:
  explicit RejectCounter(std::string channel, utime_t log_interval_us = 1000000, RateLimitedLog::Sink sink = {});
  /// Counts `r` (None counts as accepted) and logs rejections. Returns r.
  Reject count(Reject r, const std::string& detail, utime_t now);
  uint64_t accepted() const { return accepted_; }
  uint64_t rejected(Reject r) const { return counts_[static_cast<int>(r)]; }
  uint64_t rejectedTotal() const;
  uint64_t total() const { return rejectedTotal(); }  ///< same as rejectedTotal()
  /// "accepted N, rejected M (stale a, nonfinite b, ...)".
  std::string summary() const;
  const std::string& channel() const { return channel_; }
  RateLimitedLog& log() { return log_; }

 private:
  std::string channel_;
  RateLimitedLog log_;
  uint64_t accepted_ = 0;
  std::array<uint64_t, static_cast<size_t>(Reject::kCount)> counts_{};
};

/// Age and sequence checks shared by every channel.
struct FreshnessLimits {
  utime_t expected_delay_us = 0;   ///< the link's nominal one-way delay
  utime_t max_age_us = 200000;     ///< allowed age beyond expected_delay (< 0: no age check)
  utime_t max_future_us = 5000;    ///< allowed clock skew into the future
  bool monotone_seq = true;
  /// Keys expected_delay_ms, max_age_ms, max_future_ms, monotone_seq.
  static FreshnessLimits fromConfig(const Config& c, const FreshnessLimits& d);
};

class FreshnessGuard {
 public:
  FreshnessGuard() = default;
  explicit FreshnessGuard(const FreshnessLimits& l) : l_(l) {}
  /// Checks time and seq without committing. `detail` gets a human-readable reason.
  Reject check(utime_t msg_utime, int64_t seq, utime_t now, std::string* detail) const;
  /// Records an accepted message.
  void commit(int64_t seq) {
    last_seq_ = seq;
    has_seq_ = true;
  }
  void reset() { has_seq_ = false; }
  const FreshnessLimits& limits() const { return l_; }
  void setLimits(const FreshnessLimits& l) { l_ = l; }

 private:
  FreshnessLimits l_;
  int64_t last_seq_ = 0;
  bool has_seq_ = false;
};

struct GoalLimits {
  FreshnessLimits fresh;
  double quat_tol = 1e-3;                        ///< | |q| - 1 | allowed
  Eigen::Vector3d box_min{-1.0, -1.0, -0.2};     ///< workspace box in the base frame (m)
  Eigen::Vector3d box_max{1.0, 1.0, 1.3};
  Eigen::Vector3d sphere_center{0.0, 0.0, 0.333};///< reach sphere around the shoulder (m)
  double sphere_radius = 0.95;                   ///< <= 0: no sphere check
  double max_jump_m = 0.01;                      ///< allowed translation from the last accepted goal ...
  double max_speed_mps = 0.5;                    ///< ... plus this times the time between them
  double max_jump_rad = 0.1;                     ///< same for rotation
  double max_angular_speed = 2.0;                ///< rad/s
  int max_mode = 4;                              ///< goal_pose_t.mode must be in [0, max_mode]
  /// Motion guards on the probe face sTf * fTu (base frame, m). The surface plane (phantom
  /// top: a point and the outward normal; off unless surface_plane) may be penetrated by at
  /// most max_penetration_m; the probe face must stay above floor_z_m and the flange and the
  /// probe face outside the base keep-out cylinder (radius, top height; radius <= 0: off).
  Eigen::Isometry3d fTu = Eigen::Isometry3d::Identity();  ///< probe face in the flange frame
  bool surface_plane = false;
  Eigen::Vector3d surface_point{0.5, 0.0, 0.06};
  Eigen::Vector3d surface_normal{0.0, 0.0, 1.0};
  double max_penetration_m = 0.02;
  /// Penetration is allowed only with the probe face within these half extents (x, y from
  /// surface_point, m; x along surface_x_axis taken into the plane, y = normal x x: the block's
  /// own footprint, turned or tilted); beside the footprint the face must stay above the plane.
  Eigen::Vector2d surface_half_extent = Eigen::Vector2d::Constant(1e9);
  Eigen::Vector3d surface_x_axis{1.0, 0.0, 0.0};
  double floor_z_m = -0.05;
  double base_keepout_radius_m = 0.15;
  double base_keepout_top_m = 0.45;
  /// Keys: the FreshnessLimits keys, quat_tol, workspace_min [3], workspace_max [3],
  /// sphere_center [3], sphere_radius, max_jump_m, max_speed_mps, max_jump_rad,
  /// max_angular_speed, surface_point [3], surface_normal [3] (either enables the plane),
  /// max_penetration_m, surface_half_extent [2], surface_x_axis [3], floor_z_m, base_keepout_radius_m,
  /// base_keepout_top_m.
  static GoalLimits fromConfig(const Config& c);
  /// The guard check alone (no counting): "" if the flange pose (p, R) passes, else why.
  std::string guard(const Eigen::Vector3d& p, const Eigen::Matrix3d& R) const;
};

class GoalValidator {
 public:
  GoalValidator() : GoalValidator(GoalLimits()) {}
  explicit GoalValidator(const GoalLimits& l, const std::string& channel = "GOAL_POSE",
                         utime_t log_interval_us = 1000000, RateLimitedLog::Sink sink = {});

  /// Checks a decoded goal at receiver time `now`; on acceptance it becomes the jump reference.
  Reject check(const vhmmt_msgs::goal_pose_t& g, utime_t now);
  /// Decodes strictly then checks. `out` receives the goal (valid only if accepted).
  Reject checkRaw(const void* data, size_t size, utime_t now, vhmmt_msgs::goal_pose_t& out);
  /// Counts a message that could not be decoded (e.g. from Transport's decode-error callback).
  void countCorrupt(size_t size, utime_t now);

  /// Sets the jump reference (e.g. the robot's current flange pose before teleoperation starts;
  /// the first goal must then be close to it).
  void setReference(const Eigen::Vector3d& p, const Eigen::Vector4d& q_wxyz, utime_t t);
  /// Forgets the reference and the seq (e.g. after re-alignment or an expert restart).
  void reset();

  const RejectCounter& counter() const { return counter_; }
  RejectCounter& counter() { return counter_; }
  const GoalLimits& limits() const { return l_; }

 private:
  GoalLimits l_;
  FreshnessGuard fresh_;
  RejectCounter counter_;
  bool has_ref_ = false;
  Eigen::Vector3d ref_p_ = Eigen::Vector3d::Zero();
  Eigen::Vector4d ref_q_ = Eigen::Vector4d(1, 0, 0, 0);
  utime_t ref_t_ = 0;
};

/// Checks at the expert of everything the follower sends. One FreshnessGuard and RejectCounter
/// per message type; sweep frames skip the age check (a sweep is sent once, and may be replayed).
class InputValidator {
 public:
  struct Limits {
    FreshnessLimits fresh;
    double quat_tol = 1e-3;
    int max_image_dim = 4096;
    double max_pixel_spacing_m = 0.01;
    double max_force_n = 1000.0;
    /// Keys: the FreshnessLimits keys, quat_tol, max_image_dim, max_pixel_spacing_m, max_force_n.
    static Limits fromConfig(const Config& c);
  };
  InputValidator();
  explicit InputValidator(const Limits& l, utime_t log_interval_us = 1000000, RateLimitedLog::Sink sink = {});

  Reject check(const vhmmt_msgs::robot_state_t& m, utime_t now);
  Reject check(const vhmmt_msgs::contact_force_t& m, utime_t now);
  Reject check(const vhmmt_msgs::us_frame_t& m, utime_t now);
  Reject check(const vhmmt_msgs::rgb_frame_t& m, utime_t now);
  Reject check(const vhmmt_msgs::depth_frame_t& m, utime_t now);
  Reject check(const vhmmt_msgs::point_cloud_t& m, utime_t now);
  Reject check(const vhmmt_msgs::sweep_frame_t& m, utime_t now);

  /// Decodes strictly (counting Corrupt on failure) and checks.
  template <class T>
  Reject checkRaw(const void* data, size_t size, utime_t now, T& out) {
    if (!decodeStrict(data, size, out)) {
      counterFor(out).count(Reject::Corrupt, std::to_string(size) + " bytes do not decode", now);
      return Reject::Corrupt;
    }
    return check(out, now);
  }

  const RejectCounter& robotState() const { return *c_.at("robot_state"); }
  const RejectCounter& counter(const std::string& type) const { return *c_.at(type); }
  /// One summary line per message type that saw traffic.
  std::string summary() const;

 private:
  RejectCounter& counterFor(const vhmmt_msgs::robot_state_t&) { return *c_["robot_state"]; }
  RejectCounter& counterFor(const vhmmt_msgs::contact_force_t&) { return *c_["contact_force"]; }
  RejectCounter& counterFor(const vhmmt_msgs::us_frame_t&) { return *c_["us_frame"]; }
  RejectCounter& counterFor(const vhmmt_msgs::rgb_frame_t&) { return *c_["rgb_frame"]; }
  RejectCounter& counterFor(const vhmmt_msgs::depth_frame_t&) { return *c_["depth_frame"]; }
  RejectCounter& counterFor(const vhmmt_msgs::point_cloud_t&) { return *c_["point_cloud"]; }
  RejectCounter& counterFor(const vhmmt_msgs::sweep_frame_t&) { return *c_["sweep_frame"]; }
  Reject finish(const std::string& type, utime_t utime, int64_t seq, bool check_age, Reject field_result,
                const std::string& field_detail, utime_t now);

  Limits l_;
  std::map<std::string, std::unique_ptr<RejectCounter>> c_;
  std::map<std::string, FreshnessGuard> g_;
};

}  // namespace vhmmt::comm

#include "comm/validate.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <iostream>
#include <sstream>

namespace vhmmt::comm {

namespace {
template <class It>
bool allFinite(It b, It e) {
  for (; b != e; ++b)
    if (!std::isfinite(static_cast<double>(*b))) return false;
  return true;
}
template <class A>
bool finite(const A& a) {
  return allFinite(std::begin(a), std::end(a));
}
bool unitQuat(const double q[4], double tol, std::string* detail) {
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (std::abs(n - 1.0) <= tol) return true;
  if (detail) *detail = "quaternion norm " + std::to_string(n);
  return false;
}
/// a - b without signed overflow (saturates at the int64 range).
utime_t satSub(utime_t a, utime_t b) {
  utime_t r;
  if (__builtin_sub_overflow(a, b, &r)) return b < 0 ? INT64_MAX : INT64_MIN;
  return r;
}
utime_t satAdd(utime_t a, utime_t b) {
  utime_t r;
  if (__builtin_add_overflow(a, b, &r)) return b > 0 ? INT64_MAX : INT64_MIN;
  return r;
}
std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}
}  // namespace

const char* rejectName(Reject r) {
  switch (r) {
    case Reject::None: return "accepted";
    case Reject::Corrupt: return "corrupt";
    case Reject::Stale: return "stale";
    case Reject::Future: return "future";
    case Reject::Sequence: return "sequence";
    case Reject::NonFinite: return "nonfinite";
    case Reject::Quaternion: return "quaternion";
    case Reject::Workspace: return "workspace";
    case Reject::Jump: return "jump";
    case Reject::Field: return "field";
    case Reject::Guard: return "guard";
    default: return "?";
  }
}

// ---------------------------------------------------------------- logging and counting

RateLimitedLog::RateLimitedLog(utime_t min_interval_us, Sink sink)
    : interval_(min_interval_us), sink_(std::move(sink)) {
  if (!sink_) sink_ = [](const std::string& s) { std::cerr << s << "\n"; };
}

bool RateLimitedLog::log(const std::string& key, const std::string& line, utime_t now) {
  Entry& e = keys_[key];
  if (e.last != INT64_MIN && satSub(now, e.last) < interval_) {  // fuzz: time stamps may be extreme
    ++e.suppressed;
    ++suppressed_total_;
    return false;
  }
  std::string out = line;
  if (e.suppressed) out += " [" + std::to_string(e.suppressed) + " similar suppressed]";
  e.suppressed = 0;
  e.last = now;
  ++emitted_;
  sink_(out);
  return true;
}

RejectCounter::RejectCounter(std::string channel, utime_t log_interval_us, RateLimitedLog::Sink sink)
    : channel_(std::move(channel)), log_(log_interval_us, std::move(sink)) {}

Reject RejectCounter::count(Reject r, const std::string& detail, utime_t now) {
  if (r == Reject::None) {
    ++accepted_;
    return r;
  }
  ++counts_[static_cast<int>(r)];
  log_.log(rejectName(r), "comm: " + channel_ + " rejected (" + rejectName(r) + "): " + detail, now);
  return r;
}

uint64_t RejectCounter::rejectedTotal() const {
  uint64_t n = 0;
  for (auto c : counts_) n += c;
  return n;
}

std::string RejectCounter::summary() const {
  std::ostringstream os;
  os << channel_ << ": accepted " << accepted_ << ", rejected " << rejectedTotal();
  bool first = true;
  for (int i = 1; i < static_cast<int>(Reject::kCount); ++i)
    if (counts_[i]) {
      os << (first ? " (" : ", ") << rejectName(static_cast<Reject>(i)) << " " << counts_[i];
      first = false;
    }
  if (!first) os << ")";
  return os.str();
}

// ---------------------------------------------------------------- freshness

FreshnessLimits FreshnessLimits::fromConfig(const Config& c, const FreshnessLimits& d) {
  FreshnessLimits l;
  l.expected_delay_us = fromSeconds(c.getDouble("expected_delay_ms", d.expected_delay_us / 1000.0, 0.0, 1e7) * 1e-3);
  l.max_age_us = fromSeconds(c.getDouble("max_age_ms", d.max_age_us / 1000.0, -1.0, 1e7) * 1e-3);
  l.max_future_us = fromSeconds(c.getDouble("max_future_ms", d.max_future_us / 1000.0, 0.0, 1e7) * 1e-3);
  l.monotone_seq = c.getBool("monotone_seq", d.monotone_seq);
  return l;
}

Reject FreshnessGuard::check(utime_t msg_utime, int64_t seq, utime_t now, std::string* detail) const {
  if (l_.max_age_us >= 0) {
    const utime_t age = satSub(now, msg_utime);  // INT64_MIN stamps must not wrap to "future"
    if (age > satAdd(l_.expected_delay_us, l_.max_age_us)) {
      *detail = "age " + fmt(age / 1000.0) + " ms > " + fmt((l_.expected_delay_us + l_.max_age_us) / 1000.0) + " ms";
      return Reject::Stale;
    }
    if (age < -l_.max_future_us) {
      *detail = "time stamp " + fmt(-(age / 1000.0)) + " ms in the future";
      return Reject::Future;
    }
  }
  if (l_.monotone_seq && has_seq_ && seq <= last_seq_) {
    *detail = "seq " + std::to_string(seq) + " after " + std::to_string(last_seq_);
    return Reject::Sequence;
  }
  return Reject::None;
}

// ---------------------------------------------------------------- goals

GoalLimits GoalLimits::fromConfig(const Config& c) {
  GoalLimits l;
  l.fresh = FreshnessLimits::fromConfig(c, l.fresh);
  l.quat_tol = c.getDouble("quat_tol", l.quat_tol, 0.0, 1.0);
  auto v3 = [&](const char* k, const Eigen::Vector3d& d) {
    auto v = c.getVector(k, 3, {d.x(), d.y(), d.z()});
    return Eigen::Vector3d(v[0], v[1], v[2]);
  };
  l.box_min = v3("workspace_min", l.box_min);
  l.box_max = v3("workspace_max", l.box_max);
  if ((l.box_max - l.box_min).minCoeff() <= 0.0) c.fail("workspace_max", "must exceed workspace_min on every axis");
  l.sphere_center = v3("sphere_center", l.sphere_center);
  l.sphere_radius = c.getDouble("sphere_radius", l.sphere_radius, -1.0, 100.0);
  l.max_jump_m = c.getDouble("max_jump_m", l.max_jump_m, 0.0, 100.0);
  l.max_speed_mps = c.getDouble("max_speed_mps", l.max_speed_mps, 0.0, 100.0);
  l.max_jump_rad = c.getDouble("max_jump_rad", l.max_jump_rad, 0.0, 10.0);
  l.max_angular_speed = c.getDouble("max_angular_speed", l.max_angular_speed, 0.0, 1000.0);
  l.surface_plane = c.has("surface_point") || c.has("surface_normal");
  l.surface_point = v3("surface_point", l.surface_point);
  l.surface_normal = v3("surface_normal", l.surface_normal);
  if (l.surface_normal.norm() < 1e-9) c.fail("surface_normal", "must be a non-zero vector");
  l.surface_normal.normalize();
  l.max_penetration_m = c.getDouble("max_penetration_m", l.max_penetration_m, 0.0, 1.0);
  if (c.has("surface_half_extent")) {
    const auto e = c.getVector("surface_half_extent", 2, {});
    if (!(e[0] > 0 && e[1] > 0)) c.fail("surface_half_extent", "half extents must be > 0");
    l.surface_half_extent = Eigen::Vector2d(e[0], e[1]);
  }
  l.surface_x_axis = v3("surface_x_axis", l.surface_x_axis);
  if ((l.surface_x_axis - l.surface_normal.dot(l.surface_x_axis) * l.surface_normal).norm() < 1e-6)
    c.fail("surface_x_axis", "must not be parallel to surface_normal");
  l.floor_z_m = c.getDouble("floor_z_m", l.floor_z_m, -10.0, 10.0);
  l.base_keepout_radius_m = c.getDouble("base_keepout_radius_m", l.base_keepout_radius_m, -1.0, 2.0);
  l.base_keepout_top_m = c.getDouble("base_keepout_top_m", l.base_keepout_top_m, -10.0, 10.0);
  return l;
}

namespace {

/// d's coordinates along the footprint's axes: x_axis taken into the plane of the unit normal n,
/// and n x x (the controller's motion guard does the same: ctrl::footprintCoordinates).
Eigen::Vector2d footprint(const Eigen::Vector3d& d, const Eigen::Vector3d& n, const Eigen::Vector3d& x_axis) {
  Eigen::Vector3d x = x_axis - n.dot(x_axis) * n;
  if (x.norm() < 1e-9) return d.head<2>();
  x.normalize();
  return {x.dot(d), n.cross(x).dot(d)};
}

}  // namespace

std::string GoalLimits::guard(const Eigen::Vector3d& p, const Eigen::Matrix3d& R) const {
  const Eigen::Vector3d pu = p + R * fTu.translation();
  if (surface_plane) {
    const Eigen::Vector3d d = pu - surface_point;
    const double h = surface_normal.dot(d);
    const bool over = (footprint(d, surface_normal, surface_x_axis).cwiseAbs() - surface_half_extent).maxCoeff() <= 0;
    const double allowed = over ? max_penetration_m : 0.0;
    if (h < -allowed)
      return "probe face " + fmt(-h * 1000.0) + " mm below the surface (max " +
             fmt(allowed * 1000.0) + " mm" + (over ? ")" : " beside the footprint)");
  }
  if (pu.z() < floor_z_m) return "probe face z " + fmt(pu.z()) + " m below the floor " + fmt(floor_z_m) + " m";
  auto inside = [&](const Eigen::Vector3d& x) {
    return x.head<2>().norm() < base_keepout_radius_m && x.z() < base_keepout_top_m;
  };
  if (base_keepout_radius_m > 0 && (inside(p) || inside(pu))) return "inside the base keep-out";
  return "";
}

GoalValidator::GoalValidator(const GoalLimits& l, const std::string& channel, utime_t log_interval_us,
                             RateLimitedLog::Sink sink)
    : l_(l), fresh_(l.fresh), counter_(channel, log_interval_us, std::move(sink)) {}

void GoalValidator::setReference(const Eigen::Vector3d& p, const Eigen::Vector4d& q, utime_t t) {
  has_ref_ = true;
  ref_p_ = p;
  ref_q_ = q.normalized();
  ref_t_ = t;
}

void GoalValidator::reset() {
  has_ref_ = false;
  fresh_.reset();
}

void GoalValidator::countCorrupt(size_t size, utime_t now) {
  counter_.count(Reject::Corrupt, std::to_string(size) + " bytes do not decode as goal_pose_t", now);
}

Reject GoalValidator::checkRaw(const void* data, size_t size, utime_t now, vhmmt_msgs::goal_pose_t& out) {
  if (!decodeStrict(data, size, out)) {
    countCorrupt(size, now);
    return Reject::Corrupt;
  }
  return check(out, now);
}

Reject GoalValidator::check(const vhmmt_msgs::goal_pose_t& g, utime_t now) {
  std::string d;
  auto rej = [&](Reject r) { return counter_.count(r, "seq " + std::to_string(g.seq) + ": " + d, now); };
  if (!finite(g.position) || !finite(g.orientation) || !std::isfinite(g.contact_force)) {
    d = "NaN/Inf in pose";
    return rej(Reject::NonFinite);
  }
  if (Reject r = fresh_.check(g.utime, g.seq, now, &d); r != Reject::None) return rej(r);
  if (!unitQuat(g.orientation, l_.quat_tol, &d)) return rej(Reject::Quaternion);
  if (g.mode < 0 || g.mode > l_.max_mode) {
    d = "mode " + std::to_string(g.mode);
    return rej(Reject::Field);
  }
  const Eigen::Vector3d p(g.position[0], g.position[1], g.position[2]);
  if ((p.array() < l_.box_min.array()).any() || (p.array() > l_.box_max.array()).any() ||
      (l_.sphere_radius > 0.0 && (p - l_.sphere_center).norm() > l_.sphere_radius)) {
    d = "position (" + fmt(p.x()) + ", " + fmt(p.y()) + ", " + fmt(p.z()) + ") outside the workspace";
    return rej(Reject::Workspace);
  }
  const Eigen::Vector4d q = Eigen::Vector4d(g.orientation[0], g.orientation[1], g.orientation[2], g.orientation[3]).normalized();
  d = l_.guard(p, Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix());
  if (!d.empty()) return rej(Reject::Guard);
  if (has_ref_) {
    const double dt = std::max<double>(0.0, toSeconds(satSub(g.utime, ref_t_)));
    const double dist = (p - ref_p_).norm();
    const double lim = l_.max_jump_m + l_.max_speed_mps * dt;
    const double dot = std::min(1.0, std::abs(q.dot(ref_q_)));
    const double ang = 2.0 * std::acos(dot);
    const double alim = l_.max_jump_rad + l_.max_angular_speed * dt;
    if (dist > lim) {
      d = "jump " + fmt(dist * 1000.0) + " mm > " + fmt(lim * 1000.0) + " mm";
      return rej(Reject::Jump);
    }
    if (ang > alim) {
      d = "rotation jump " + fmt(ang) + " rad > " + fmt(alim) + " rad";
      return rej(Reject::Jump);
    }
  }
  fresh_.commit(g.seq);
  has_ref_ = true;
  ref_p_ = p;
  ref_q_ = q;
  ref_t_ = g.utime;
  return counter_.count(Reject::None, "", now);
}

// ---------------------------------------------------------------- expert inputs

InputValidator::Limits InputValidator::Limits::fromConfig(const Config& c) {
  Limits l;
  l.fresh = FreshnessLimits::fromConfig(c, l.fresh);
  l.quat_tol = c.getDouble("quat_tol", l.quat_tol, 0.0, 1.0);
  l.max_image_dim = static_cast<int>(c.getInt("max_image_dim", l.max_image_dim, 1, 65536));
  l.max_pixel_spacing_m = c.getDouble("max_pixel_spacing_m", l.max_pixel_spacing_m, 1e-9, 1.0);
  l.max_force_n = c.getDouble("max_force_n", l.max_force_n, 0.0, 1e6);
  return l;
}

InputValidator::InputValidator() : InputValidator(Limits()) {}

InputValidator::InputValidator(const Limits& l, utime_t log_interval_us, RateLimitedLog::Sink sink) : l_(l) {
  for (auto t : {"robot_state", "contact_force", "us_frame", "rgb_frame", "depth_frame", "point_cloud", "sweep_frame"}) {
    c_[t] = std::make_unique<RejectCounter>(t, log_interval_us, sink);
    g_[t] = FreshnessGuard(l.fresh);
  }
}

Reject InputValidator::finish(const std::string& type, utime_t utime, int64_t seq, bool check_age, Reject field,
                              const std::string& field_detail, utime_t now) {
  RejectCounter& c = *c_.at(type);
  FreshnessGuard& g = g_.at(type);
  const std::string pre = "seq " + std::to_string(seq) + ": ";
  if (field != Reject::None) return c.count(field, pre + field_detail, now);
  std::string d;
  FreshnessLimits fl = l_.fresh;
  if (!check_age) fl.max_age_us = -1;
  g.setLimits(fl);
  if (Reject r = g.check(utime, seq, now, &d); r != Reject::None) return c.count(r, pre + d, now);
  g.commit(seq);
  return c.count(Reject::None, "", now);
}

namespace {
Reject checkPose(const vhmmt_msgs::image_pose_t& p, double tol, std::string* d) {
  if (!finite(p.position) || !finite(p.orientation)) {
    *d = "NaN/Inf in pose";
    return Reject::NonFinite;
  }
  if (!unitQuat(p.orientation, tol, d)) return Reject::Quaternion;
  return Reject::None;
}
Reject checkDims(int w, int h, int64_t n, int64_t expected_per_pixel, int64_t have, int max_dim, std::string* d) {
  if (w <= 0 || h <= 0 || w > max_dim || h > max_dim) {
    *d = "size " + std::to_string(w) + "x" + std::to_string(h);
    return Reject::Field;
  }
  if (n != static_cast<int64_t>(w) * h * expected_per_pixel || have != n) {
    *d = "element count " + std::to_string(n) + " (have " + std::to_string(have) + ") for " + std::to_string(w) + "x" +
         std::to_string(h);
    return Reject::Field;
  }
  return Reject::None;
}
Reject checkIntrinsics(double fx, double fy, double cx, double cy, std::string* d) {
  if (!std::isfinite(fx) || !std::isfinite(fy) || !std::isfinite(cx) || !std::isfinite(cy)) {
    *d = "NaN/Inf in intrinsics";
    return Reject::NonFinite;
  }
  if (fx <= 0 || fy <= 0) {
    *d = "focal length <= 0";
    return Reject::Field;
  }
  return Reject::None;
}
}  // namespace

Reject InputValidator::check(const vhmmt_msgs::robot_state_t& m, utime_t now) {
  std::string d;
  Reject r = Reject::None;
  if (!finite(m.q) || !finite(m.dq) || !finite(m.tau_J) || !finite(m.position) || !finite(m.orientation) ||
      !finite(m.wrench_ext) || !finite(m.contact_force)) {
    d = "NaN/Inf in state";
    r = Reject::NonFinite;
  } else if (!unitQuat(m.orientation, l_.quat_tol, &d)) {
    r = Reject::Quaternion;
  } else {
    for (double q : m.q)
      if (std::abs(q) > 2.0 * M_PI) {
        d = "joint angle " + fmt(q);
        r = Reject::Field;
      }
  }
  return finish("robot_state", m.utime, m.seq, true, r, d, now);
}

Reject InputValidator::check(const vhmmt_msgs::contact_force_t& m, utime_t now) {
  std::string d;
  Reject r = Reject::None;
  if (!finite(m.force) || !finite(m.torque) || !std::isfinite(m.axial)) {
    d = "NaN/Inf in force";
    r = Reject::NonFinite;
  } else if (Eigen::Vector3d(m.force[0], m.force[1], m.force[2]).norm() > l_.max_force_n) {
    d = "force above " + fmt(l_.max_force_n) + " N";
    r = Reject::Field;
  }
  return finish("contact_force", m.utime, m.seq, true, r, d, now);
}

namespace {
Reject checkUs(const vhmmt_msgs::us_frame_t& m, const InputValidator::Limits& l, std::string* d) {
  if (Reject r = checkDims(m.width, m.height, m.num_pixels, 1, static_cast<int64_t>(m.pixels.size()), l.max_image_dim, d);
      r != Reject::None)
    return r;
  if (!finite(m.spacing) || !std::isfinite(m.contact_force)) {
    *d = "NaN/Inf in spacing or force";
    return Reject::NonFinite;
  }
  if (m.spacing[0] <= 0 || m.spacing[1] <= 0 || m.spacing[0] > l.max_pixel_spacing_m || m.spacing[1] > l.max_pixel_spacing_m) {
    *d = "pixel spacing " + fmt(m.spacing[0]) + " x " + fmt(m.spacing[1]) + " m";
    return Reject::Field;
  }
  return checkPose(m.sTi, l.quat_tol, d);
}
}  // namespace

Reject InputValidator::check(const vhmmt_msgs::us_frame_t& m, utime_t now) {
  std::string d;
  Reject r = checkUs(m, l_, &d);
  return finish("us_frame", m.utime, m.seq, true, r, d, now);
}

Reject InputValidator::check(const vhmmt_msgs::rgb_frame_t& m, utime_t now) {
  std::string d;
  Reject r = checkDims(m.width, m.height, m.num_bytes, 3, static_cast<int64_t>(m.data.size()), l_.max_image_dim, &d);
  if (r == Reject::None) r = checkIntrinsics(m.fx, m.fy, m.cx, m.cy, &d);
  if (r == Reject::None) r = checkPose(m.sTr, l_.quat_tol, &d);
  return finish("rgb_frame", m.utime, m.seq, true, r, d, now);
}

Reject InputValidator::check(const vhmmt_msgs::depth_frame_t& m, utime_t now) {
  std::string d;
  Reject r = checkDims(m.width, m.height, m.num_pixels, 1, static_cast<int64_t>(m.depth.size()), l_.max_image_dim, &d);
  if (r == Reject::None) r = checkIntrinsics(m.fx, m.fy, m.cx, m.cy, &d);
  if (r == Reject::None) r = checkPose(m.sTr, l_.quat_tol, &d);
  if (r == Reject::None)
    for (float z : m.depth)
      if (!std::isfinite(z) || z < 0.0f) {
        d = "depth value " + fmt(z);
        r = std::isfinite(z) ? Reject::Field : Reject::NonFinite;
        break;
      }
  return finish("depth_frame", m.utime, m.seq, true, r, d, now);
}

Reject InputValidator::check(const vhmmt_msgs::point_cloud_t& m, utime_t now) {
  std::string d;
  Reject r = Reject::None;
  const size_t n = static_cast<size_t>(std::max(0, m.num_points));
  if (m.num_points < 0 || m.x.size() != n || m.y.size() != n || m.z.size() != n) {
    d = "point count " + std::to_string(m.num_points);
    r = Reject::Field;
  } else if (!finite(m.x) || !finite(m.y) || !finite(m.z)) {
    d = "NaN/Inf point";
    r = Reject::NonFinite;
  }
  return finish("point_cloud", m.utime, m.seq, true, r, d, now);
}

Reject InputValidator::check(const vhmmt_msgs::sweep_frame_t& m, utime_t now) {
  std::string d;
  Reject r = Reject::None;
  if (m.index < 0 || (m.count >= 0 && m.index >= m.count)) {
    d = "index " + std::to_string(m.index) + " of " + std::to_string(m.count);
    r = Reject::Field;
  } else {
    r = checkUs(m.frame, l_, &d);
  }
  // sequence per sweep: index must increase; a new sweep_id restarts it (a negative index is
  // rejected above; INT32_MIN * 2^32 plus it would overflow: fuzz_lcm, regressions/lcm_sweep_seq_overflow)
  const int64_t seq = m.index < 0 ? 0 : static_cast<int64_t>(m.sweep_id) * (int64_t{1} << 32) + m.index;
  return finish("sweep_frame", m.utime, seq, false, r, d, now);
}

std::string InputValidator::summary() const {
  std::string s;
  for (auto& [t, c] : c_)
    if (c->accepted() || c->rejectedTotal()) s += (s.empty() ? "" : "; ") + c->summary();
  return s;
}

}  // namespace vhmmt::comm

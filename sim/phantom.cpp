#include "sim/phantom.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "comm/config.hpp"

namespace vhmmt::sim {

Eigen::Isometry3d poseFromXyzRpy(const double xyz[3], const double rpy[3]) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(rpy[2], Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(rpy[1], Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(rpy[0], Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(xyz[0], xyz[1], xyz[2]);
  return T;
}

namespace {
constexpr double kMaxTopTiltDeg = 45.0;  // beyond it the probe would not scan the top face

std::string fixed(double v, int digits) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

// The block's top face (z_p = 0, where the probe scans) faces up, and no part of the block lies
// below the board
void checkPoseInWorld(const Config& pose, const PhantomSpec& s) {
  const double tilt_deg = std::acos(std::clamp(s.wTp.linear()(2, 2), -1.0, 1.0)) * 180.0 / M_PI;
  if (tilt_deg > kMaxTopTiltDeg)
    pose.fail("rpy", "the top face (z_p = 0, where the probe scans) is tilted " + fixed(tilt_deg, 1) +
                         " deg from level (at most " + fixed(kMaxTopTiltDeg, 0) + ")");
  double z_min = std::numeric_limits<double>::infinity();
  for (double x : {-0.5, 0.5})
    for (double y : {-0.5, 0.5})
      for (double z : {-1.0, 0.0})
        z_min = std::min(z_min, (s.wTp * Eigen::Vector3d(x * s.size_m.x(), y * s.size_m.y(), z * s.size_m.z())).z());
  if (z_min < kBoardTopZ_m - 1e-3)
    pose.fail("xyz", "the block's lowest corner lies " + fixed(1e3 * (kBoardTopZ_m - z_min), 1) +
                         " mm below the board (world z = " + fixed(kBoardTopZ_m, 3) +
                         "); a level block rests on it at z = board + size_m z = " + fixed(kBoardTopZ_m + s.size_m.z(), 3) +
                         " m");
}
}  // namespace

PhantomSpec PhantomSpec::load(const std::string& path) {
  PhantomSpec s = fromConfig(Config::load(path));
  s.source = path;
  return s;
}

PhantomSpec PhantomSpec::parse(const std::string& text, const std::string& name) {
  PhantomSpec s = fromConfig(Config::parse(text, name));
  s.source = name;
  return s;
}

namespace {

/// One vessel of the phantom file: a tube (radius, wall) along a polyline inside the block that
/// stays below the scanning surface (the contact model has no opening in it).
VesselSpec vesselFromConfig(const Config& v, const PhantomSpec& s) {
  VesselSpec vs;
  vs.name = v.requireString("name");
  vs.radius_m = v.requireDouble("radius_m", 1e-4, 0.03);
  vs.wall_thickness_m = v.getDouble("wall_thickness_m", 0.0006, 0.0, 0.005);
  vs.compliance = v.getDouble("compliance", 1.0, 0.0, 1.0);
  const double outer = vs.radius_m + vs.wall_thickness_m;
  const Config cl = v.child("centerline", true);
  for (const Config& pt : cl.elements()) {
    if (pt.size() != 3) pt.fail("", "a centreline point needs 3 coordinates");
    std::vector<double> xyzv;
    for (const Config& e : pt.elements()) xyzv.push_back(e.asDouble());
    const Eigen::Vector3d p(xyzv[0], xyzv[1], xyzv[2]);
    if (!s.inside(p)) pt.fail("", "centreline point lies outside the block");
    if (p.z() + outer > 0.0)
      pt.fail("", "the vessel breaks through the top surface here: centreline " + fixed(-1e3 * p.z(), 2) +
                      " mm deep, radius + wall " + fixed(1e3 * outer, 2) + " mm (the scanning surface has no opening)");
    if (!vs.centerline.empty() && (p - vs.centerline.back()).norm() < 1e-4)
      pt.fail("", "centreline point within 0.1 mm of the one before it (a segment needs a length)");
    vs.centerline.push_back(p);
  }
  if (vs.centerline.size() < 2) v.fail("centerline", "needs at least 2 points");
  return vs;
}

}  // namespace

PhantomSpec PhantomSpec::fromConfig(const Config& c) {
  PhantomSpec s;
  s.source = c.file();
  s.name = c.getString("name", "phantom");
  auto sz = c.getVector("size_m", 3, {});
  for (int i = 0; i < 3; ++i) {
    if (sz[i] <= 0.0 || sz[i] > 2.0) c.fail("size_m", "each extent must be in (0, 2] m");
    s.size_m[i] = sz[i];
  }
  const Config pose = c.child("pose_in_world", true);
  auto xyz = pose.getVector("xyz", 3, {});
  auto rpy = pose.getVector("rpy", 3, {0, 0, 0});
  s.wTp = poseFromXyzRpy(xyz.data(), rpy.data());
  checkPoseInWorld(pose, s);

  const Config vs = c.child("vessels", true);
  for (const Config& v : vs.elements()) {
    s.vessels.push_back(vesselFromConfig(v, s));
    for (size_t i = 0; i + 1 < s.vessels.size(); ++i)
      if (s.vessels[i].name == s.vessels.back().name)
        v.fail("name", "'" + s.vessels.back().name + "' names two vessels (names must be unique)");
  }
  const Config t = c.child("tissue");
  const TissueSpec td{};  // the defaults: the struct's
  s.tissue.speed_of_sound_mps = t.getDouble("speed_of_sound_mps", td.speed_of_sound_mps, 1000.0, 2000.0);
  s.tissue.attenuation_db_per_cm_mhz = t.getDouble("attenuation_db_per_cm_mhz", td.attenuation_db_per_cm_mhz, 0.0, 5.0);
  if (t.has("scatterers_per_mm3"))  // the density is the simulator's lattice: a setting without effect is an error
    t.fail("scatterers_per_mm3", "is not a phantom setting: the simulator places one tissue-fixed scatterer per cell "
                                 "of the scenario's ultrasound.lattice_spacing_m (default 0.25 mm, 64 per mm^3); "
                                 "remove the key");
  s.tissue.background_echo = t.getDouble("background_echo", td.background_echo, 1e-3, 100.0);
  s.tissue.wall_echo = t.getDouble("wall_echo", td.wall_echo, 0.0, 100.0);
  s.tissue.lumen_echo = t.getDouble("lumen_echo", td.lumen_echo, 0.0, 100.0);
  s.tissue.vessel_compliance_pa = t.getDouble("vessel_compliance_pa", td.vessel_compliance_pa, 1.0, 1e7);
  const Config k = c.child("contact");
  const ContactSpec kd{};
  s.contact.stiffness_n_per_m = k.getDouble("stiffness_n_per_m", kd.stiffness_n_per_m, 10.0, 1e6);
  s.contact.damping_ns_per_m = k.getDouble("damping_ns_per_m", kd.damping_ns_per_m, 0.0, 1e5);
  s.contact.friction = k.getDouble("friction", kd.friction, 0.0, 2.0);
  const Config l = c.child("landmarks");
  auto sweep = l.getVector("sweep_min_x_m", 2, {-0.06, 0.06});
  if (!(sweep[0] < sweep[1])) l.fail("sweep_min_x_m", "the sweep's start must lie before its end ([start, end] with start < end)");
  s.sweep_min_x_m[0] = sweep[0];
  s.sweep_min_x_m[1] = sweep[1];
  s.view_switch_x_m = l.getDouble("view_switch_x_m", -0.03);
  c.finish();
  return s;
}

bool PhantomSpec::inside(const Eigen::Vector3d& p) const {
  return std::abs(p.x()) <= 0.5 * size_m.x() && std::abs(p.y()) <= 0.5 * size_m.y() &&
         p.z() <= 0.0 && p.z() >= -size_m.z();
}

double PhantomSpec::distanceToVessel(const Eigen::Vector3d& p, int* vessel,
                                     Eigen::Vector3d* closest) const {
  double best = std::numeric_limits<double>::infinity();
  int bi = -1;
  Eigen::Vector3d bc = Eigen::Vector3d::Zero();
  for (size_t v = 0; v < vessels.size(); ++v) {
    const auto& cl = vessels[v].centerline;
    for (size_t i = 0; i + 1 < cl.size(); ++i) {
      const Eigen::Vector3d a = cl[i], d = cl[i + 1] - cl[i];
      const double t = std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
      const Eigen::Vector3d c = a + t * d;
      const double dist = (p - c).norm();
      if (dist < best) {
        best = dist;
        bi = static_cast<int>(v);
        bc = c;
      }
    }
  }
  if (vessel) *vessel = bi;
  if (closest) *closest = bc;
  return best;
}

}  // namespace vhmmt::sim

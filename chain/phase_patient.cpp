// Patient-model phase: the depth camera's frames averaged per pixel (the camera's noise would
// thicken a 3D voxel average), back-projected through the station's sTr, cropped to a box around
// the scan area (in the scan area's own frame: a tilted phantom's top face rises out of a box
// aligned with s) and compounded into one smooth cloud in s. The arm is first moved to a pose from
// which it does not stand between the camera and the scan area: left over the phantom at the
// sweep's end pose it shadowed up to half the top face (the fixture had no surface there).
#include <cmath>
#include <cstdio>
#include <sstream>

#include "chain/phase_bytes.hpp"
#include "chain/phases.hpp"
#include "controllers/ik.hpp"
#include "expert/point_cloud_model.hpp"
#include "sim/rgbd_camera.hpp"

namespace vhmmt::chain {
using Iso = Eigen::Isometry3d;

namespace {

/// The Panda's links are cylinders of up to 6 cm radius; a sample of the joint chain stands for a
/// sphere of this radius in the occlusion test (m).
constexpr double kArmRadiusM = 0.09;

/// Half extents of the crop box (the larger of below and above on each axis of the scan frame).
Eigen::Vector3d cropHalfExtent(const PatientModelSpec& ps) { return ps.crop_below_m.cwiseMax(ps.crop_above_m); }

/// Robot points for the occlusion test: the joint chain and the probe, every 2 cm (s, m).
std::vector<Eigen::Vector3d> armSamples(const ctrl::Kinematics& kin, const ctrl::Vec7& q) {
  std::vector<Eigen::Vector3d> chain;
  const std::vector<Iso> links = kin.linkPoses(q);
  for (const Iso& T : links) chain.push_back(T.translation());
  chain.push_back((links.back() * kin.fTu()).translation());
  std::vector<Eigen::Vector3d> pts;
  for (size_t i = 1; i < chain.size(); ++i) {
    const int n = 1 + int((chain[i] - chain[i - 1]).norm() / 0.02);
    for (int k = 0; k <= n; ++k) pts.push_back(chain[i - 1] + (chain[i] - chain[i - 1]) * (double(k) / n));
  }
  return pts;
}

/// Arm samples (spheres of the links' radius) that hide part of the crop area's surface patch
/// (the plane z_a = 0 of the scan frame within the crop's half extents) from the camera at `cam_s`.
int occluders(const std::vector<Eigen::Vector3d>& arm, const Iso& sTa, const Eigen::Vector3d& half,
              const Eigen::Vector3d& cam_s) {
  const double radius = kArmRadiusM;
  const Eigen::Vector3d n = sTa.linear().col(2), c = sTa.translation();
  int hits = 0;
  for (const Eigen::Vector3d& x : arm) {
    const Eigen::Vector3d v = x - cam_s;
    const double nv = n.dot(v);
    if (std::abs(nv) < 1e-9) continue;
    const double t = n.dot(c - cam_s) / nv;  // the ray cam -> x meets the plane at cam + t v
    if (t <= 1.0) continue;                  // x lies beyond the plane: it hides nothing on it
    const Eigen::Vector3d a = sTa.inverse() * (cam_s + t * v);
    if (std::abs(a.x()) <= half.x() + radius * t && std::abs(a.y()) <= half.y() + radius * t) ++hits;
  }
  return hits;
}

/// Where the probe waits during the capture: `turn` rad around from the horizontal direction
/// away from the camera, beyond the crop box by the clearance, `height_m` above the scan area,
/// pointing down (s z is up).
Iso captureProbePose(const PatientModelSpec& ps, const Iso& sTa, const Eigen::Vector3d& cam_s, double turn,
                     double height_m) {
  Eigen::Vector3d away = sTa.translation() - cam_s;
  away.z() = 0.0;
  if (away.norm() < 1e-6) away = -sTa.translation(), away.z() = 0.0;  // camera overhead: towards the base
  if (away.norm() < 1e-6) away = Eigen::Vector3d::UnitX();
  const Eigen::Vector3d d = Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()) * away.normalized();
  const Eigen::Vector3d half = cropHalfExtent(ps);
  double reach = 0.0;  // the crop box's extent along d
  for (int i = 0; i < 3; ++i) reach += std::abs(d.dot(sTa.linear().col(i))) * half[i];
  Iso sTu = Iso::Identity();
  sTu.linear().col(0) = d;
  sTu.linear().col(2) = -Eigen::Vector3d::UnitZ();
  sTu.linear().col(1) = sTu.linear().col(2).cross(d);
  sTu.translation() = sTa.translation() + (reach + ps.capture_clearance_m) * d + height_m * Eigen::Vector3d::UnitZ();
  return sTu;
}

/// The arm's configuration for the capture: the current one if it hides nothing of the scan area,
/// else the first reachable pose of captureProbePose (turns 0, +-45, +-90, +-135, 180 deg; two
/// heights) that hides nothing; if every one does, the one that hides least (and a log line).
ctrl::Vec7 captureConfiguration(const Scenario& s, const ctrl::Kinematics& kin, const ctrl::Vec7& q_now,
                                const Iso& sTa, const Eigen::Vector3d& cam_s) {
  const PatientModelSpec& ps = s.teleop.patient;
  const Eigen::Vector3d half = cropHalfExtent(ps);
  ctrl::Vec7 best = q_now;
  int best_hits = occluders(armSamples(kin, q_now), sTa, half, cam_s);
  ctrl::IkConfig ikc = s.algorithm1.ik;
  ikc.joint_margin_rad = s.safety.joint_margin_rad;
  const ctrl::InverseKinematics ik(kin, ikc);
  for (double h : {ps.capture_height_m, 1.5 * ps.capture_height_m})
    for (int k : {0, 1, -1, 2, -2, 3, -3, 4}) {
      if (best_hits == 0) return best;
      const Iso sTf = captureProbePose(ps, sTa, cam_s, k * M_PI / 4, h) * kin.fTu().inverse();
      const ctrl::IkResult r = ik.solve(sTf, q_now, s.setupSeed());
      if (!r.success) continue;
      const int hits = occluders(armSamples(kin, r.q), sTa, half, cam_s);
      if (hits < best_hits) best = r.q, best_hits = hits;
    }
  if (best_hits > 0)
    std::fprintf(stderr, "patient model: no arm pose found that leaves the scan area in the camera's view (%d of the "
                 "arm's sample points in front of it); the cloud may have a shadow of the arm\n", best_hits);
  return best;
}

std::vector<Eigen::Vector3d> cropToScanArea(const std::vector<Eigen::Vector3d>& pts_s, const Iso& sTa,
                                            const PatientModelSpec& ps) {
  const Iso aTs = sTa.inverse();
  std::vector<Eigen::Vector3d> kept;
  for (const auto& p : pts_s) {
    const Eigen::Vector3d a = aTs * p;
    if ((a.array() >= -ps.crop_below_m.array()).all() && (a.array() <= ps.crop_above_m.array()).all())
      kept.push_back(p);
  }
  return kept;
}

/// The averaged depth frames, back-projected into s through sTr, with the arm parked for the capture.
std::vector<Eigen::Vector3d> capturePoints(const Scenario& s, Follower& rig, const Iso& sTr, const Iso& sTa) {
  const PatientModelSpec& ps = s.teleop.patient;
  sim::RgbdCameraConfig cc;
  cc.width = s.output.camera_width;
  cc.height = s.output.camera_height;
  cc.noise.seed = s.seed;
  sim::World& world = rig.world();
  double q0[7], dq0[7], still[7] = {0, 0, 0, 0, 0, 0, 0};
  world.q(q0);
  world.dq(dq0);
  const ctrl::Vec7 q = captureConfiguration(s, rig.kinematics(), Eigen::Map<const ctrl::Vec7>(q0), sTa,
                                            sTr.translation());
  world.setJointState(q.data(), still);  // parked for the capture, then back (the rig is not stepped)
  sim::RgbdCamera cam(world.model(), cc);
  sim::RgbdFrame rgbd;
  expert::DepthFrameAverager avg;
  for (int i = 0; i < ps.cloud_frames; ++i) {
    cam.capture(world.model(), world.data(), world.timeUs() + i, &rgbd);
    avg.add(rgbd.depth);
  }
  world.setJointState(q0, dq0);
  std::vector<Eigen::Vector3d> pts;
  for (const auto& p : avg.points(rgbd.intrinsics.fx, rgbd.intrinsics.fy, rgbd.intrinsics.cx, rgbd.intrinsics.cy,
                                  std::max(1, ps.cloud_frames / 2), 1, 2.0))
    if (p.allFinite() && p.z() > 0.0) pts.push_back(sTr * p);
  return pts;
}

std::vector<Eigen::Vector3d> compound(const Scenario& s, Follower& rig, const Iso& sTr, const Iso& sTa) {
  const PatientModelSpec& ps = s.teleop.patient;
  expert::CompoundingConfig ccfg;
  ccfg.voxel_size_m = ps.voxel_size_m;
  expert::PointCloudCompounder comp(ccfg);
  comp.addPoints(cropToScanArea(capturePoints(s, rig, sTr, sTa), sTa, ps));
  return comp.compounded();
}

}  // namespace

Iso scanAreaFrame(const Eigen::Vector3d& centre_s, const Eigen::Vector3d& normal_s) {
  Eigen::Vector3d z = normal_s.norm() > 1e-9 ? normal_s.normalized() : Eigen::Vector3d::UnitZ();
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - z.x() * z;
  if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitY() - z.y() * z;
  x.normalize();
  Iso sTa = Iso::Identity();
  sTa.linear().col(0) = x;
  sTa.linear().col(1) = z.cross(x);
  sTa.linear().col(2) = z;
  sTa.translation() = centre_s;
  return sTa;
}

std::string patientModelInputs(const Scenario& s, const Iso& sTr) {
  const PatientModelSpec& ps = s.teleop.patient;
  std::ostringstream in;
  in.precision(17);
  in << ps.cloud_frames << " " << ps.voxel_size_m << " " << ps.crop_below_m.transpose() << " "
     << ps.crop_above_m.transpose() << " " << ps.capture_clearance_m << " " << ps.capture_height_m << " "
     << s.output.camera_width << "x" << s.output.camera_height << " " << sTr.matrix();
  return in.str();
}

PatientModelResult patientModelPhase(const Scenario& s, Follower& rig, const Iso& sTr, const Eigen::Vector3d& scan_centre_s,
                                     const Eigen::Vector3d& scan_normal_s, const PhaseCache& cache) {
  std::ostringstream in;
  in.precision(17);
  in << patientModelInputs(s, sTr) << " " << scan_centre_s.transpose() << " " << scan_normal_s.transpose();
  double q[7];
  rig.world().q(q);
  for (double v : q) in << " " << v;
  const std::string key = phaseKey("patient_model", s, in.str());
  PatientModelResult r;
  if (auto hit = cache.get(key)) {
    try {
      ByteReader b{hit->bytes()};
      const auto n = b.get<uint64_t>();
      if (n > hit->bytes().size() / (3 * sizeof(double))) throw std::runtime_error("truncated");
      r.cloud_s.resize(n);
      for (auto& p : r.cloud_s) b.getRaw(p.data(), 3 * sizeof(double));
      r.cached = true;
      if (b.done()) return r;
    } catch (const std::runtime_error&) {
    }
    std::fprintf(stderr, "phase cache: %s: unreadable entry; running the phase again\n", cache.path(key).c_str());
    r = PatientModelResult{};
  }
  r.cloud_s = compound(s, rig, sTr, scanAreaFrame(scan_centre_s, scan_normal_s));
  Bytes b;
  b.put(static_cast<uint64_t>(r.cloud_s.size()));
  for (const auto& p : r.cloud_s)
    for (int k = 0; k < 3; ++k) b.put(p[k]);
  cache.put(key, b.b);
  return r;
}

}  // namespace vhmmt::chain

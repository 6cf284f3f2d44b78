// Patient-model phase: the depth camera's frames averaged per pixel (the camera's noise would
// thicken a 3D voxel average), back-projected through the station's sTr, cropped around the
// scan area and compounded into one smooth cloud in s.
#include <cstdio>
#include <sstream>

#include "chain/phase_bytes.hpp"
#include "chain/phases.hpp"
#include "expert/point_cloud_model.hpp"
#include "sim/rgbd_camera.hpp"

namespace vhmmt::chain {

namespace {

std::vector<Eigen::Vector3d> compound(const Scenario& s, Follower& rig, const Eigen::Isometry3d& sTr,
                                      const Eigen::Vector3d& c) {
  const PatientModelSpec& ps = s.teleop.patient;
  sim::RgbdCameraConfig cc;
  cc.width = s.output.camera_width;
  cc.height = s.output.camera_height;
  cc.noise.seed = s.seed;
  sim::World& world = rig.world();
  sim::RgbdCamera cam(world.model(), cc);
  sim::RgbdFrame rgbd;
  expert::DepthFrameAverager avg;
  for (int i = 0; i < ps.cloud_frames; ++i) {
    cam.capture(world.model(), world.data(), world.timeUs() + i, &rgbd);
    avg.add(rgbd.depth);
  }
  expert::CompoundingConfig ccfg;
  ccfg.voxel_size_m = ps.voxel_size_m;
  ccfg.use_crop = true;
  ccfg.crop_min = c - ps.crop_below_m;
  ccfg.crop_max = c + ps.crop_above_m;
  expert::PointCloudCompounder comp(ccfg);
  comp.addFrame(sTr, avg.points(rgbd.intrinsics.fx, rgbd.intrinsics.fy, rgbd.intrinsics.cx, rgbd.intrinsics.cy,
                                std::max(1, ps.cloud_frames / 2), 1, 2.0));
  return comp.compounded();
}

}  // namespace

std::string patientModelInputs(const Scenario& s, const Eigen::Isometry3d& sTr) {
  const PatientModelSpec& ps = s.teleop.patient;
  std::ostringstream in;
  in.precision(17);
  in << ps.cloud_frames << " " << ps.voxel_size_m << " " << ps.crop_below_m.transpose() << " "
     << ps.crop_above_m.transpose() << " " << s.output.camera_width << "x" << s.output.camera_height << " "
     << sTr.matrix();
  return in.str();
}

PatientModelResult patientModelPhase(const Scenario& s, Follower& rig, const Eigen::Isometry3d& sTr,
                                     const Eigen::Vector3d& scan_centre_s, const PhaseCache& cache) {
  std::ostringstream in;
  in.precision(17);
  in << patientModelInputs(s, sTr) << " " << scan_centre_s.transpose();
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
  r.cloud_s = compound(s, rig, sTr, scan_centre_s);
  Bytes b;
  b.put(static_cast<uint64_t>(r.cloud_s.size()));
  for (const auto& p : r.cloud_s)
    for (int k = 0; k < 3; ++k) b.put(p[k]);
  cache.put(key, b.b);
  return r;
}

}  // namespace vhmmt::chain

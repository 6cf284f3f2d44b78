// Hand-eye calibration phase: the robot is placed at random still poses (calibration is static),
// the colour stream is rendered at full resolution and the known ArUco markers (fTai) are
// detected; sTr is solved (separable solution + reprojection refinement).
#include <cstdio>
#include <random>
#include <sstream>

#include "chain/phase_bytes.hpp"
#include "chain/phases.hpp"
#include "expert/calibration.hpp"
#include "sim/markers.hpp"
#include "sim/rgbd_camera.hpp"

namespace vhmmt::chain {

namespace {

ctrl::Vec7 randomCalibrationPose(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  ctrl::Vec7 q;
  q << 0.4 * u(rng), 0.1 + 0.25 * u(rng), 0.3 * u(rng), -2.1 + 0.3 * u(rng), 0.3 * u(rng), 2.1 + 0.3 * u(rng),
      0.785 + 1.2 * u(rng);
  return q;
}

CalibrationResult calibrate(const Scenario& s, const Models& m, const std::string& out_dir) {
  const CalibrationSpec& cs = s.teleop.calibration;
  RigOptions ro = markerRig(out_dir, "");
  ro.initial_q = s.initial_q;  // the robot is placed at each view anyway
  Follower rig(s, m, ro);
  sim::World& world = rig.world();
  const int cam_id = mj_name2id(world.model(), mjOBJ_CAMERA, "rgbd");
  sim::RgbdCameraConfig cc;
  cc.width = cs.width;
  cc.height = cs.height;
  sim::RgbdCamera cam(world.model(), cc);
  const auto K = expert::CameraIntrinsics::fromFovy(world.model()->cam_fovy[cam_id] * M_PI / 180.0, cs.width, cs.height);
  std::vector<expert::MarkerModel> markers;
  for (const auto& p : sim::defaultRobotMarkers()) markers.push_back({p.id, p.body, p.size_m, p.bodyTa});
  expert::HandEyeCalibrator hec(*m.kin, markers, K);
  std::mt19937_64 rng(s.seed);
  const double dq0[7] = {0, 0, 0, 0, 0, 0, 0};
  sim::RgbdFrame frame;
  CalibrationResult r;
  for (int view = 0; view < cs.views; ++view) {
    const ctrl::Vec7 q = randomCalibrationPose(rng);
    world.setJointState(q.data(), dq0);
    cam.capture(world.model(), world.data(), world.timeUs(), &frame, true, false);
    r.markers_used += hec.addView(frame.rgb, q);
  }
  if (r.markers_used < cs.min_detections)
    throw std::runtime_error("hand-eye calibration: markers were detected only " + std::to_string(r.markers_used) +
                             " times (teleop.calibration.min_detections = " + std::to_string(cs.min_detections) + ")");
  r.sTr_estimate = hec.solve(true).sTr;
  return r;
}

}  // namespace

CalibrationResult calibrationPhase(const Scenario& s, const Models& m, const std::string& out_dir,
                                   const PhaseCache& cache) {
  const CalibrationSpec& cs = s.teleop.calibration;
  std::ostringstream in;
  in << cs.views << " " << cs.width << " " << cs.height << " " << cs.min_detections;
  const std::string key = phaseKey("calibration", s, in.str());
  if (auto hit = cache.get(key)) {
    try {
      ByteReader b{hit->bytes()};
      CalibrationResult r;
      r.sTr_estimate = b.getIso();
      r.markers_used = b.get<int>();
      r.cached = true;
      if (b.done()) return r;
    } catch (const std::runtime_error&) {
    }
    std::fprintf(stderr, "phase cache: %s: unreadable entry; running the phase again\n", cache.path(key).c_str());
  }
  CalibrationResult r = calibrate(s, m, out_dir);
  Bytes b;
  b.putIso(r.sTr_estimate);
  b.put(r.markers_used);
  cache.put(key, b.b);
  return r;
}

}  // namespace vhmmt::chain

#include "chain/prepare.hpp"

#include <chrono>
#include <filesystem>

#include "sim/rgbd_camera.hpp"

namespace vhmmt::chain {
using Clock_ = std::chrono::steady_clock;
using Iso = Eigen::Isometry3d;

Scenario setupScenario(const Scenario& s) {
  Scenario x = s;
  x.seed = s.setupSeed();
  return x;
}

PreparedChain prepareChain(const Scenario& s, const std::string& out_dir, const PhaseCache& cache, bool expert_side) {
  PreparedChain p;
  const Scenario setup = setupScenario(s);
  p.models = Models::load(s);
  const TeleopSpec& T = s.teleop;
  auto lap = [&p, t = Clock_::now()](const char* what) mutable {
    const auto now = Clock_::now();
    p.wall_s[what] = std::chrono::duration<double>(now - t).count();
    t = now;
  };
  p.calib = calibrationPhase(setup, p.models, out_dir, cache);
  lap("calibration");
  expert::CalibrationErrorConfig ce;
  ce.sTr_translation_mm = T.calibration.sTr_error_mm;
  ce.sTr_rotation_deg = T.calibration.sTr_error_deg;
  ce.fTu_translation_mm = T.calibration.fTu_error_mm;
  ce.fTu_rotation_deg = T.calibration.fTu_error_deg;
  ce.seed = s.seed;
  p.expert.cal = expert::injectCalibrationError({p.calib.sTr_estimate, p.models.kin->fTu()}, ce);
  p.expert.kin = p.models.kin;
  // the expert side needs the compounded volume; a cached one spares reading the sweep's frames
  const std::string vol_key = sweepVolumeKey(setup, p.calib, p.expert.cal.sTr);
  SweepVolumeResult vol;
  if (expert_side) vol = cachedSweepVolume(vol_key, cache, &p.sweep);
  if (!vol.volume) {
    p.sweep = sweepPhase(setup, p.models, out_dir, cache);
    vol.scan_centre_s = scanCentre(p.sweep.frames);
    vol.scan_normal_s = scanNormal(p.sweep.frames);
  }
  p.volume_cached = vol.cached;
  lap("sweep");
  RigOptions ro = markerRig(out_dir, "scene.xml");
  ro.initial_q = p.sweep.q_end;
  p.rig = std::make_unique<Follower>(s, p.models, ro);
  // the truth, for the summary's calibration error only
  const sim::World& w = p.rig->world();
  const int cam = mj_name2id(w.model(), mjOBJ_CAMERA, sim::RgbdCameraConfig{}.camera_name.c_str());
  if (cam < 0) throw std::runtime_error("the teleoperation rig's model has no camera 'rgbd'");
  p.sTr_true = p.rig->sTw() * sim::cameraWTr(w.data(), cam);  // the pose only: no renderer
  lap("teleop_rig");
  if (!expert_side) return p;
  // the scan area's surface: the mean probe-face pose over the sweep (expert-side data)
  p.patient = patientModelPhase(setup, *p.rig, p.expert.cal.sTr, vol.scan_centre_s, vol.scan_normal_s, cache);
  p.expert.pcm = std::make_shared<expert::PointCloudModel>();
  p.expert.pcm->build(p.patient.cloud_s);
  lap("patient_model");
  // compounded after the patient model: its surface sets each frame's indentation
  if (!vol.volume) vol = compoundSweepVolume(setup, p.sweep, p.expert.pcm.get(), vol_key, cache);
  p.expert.volume = vol.volume;
  const sim::UltrasoundConfig& u = s.ultrasound;
  p.expert.probe = expert::ImageGeometry::centred(u.lateral_px, u.axial_px, u.width_m / u.lateral_px,
                                                  u.depth_m / u.axial_px);
  lap("sweep_volume");
  return p;
}

OperatorContext operatorContext(const Scenario& s, const PreparedChain& p) {
  OperatorContext ctx;
  ctx.sTp_script = p.rig->sTw() * p.models.phantom->wTp;
  ctx.phantom_path = s.phantom_path;
  ctx.seed = s.seed;
  return ctx;
}

expert::RecorderConfig consoleRecorderConfig(const Scenario& s, const std::string& out_dir) {
  expert::RecorderConfig rc;
  rc.dir = (std::filesystem::path(out_dir) / "console").string();
  rc.png_every = s.output.frames ? s.teleop.expert.console_png_every : 0;
  rc.fps = s.teleop.expert.console_hz;
  rc.video_name = s.output.video ? "console.mp4" : "";
  return rc;
}

}  // namespace vhmmt::chain

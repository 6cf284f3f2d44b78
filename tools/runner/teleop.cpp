#include "tools/runner/teleop.hpp"

#include <nlohmann/json.hpp>

#include <chrono>
#include <deque>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <random>
#include <opencv2/imgproc.hpp>

#include "comm/channels.hpp"
#include "comm/lcm_log.hpp"
#include "comm/link.hpp"
#include "comm/validate.hpp"
#include "expert/calibration.hpp"
#include "expert/console.hpp"
#include "expert/haptic_device.hpp"
#include "expert/image_metrics.hpp"
#include "expert/point_cloud_model.hpp"
#include "expert/reslice.hpp"
#include "expert/sweep_volume.hpp"
#include "expert/teleop_fsm.hpp"
#include "expert/virtual_fixture.hpp"
#include "sim/markers.hpp"
#include "sim/rgbd_camera.hpp"
#include "sim/ultrasound.hpp"
#include "tools/runner/follower.hpp"
#include "tools/runner/messages.hpp"
#include "tools/runner/output.hpp"
#include "vhmmt_msgs/goal_pose_t.hpp"
#include "vhmmt_msgs/rgb_frame_t.hpp"
#include "vhmmt_msgs/sweep_frame_t.hpp"
#include "vhmmt_msgs/robot_state_t.hpp"
#include "vhmmt_msgs/us_frame_t.hpp"

namespace vhmmt::runner {
namespace fs = std::filesystem;
using Iso = Eigen::Isometry3d;

namespace {

double blurredNcc(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask, double sigma) {
  cv::Mat fa, fb;
  cv::GaussianBlur(a, fa, cv::Size(), sigma);
  cv::GaussianBlur(b, fb, cv::Size(), sigma);
  return expert::normalizedCrossCorrelation(fa, fb, mask);
}

}  // namespace

TeleopSummary runTeleop(const Scenario& scen, const std::string& out_dir, const Progress& progress) {
  const auto wall0 = std::chrono::steady_clock::now();
  const TeleopSpec& T = scen.teleop;
  fs::create_directories(out_dir);
  const std::string frames_dir = (fs::path(out_dir) / "frames").string();
  fs::create_directories(frames_dir);

  // ---- the sweep path: transverse passes along x at each y, pressing at the sweep force ----
  Scenario s = scen;
  s.waypoints.clear();
  double t = 0.0;
  const double rz = M_PI / 2;  // transverse: the array across the vessels
  for (double y : T.sweep_lines_y_m) {
    auto add = [&](double dt, double x, double z, double f) {
      t += dt;
      s.waypoints.push_back({s.waypoints.empty() ? 0.0 : t, Eigen::Vector3d(x, y, z), Eigen::Vector3d(0, 0, rz), f});
    };
    add(0.0, T.sweep_x_m[0], 0.02, 0.0);
    add(1.5, T.sweep_x_m[0], -0.001, T.sweep_force_n);
    add(1.0, T.sweep_x_m[0], -0.001, T.sweep_force_n);
    add(T.sweep_duration_s, T.sweep_x_m[1], -0.001, T.sweep_force_n);
    add(1.0, T.sweep_x_m[1], 0.02, 0.0);
  }
  const double sweep_end_s = t + 0.5;
  // goals cross the link: they are one delay old when they arrive
  for (ctrl::SafetyConfig* sc : {&s.algorithm1.safety, &s.cartesian.safety})
    sc->goal_max_age_s = std::max(sc->goal_max_age_s, T.delay_s + 3 * T.jitter_s + 0.25);

  // ArUco markers on the robot in known poses (fTai), for the hand-eye calibration
  const auto placements = sim::defaultRobotMarkers();
  Follower f(s, out_dir, [&](sim::WorldConfig& wc) {
    sim::addMarkersTo(wc, sim::buildMarkerAssets(placements, (fs::path(out_dir) / "markers").string()));
  });
  sim::World& world = f.world();
  const ctrl::Kinematics& kin = f.kinematics();
  const Iso sTw = world.wTs().inverse();
  const Iso fTu_true = kin.fTu();
  sim::UltrasoundSimulator us(world.phantom());
  sim::UltrasoundFrame usf;
  TeleopSummary out;
  uint64_t j_lcm_events = 0;
  RunSummary& sum = out.run;
  const utime_t dt = fromSeconds(1.0 / s.rates.control_hz);
  // true on the control tick at which a task at `hz` is due (any rate, not only divisors of 1 kHz)
  auto every = [dt](utime_t now, double hz) {
    if (hz <= 0) return false;
    const auto k = [hz](utime_t t) { return static_cast<int64_t>(std::floor(toSeconds(t) * hz + 1e-9)); };
    return k(now) != k(now - dt);
  };

  // ---- phase 0: hand-eye calibration from rendered marker views at still robot poses (the
  // robot is placed at each pose: calibration is static), then back to the start pose ----
  const int cam_id = mj_name2id(world.model(), mjOBJ_CAMERA, "rgbd");
  sim::RgbdCameraConfig calib_cc;
  calib_cc.width = 1280;  // the colour stream is calibrated at full resolution
  calib_cc.height = 960;
  sim::RgbdCamera calib_cam(world.model(), calib_cc);
  const auto K_cal = expert::CameraIntrinsics::fromFovy(world.model()->cam_fovy[cam_id] * M_PI / 180.0, 1280, 960);
  std::vector<expert::MarkerModel> marker_models;
  for (const auto& p : placements) marker_models.push_back({p.id, p.body, p.size_m, p.bodyTa});
  expert::HandEyeCalibrator hec(kin, marker_models, K_cal);
  {
    double q0[7], dq0[7] = {0, 0, 0, 0, 0, 0, 0};
    world.q(q0);
    std::mt19937_64 rng(s.seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    sim::RgbdFrame cf;
    for (int view = 0; view < T.calibration_views; ++view) {
      ctrl::Vec7 q;
      q << 0.4 * u(rng), 0.1 + 0.25 * u(rng), 0.3 * u(rng), -2.1 + 0.3 * u(rng), 0.3 * u(rng), 2.1 + 0.3 * u(rng),
          0.785 + 1.2 * u(rng);
      world.setJointState(q.data(), dq0);
      calib_cam.capture(world.model(), world.data(), world.timeUs(), &cf, true, false);
      out.calibration_markers_used += hec.addView(cf.rgb, q);
    }
    world.setJointState(q0, dq0);
  }
  if (out.calibration_markers_used < 6)
    throw std::runtime_error("hand-eye calibration: markers were detected only " + std::to_string(out.calibration_markers_used) + " times");
  const expert::HandEyeResult he = hec.solve(true);

  // ---- the link (memq:// pair, delay on the simulated clock) ----
  SimClock clock;
  clock.set(world.timeUs());
  comm::LinkParams lp;
  lp.delay_us = fromSeconds(T.delay_s);
  lp.jitter_us = fromSeconds(T.jitter_s);
  lp.loss = T.loss;
  comm::LockstepLink link(comm::LinkConfig::symmetric(lp), s.seed, clock);

  // every message that crosses the link, as lcm-logger writes it (lcm-logplayer replays it):
  // expert-side channels at send, follower-side channels at delivery to the expert
  std::unique_ptr<comm::LogRecorder> lcm_log;
  if (s.write_lcm_log) {
    lcm_log = std::make_unique<comm::LogRecorder>((fs::path(out_dir) / "run.lcm").string(), ".*", &clock);
    lcm_log->attach(link.expert());
  }

  // the expert receives the sweep over the link and validates every frame
  std::vector<expert::PosedImage> sweep;
  comm::InputValidator::Limits il;
  il.fresh.expected_delay_us = fromSeconds(T.delay_s);
  il.fresh.max_age_us = fromSeconds(3 * T.jitter_s + 0.25);
  comm::InputValidator iv(il);
  bool sweep_complete = false;
  link.expert().subscribe<vhmmt_msgs::sweep_frame_t>(comm::ch::kSweepFrame, [&](const std::string&, const vhmmt_msgs::sweep_frame_t& m, utime_t) {
    if (iv.check(m, clock.now()) != comm::Reject::None) return;
    expert::PosedImage pi;
    pi.image = cv::Mat(m.frame.height, m.frame.width, CV_8UC1, const_cast<uint8_t*>(m.frame.pixels.data())).clone();
    pi.sTu = getPose(m.frame.sTi.position, m.frame.sTi.orientation);
    pi.spacing_lateral_m = m.frame.spacing[0];
    pi.spacing_axial_m = m.frame.spacing[1];
    pi.utime = m.frame.utime;
    sweep.push_back(pi);
    sweep_complete = sweep_complete || m.last;
  });

  // ---- phase 1 (follower): the autonomous sweep, frames posed by kinematics + fTu ----
  ForceLoop fl{s.force_gain_m_per_ns, s.max_press_depth_m};
  double force_target = 0.0;
  vhmmt_msgs::sweep_frame_t swm;
  int32_t sweep_sent = 0;
  utime_t sweep_stop = fromSeconds(sweep_end_s);
  for (utime_t now = 0; now < sweep_stop + fromSeconds(T.delay_s + 3 * T.jitter_s) + 200000 && !sweep_complete; now += dt) {
    clock.set(now);
    const bool sweeping = now < sweep_stop;
    if (every(now, s.rates.goal_hz)) {
      Iso pTu = scriptedProbePose(s.waypoints, toSeconds(now), &force_target);
      pTu.translation().z() -= fl.update(force_target, world.contact().normal_force_n, 1.0 / s.rates.goal_hz);
      f.submitGoal(now, sTw * world.phantomPose() * pTu * fTu_true.inverse());
    }
    if (!f.step()) throw std::runtime_error("sweep stopped by a reflex: " + f.reflex());
    const utime_t tn = now + dt;
    if (sweeping && force_target > 0.0 && world.contact().coupled_fraction > 0.99 && every(tn, T.sweep_hz)) {
      us.simulate(sim::ultrasoundInputFromWorld(world, sweep_sent), &usf);
      // posed by the follower's kinematics and probe calibration
      fillUsFrame(swm.frame, usf, f.robot().lastState().sTf() * fTu_true, tn, sweep_sent + 1);
      swm.utime = tn;
      swm.sweep_id = 1;
      swm.index = sweep_sent++;
      swm.count = -1;
      swm.last = false;
      link.follower().publish(comm::ch::kSweepFrame, swm);
    }
    if (now + dt >= sweep_stop && now < sweep_stop && sweep_sent > 0) {
      swm.utime = tn;  // the end marker: the last frame once more, flagged last
      swm.index = sweep_sent;
      swm.count = sweep_sent + 1;
      swm.last = true;
      link.follower().publish(comm::ch::kSweepFrame, swm);
    }
    link.pump();
  }
  out.sweep_frames = sweep.size();
  if (sweep.size() < 10) throw std::runtime_error("the autonomous sweep recorded only " + std::to_string(sweep.size()) + " frames");
  if (progress) progress(0.05);

  // ---- calibration (expert station's view): hand-eye sTr and probe fTu, with injected error ----
  sim::RgbdCameraConfig cc;
  cc.width = s.camera_width;
  cc.height = s.camera_height;
  cc.noise.seed = s.seed;
  sim::RgbdCamera cam(world.model(), cc);
  sim::RgbdFrame rgbd;
  cam.capture(world.model(), world.data(), world.timeUs(), &rgbd);
  const Iso sTr_true = sTw * rgbd.wTr;
  // the station's calibration: the hand-eye estimate and the probe model fTu, plus any error
  // injected on purpose for a study
  expert::StationCalibration estimate{he.sTr, fTu_true};
  expert::CalibrationErrorConfig ce;
  ce.sTr_translation_mm = T.sTr_error_mm;
  ce.sTr_rotation_deg = T.sTr_error_deg;
  ce.fTu_translation_mm = T.fTu_error_mm;
  ce.fTu_rotation_deg = T.fTu_error_deg;
  ce.seed = s.seed;
  const expert::StationCalibration cal = expert::injectCalibrationError(estimate, ce);
  const expert::PoseError cal_err = expert::poseError(cal.sTr, sTr_true);
  const expert::PoseError he_err = expert::poseError(he.sTr, sTr_true);
  out.handeye_error_mm = he_err.translation_mm;
  out.handeye_error_deg = he_err.rotation_deg;
  out.calibration_error_mm = cal_err.translation_mm;
  out.calibration_error_deg = cal_err.rotation_deg;

  // ---- expert: sweep volume and point-cloud model (probe lifted clear of the phantom) ----
  expert::SweepVolume vol = expert::SweepVolume::fromSweep(sweep, 0.0003, 0.002);
  if (s.write_frames) vol.saveNrrd((fs::path(out_dir) / "sweep.nrrd").string());
  expert::CompoundingConfig ccfg;
  ccfg.use_crop = true;
  const Iso sTp = sTw * world.phantomPose();
  const Eigen::Vector3d ph_c = sTp.translation();
  ccfg.crop_min = ph_c - Eigen::Vector3d(0.12, 0.10, 0.07);
  ccfg.crop_max = ph_c + Eigen::Vector3d(0.12, 0.10, 0.02);
  expert::PointCloudCompounder comp(ccfg);
  // average the depth per pixel first (the camera's noise would thicken a 3D voxel average)
  expert::DepthFrameAverager avg;
  for (int i = 0; i < T.cloud_frames; ++i) {
    cam.capture(world.model(), world.data(), world.timeUs() + i, &rgbd);
    avg.add(rgbd.depth);
  }
  comp.addFrame(cal.sTr, avg.points(rgbd.intrinsics.fx, rgbd.intrinsics.fy, rgbd.intrinsics.cx, rgbd.intrinsics.cy,
                                   std::max(1, T.cloud_frames / 2), 1, 2.0));
  std::vector<Eigen::Vector3d> cloud = comp.compounded();
  auto pcm = std::make_shared<expert::PointCloudModel>();
  pcm->build(cloud);
  expert::VirtualFixtureConfig vfc;
  vfc.n_neighbors = 32;  // camera clouds are sparse at this range
  vfc.search_radius_m = 0.012;
  expert::VirtualFixture fixture(pcm, vfc);

  // follower side: validate goals, hand them to Algorithm 1
  comm::GoalLimits gl;
  gl.fresh.expected_delay_us = fromSeconds(T.delay_s);
  gl.fresh.max_age_us = fromSeconds(3 * T.jitter_s + 0.25);
  comm::GoalValidator gv(gl);
  {
    const Iso sTf0 = f.robot().lastState().sTf();
    const Eigen::Quaterniond q0(sTf0.linear());
    gv.setReference(sTf0.translation(), Eigen::Vector4d(q0.w(), q0.x(), q0.y(), q0.z()), clock.now());
  }
  Iso last_goal_sTf = f.robot().lastState().sTf();
  bool follower_has_goal = false;
  link.follower().subscribe<vhmmt_msgs::goal_pose_t>(comm::ch::kGoalPose, [&](const std::string&, const vhmmt_msgs::goal_pose_t& g, utime_t) {
    if (gv.check(g, clock.now()) != comm::Reject::None) return;
    last_goal_sTf = getPose(g.position, g.orientation);
    follower_has_goal = true;
    if (!g.clutch) f.submitGoal(g.utime, last_goal_sTf);
  });
  // expert side: the latest delayed state, live frame and RGB frame
  bool have_state = false;
  Iso sTf_meas = Iso::Identity();
  ctrl::Vec7 q_meas = ctrl::Vec7::Zero();
  double force_meas = 0.0;
  cv::Mat live_us, live_rgb;
  utime_t live_us_time = 0;
  link.expert().subscribe<vhmmt_msgs::robot_state_t>(comm::ch::kRobotState, [&](const std::string&, const vhmmt_msgs::robot_state_t& m, utime_t) {
    if (iv.check(m, clock.now()) != comm::Reject::None) return;
    sTf_meas = getPose(m.position, m.orientation);
    for (int i = 0; i < 7; ++i) q_meas[i] = m.q[i];
    force_meas = Eigen::Vector3d(m.contact_force[0], m.contact_force[1], m.contact_force[2]).norm();
    have_state = true;
  });
  link.expert().subscribe<vhmmt_msgs::us_frame_t>(comm::ch::kUsFrame, [&](const std::string&, const vhmmt_msgs::us_frame_t& m, utime_t) {
    if (iv.check(m, clock.now()) != comm::Reject::None) return;
    live_us = cv::Mat(m.height, m.width, CV_8UC1, const_cast<uint8_t*>(m.pixels.data())).clone();
    live_us_time = m.utime;
    // integrate the live frame into the sweep (the paper keeps the model up to date)
    expert::PosedImage pi;
    pi.image = live_us;
    pi.sTu = getPose(m.sTi.position, m.sTi.orientation);
    pi.spacing_lateral_m = m.spacing[0];
    pi.spacing_axial_m = m.spacing[1];
    pi.utime = m.utime;
    if (m.contact_force > 0.5) vol.integrateLive(pi);
  });
  link.expert().subscribe<vhmmt_msgs::rgb_frame_t>(comm::ch::kRgbFrame, [&](const std::string&, const vhmmt_msgs::rgb_frame_t& m, utime_t) {
    if (iv.check(m, clock.now()) != comm::Reject::None) return;
    live_rgb = cv::Mat(m.height, m.width, CV_8UC3, const_cast<uint8_t*>(m.data.data())).clone();
  });

  // ---- expert station: device, hand, FSM, console ----
  expert::TeleopMapping mapping(cal.sTr, cal.fTu);
  expert::TeleopFsm fsm(mapping);
  expert::HapticDevice dev;
  dev.reset(Iso::Identity(), clock.now());
  expert::ExpertConsole console;
  expert::RecorderConfig rcfg;
  rcfg.dir = (fs::path(out_dir) / "console").string();
  rcfg.png_every = T.console_png_every;
  rcfg.fps = T.console_hz;
  rcfg.video_name = s.write_video ? "console.mp4" : "";
  expert::ConsoleRecorder rec(rcfg);
  cv::Mat1b preview, preview_mask;
  cv::Mat preview_m, preview_mask_m;
  const expert::ImageGeometry geom = expert::ImageGeometry::defaultProbe();
  double ncc_sum = 0, ncc_raw_sum = 0, cov_sum = 0;
  uint64_t ncc_n = 0, seq = 0, state_seq = 0, us_seq = 0, rgb_seq = 0;
  std::deque<std::pair<utime_t, Iso>> commanded;  // for command-tracking error
  double sq_track = 0;
  uint64_t n_track = 0;
  const utime_t t0 = world.timeUs();
  const utime_t t_end = t0 + fromSeconds(T.duration_s);
  const double align_s = 1.0;  // the operator aligns the stylus, then follows the waypoints
  const Iso wTp_model = world.phantomPose();  // the expert's model places the phantom here
  int last_decile = -1;
  vhmmt_msgs::us_frame_t usm;
  vhmmt_msgs::rgb_frame_t rgbm;
  vhmmt_msgs::robot_state_t rsm;

  for (utime_t now = t0; now < t_end; now += dt) {
    clock.set(now);
    const double tt = toSeconds(now - t0);
    // -- expert: operator's hand target
    expert::HandTarget target;
    if (fsm.state() == expert::TeleopState::Idle && have_state) fsm.start(now);
    if (fsm.state() == expert::TeleopState::Teleoperation) {
      double ft;
      Iso pTu = scriptedProbePose(T.operator_waypoints, std::max(0.0, tt - align_s), &ft);
      pTu.translation().z() -= (pTu.translation().z() < 0.002 ? T.press_depth_m : 0.0);
      const Iso sTu_target = sTw * wTp_model * pTu;
      const Iso mTh = (fsm.mapping().T_off() * cal.sTr).inverse() * sTu_target;
      target.position_m = mTh.translation();
      target.orientation = Eigen::Quaterniond(mTh.linear());
    } else {
      // alignment: hold the stylus at the workspace centre, oriented like the follower's probe
      const Iso want = cal.sTr.inverse() * sTf_meas * cal.fTu;
      target.position_m = Eigen::Vector3d::Zero();
      target.orientation = Eigen::Quaterniond(want.linear());
    }
    // -- expert: haptics at 1 kHz
    Eigen::Vector3d f_m = Eigen::Vector3d::Zero();
    const Iso mTh_now = dev.state().mTh;
    if (fsm.state() == expert::TeleopState::Teleoperation) {
      const Iso sTu_cmd = fsm.mapping().T_off() * cal.sTr * mTh_now;
      const Eigen::Vector3d v_s = (fsm.mapping().T_off() * cal.sTr).linear() * dev.state().velocity_mps;
      const expert::FixtureOutput fo = fixture.update(sTu_cmd.translation(), v_s);
      f_m = (fsm.mapping().T_off() * cal.sTr).linear().transpose() * fo.force_n;
      out.haptic_force_max_n = std::max(out.haptic_force_max_n, fo.force_n.norm());
    } else {
      fixture.reset((fsm.mapping().T_off() * cal.sTr * mTh_now).translation());
    }
    dev.step(target, f_m);
    // -- expert: FSM and goals
    expert::TeleopInput tin;
    tin.utime = now;
    tin.mTh = dev.state().mTh;
    tin.buttons = dev.state().buttons;
    tin.sTf_measured = sTf_meas;
    tin.robot_state_valid = have_state;
    const expert::TeleopOutput to = fsm.step(tin);
    if (to.send_goal && every(now, T.goal_hz)) {
      vhmmt_msgs::goal_pose_t g{};
      g.utime = now;
      g.seq = static_cast<int64_t>(++seq);
      putPose(to.sTf_goal, g.position, g.orientation);
      g.clutch = to.clutch;
      g.mode = static_cast<int8_t>(to.state);
      g.buttons = static_cast<int32_t>(dev.state().buttons);
      g.contact_force = f_m.norm();
      link.expert().publish(comm::ch::kGoalPose, g);
      commanded.emplace_back(now, to.sTf_goal);
      ++out.goals_sent;
    }
    link.pump();
    // -- follower: hold the start pose until goals arrive, then Algorithm 1 on them
    if (!follower_has_goal && every(now, s.rates.goal_hz)) f.submitGoal(now, last_goal_sTf);
    if (!f.step()) {
      sum.reflex = f.reflex();
      break;
    }
    ++sum.control_cycles;
    const utime_t tn = now + dt;
    const sim::ContactState& c = world.contact();
    sum.max_contact_force_n = std::max(sum.max_contact_force_n, c.normal_force_n);
    sum.max_indentation_m = std::max(sum.max_indentation_m, c.indentation_m);
    // follower -> expert streams
    if (every(tn, T.state_hz)) {
      const auto& st = f.robot().lastState();
      fillRobotState(rsm, st, tn, static_cast<int64_t>(++state_seq), static_cast<int64_t>(gv.counter().total()));
      link.follower().publish(comm::ch::kRobotState, rsm);
      // command tracking: the follower's probe vs what the expert commanded one delay earlier
      const utime_t want = tn - fromSeconds(T.delay_s);
      while (commanded.size() > 1 && commanded[1].first <= want) commanded.pop_front();
      if (!commanded.empty() && commanded.front().first <= want && fsm.state() == expert::TeleopState::Teleoperation) {
        const double e = ((st.sTf() * fTu_true).translation() - (commanded.front().second * fTu_true).translation()).norm();
        sq_track += e * e;
        ++n_track;
      }
    }
    if (every(tn, T.live_us_hz)) {
      us.simulate(sim::ultrasoundInputFromWorld(world, us_seq), &usf);
      fillUsFrame(usm, usf, f.robot().lastState().sTf() * fTu_true, tn, static_cast<int64_t>(++us_seq));
      link.follower().publish(comm::ch::kUsFrame, usm);
      ++sum.ultrasound_frames;
    }
    if (every(tn, T.rgb_hz)) {
      cam.capture(world.model(), world.data(), tn, &rgbd, true, false);
      cv::Mat bgr;
      cv::cvtColor(rgbd.rgb, bgr, cv::COLOR_RGB2BGR);
      rgbm.utime = tn;
      rgbm.seq = static_cast<int64_t>(++rgb_seq);
      rgbm.fx = rgbd.intrinsics.fx;
      rgbm.fy = rgbd.intrinsics.fy;
      rgbm.cx = rgbd.intrinsics.cx;
      rgbm.cy = rgbd.intrinsics.cy;
      putPose(cal.sTr, rgbm.sTr.position, rgbm.sTr.orientation);
      rgbm.width = bgr.cols;
      rgbm.height = bgr.rows;
      rgbm.num_bytes = static_cast<int32_t>(bgr.total() * 3);
      rgbm.data.assign(bgr.data, bgr.data + rgbm.num_bytes);
      link.follower().publish(comm::ch::kRgbFrame, rgbm);
      ++sum.rgbd_frames;
    }
    link.pump();
    // -- expert console
    if (every(tn, T.console_hz)) {
      const Iso sTu_cmd = fsm.mapping().T_off() * cal.sTr * dev.state().mTh;
      const double cov = expert::reslice(vol, sTu_cmd, geom, preview, preview_mask);
      // the true image at the commanded pose (what the probe would see there now)
      sim::UltrasoundInput in = sim::ultrasoundInputFromWorld(world, 0);
      in.wTu = world.wTs() * sTu_cmd;
      if (fsm.state() == expert::TeleopState::Teleoperation && cov > 0.5 && c.in_contact) {
        const cv::Mat truth = us.simulate(in).image;
        ncc_sum += blurredNcc(preview, truth, preview_mask, 4.0);
        ncc_raw_sum += expert::normalizedCrossCorrelation(preview, truth, preview_mask);
        cov_sum += cov;
        ++ncc_n;
      }
      expert::ConsoleInput ci;
      ci.mode = T.mode == "mmt" ? expert::ConsoleMode::kMMT : expert::ConsoleMode::kVHMMT;
      ci.time_s = toSeconds(tn);
      ci.delay_s = T.delay_s;
      ci.force_n = f_m.norm();
      ci.measured_force_n = force_meas;
      ci.state = expert::toString(fsm.state());
      preview_m = preview;
      preview_mask_m = preview_mask;
      ci.preview = &preview_m;
      ci.preview_mask = &preview_mask_m;
      ci.preview_coverage = cov;
      if (!live_us.empty()) {
        ci.live_us = &live_us;
        ci.live_us_age_s = toSeconds(tn - live_us_time);
      }
      if (!live_rgb.empty()) ci.rgb = &live_rgb;
      ci.points_s = &pcm->points();
      for (const auto& P : kin.linkPoses(q_meas)) ci.robot_measured_s.push_back(P.translation());
      ci.has_probe = true;
      ci.probe_sTu = sTu_cmd;
      ci.sweep_box = &vol.grid();
      rec.write(console.compose(ci));
      ++out.console_frames;
    }
    const int decile = static_cast<int>(10.0 * (tt / T.duration_s));
    if (progress && decile != last_decile) {
      progress(0.05 + 0.95 * tt / T.duration_s);
      last_decile = decile;
    }
  }
  rec.close();
  if (lcm_log) {
    j_lcm_events = lcm_log->events();
    lcm_log->close();
  }
  if (s.write_frames) sim::savePly((fs::path(out_dir) / "cloud.ply").string(), [&] {
    std::vector<Eigen::Vector3f> v;
    for (const auto& p : cloud) v.push_back(p.cast<float>());
    return v;
  }(), {}, true, "follower robot base frame s");

  out.preview_ncc_mean = ncc_n ? ncc_sum / ncc_n : 0.0;
  out.preview_ncc_raw_mean = ncc_n ? ncc_raw_sum / ncc_n : 0.0;
  out.preview_coverage_mean = ncc_n ? cov_sum / ncc_n : 0.0;
  out.command_tracking_rms_m = n_track ? std::sqrt(sq_track / n_track) : 0.0;
  out.goals_rejected = gv.counter().total();
  out.measured_delay_e2f_s = 1e-6 * link.statsE2F().meanDelayUs();
  out.measured_delay_f2e_s = 1e-6 * link.statsF2E().meanDelayUs();
  sum.sim_duration_s = world.timeS();
  sum.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  sum.realtime_factor = sum.sim_duration_s / std::max(1e-9, sum.wall_time_s);

  nlohmann::json j;
  j["scenario"] = scen.source;
  j["name"] = scen.name;
  j["seed"] = scen.seed;
  j["mode"] = T.mode;
  j["delay_s"] = T.delay_s;
  j["sim_duration_s"] = sum.sim_duration_s;
  j["wall_time_s"] = sum.wall_time_s;
  j["realtime_factor"] = sum.realtime_factor;
  j["preview_ncc_mean"] = out.preview_ncc_mean;
  j["preview_ncc_raw_mean"] = out.preview_ncc_raw_mean;
  j["preview_coverage_mean"] = out.preview_coverage_mean;
  j["preview_ncc_samples"] = ncc_n;
  j["calibration_error_mm"] = out.calibration_error_mm;
  j["calibration_error_deg"] = out.calibration_error_deg;
  j["handeye_error_mm"] = out.handeye_error_mm;
  j["handeye_error_deg"] = out.handeye_error_deg;
  j["calibration_views"] = T.calibration_views;
  j["calibration_markers_used"] = out.calibration_markers_used;
  j["haptic_force_max_n"] = out.haptic_force_max_n;
  j["max_contact_force_n"] = sum.max_contact_force_n;
  j["max_indentation_m"] = sum.max_indentation_m;
  j["command_tracking_rms_m"] = out.command_tracking_rms_m;
  j["goals_sent"] = out.goals_sent;
  j["goals_rejected"] = out.goals_rejected;
  j["sweep_frames"] = out.sweep_frames;
  j["cloud_points"] = cloud.size();
  j["console_frames"] = out.console_frames;
  j["live_us_frames"] = sum.ultrasound_frames;
  j["measured_delay_e2f_s"] = out.measured_delay_e2f_s;
  j["measured_delay_f2e_s"] = out.measured_delay_f2e_s;
  j["fsm_state_at_end"] = expert::toString(fsm.state());
  j["lcm_log"] = s.write_lcm_log ? "run.lcm" : "";
  j["lcm_log_events"] = j_lcm_events;
  j["reflex"] = sum.reflex;
  writeFileAtomic((fs::path(out_dir) / "summary.json").string(), j.dump(2) + "\n");
  return out;
}

}  // namespace vhmmt::runner

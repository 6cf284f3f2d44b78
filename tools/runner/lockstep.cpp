#include "tools/runner/lockstep.hpp"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "comm/channels.hpp"
#include "comm/lcm_log.hpp"
#include "comm/transport.hpp"
#include "expert/console.hpp"
#include "sim/rgbd_camera.hpp"
#include "sim/ultrasound.hpp"
#include "tools/runner/follower.hpp"
#include "tools/runner/messages.hpp"
#include "tools/runner/output.hpp"

namespace vhmmt::runner {
namespace fs = std::filesystem;

namespace {
std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}
}  // namespace

std::string framePath(const std::string& dir, const char* prefix, uint64_t i, const char* ext) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%s_%06llu.%s", prefix, static_cast<unsigned long long>(i), ext);
  return (fs::path(dir) / buf).string();
}

RunSummary runLockstep(const Scenario& s, const std::string& out_dir, const Progress& progress) {
  const auto wall0 = std::chrono::steady_clock::now();
  fs::create_directories(out_dir);
  Follower f(s, out_dir);
  sim::World& world = f.world();
  const Eigen::Isometry3d sTw = world.wTs().inverse();
  const Eigen::Isometry3d fTu_inv = f.kinematics().fTu().inverse();

  const utime_t dt_ctrl = fromSeconds(1.0 / s.rates.control_hz);
  const utime_t dt_goal = fromSeconds(1.0 / s.rates.goal_hz);
  const utime_t dt_log = s.rates.state_log_hz > 0 ? fromSeconds(1.0 / s.rates.state_log_hz) : 0;
  const utime_t dt_us = s.rates.ultrasound_hz > 0 ? fromSeconds(1.0 / s.rates.ultrasound_hz) : 0;
  const utime_t t_end = fromSeconds(s.duration_s);

  AtomicFile csv((fs::path(out_dir) / "state.csv").string());
  auto& os = csv.stream();
  os << "time_s";
  for (const char* v : {"q", "dq", "tau"})
    for (int i = 1; i <= 7; ++i) os << "," << v << i;
  os << ",probe_x,probe_y,probe_z,probe_qw,probe_qx,probe_qy,probe_qz,goal_x,goal_y,goal_z,"
        "force_n,force_t,indentation_m,coupled\n";

  std::unique_ptr<sim::UltrasoundSimulator> us;
  sim::UltrasoundFrame us_frame;
  const std::string frames_dir = (fs::path(out_dir) / "frames").string();
  if (s.write_frames) fs::create_directories(frames_dir);
  if (dt_us > 0) us = std::make_unique<sim::UltrasoundSimulator>(world.phantom());

  // RGB-D frames (camera opaque, as a depth camera sees the gel) and the scene video (gel
  // translucent so the vessels show), rendered only when a run consumes them
  const utime_t dt_rgbd = s.write_frames && s.rates.rgbd_hz > 0 ? fromSeconds(1.0 / s.rates.rgbd_hz) : 0;
  const utime_t dt_video = s.write_video && s.rates.video_hz > 0 ? fromSeconds(1.0 / s.rates.video_hz) : 0;
  std::unique_ptr<sim::RgbdCamera> rgbd_cam, video_cam;
  std::unique_ptr<expert::ConsoleRecorder> video;
  sim::RgbdFrame rgbd, vframe;
  sim::RgbdCameraConfig cc;
  cc.width = s.camera_width;
  cc.height = s.camera_height;
  cc.noise.seed = s.seed;
  if (dt_rgbd > 0) rgbd_cam = std::make_unique<sim::RgbdCamera>(world.model(), cc);
  if (dt_video > 0) {
    sim::RgbdCameraConfig vc = cc;
    vc.opaque = false;
    video_cam = std::make_unique<sim::RgbdCamera>(world.model(), vc);
    expert::RecorderConfig rcfg;
    rcfg.dir = out_dir;
    rcfg.video_name = "video.mp4";
    rcfg.png_every = 0;
    rcfg.fps = s.rates.video_hz;
    video = std::make_unique<expert::ConsoleRecorder>(rcfg);
  }
  if (dt_video > 0 && !us) us = std::make_unique<sim::UltrasoundSimulator>(world.phantom());

  // the follower's streams as they would cross the link, recorded as an LCM log (run.lcm)
  SimClock log_clock;
  std::unique_ptr<comm::Transport> log_bus;
  std::unique_ptr<comm::LogRecorder> lcm_log;
  vhmmt_msgs::robot_state_t rsm;
  vhmmt_msgs::us_frame_t usm;
  if (s.write_lcm_log) {
    log_bus = std::make_unique<comm::Transport>("memq://");
    lcm_log = std::make_unique<comm::LogRecorder>((fs::path(out_dir) / "run.lcm").string(), ".*", &log_clock);
    lcm_log->attach(*log_bus);
  }

  RunSummary sum;
  ForceLoop force_loop{s.force_gain_m_per_ns, s.max_press_depth_m};
  Eigen::Vector3d goal_w = world.probePose().translation();
  double sq_err = 0.0, sq_err_t = 0.0, sq_err_free = 0.0, press_force_sum = 0.0;
  uint64_t n_err = 0, n_err_free = 0, n_press = 0;
  double force_target = 0.0;
  int last_decile = -1;

  for (utime_t t = 0; t < t_end; t += dt_ctrl) {
    if (t % dt_goal == 0) {
      // scripted goal, with the force loop moving it along the normal
      Eigen::Isometry3d pTu = scriptedProbePose(s.waypoints, toSeconds(t), &force_target);
      pTu.translation().z() -= force_loop.update(force_target, world.contact().normal_force_n, toSeconds(dt_goal));
      const Eigen::Isometry3d wTu_goal = world.phantomPose() * pTu;
      goal_w = wTu_goal.translation();
      f.submitGoal(t, sTw * wTu_goal * fTu_inv);
    }
    if (!f.step()) {
      sum.reflex = f.reflex();
      break;
    }
    ++sum.control_cycles;
    const sim::ContactState& c = world.contact();
    sum.max_contact_force_n = std::max(sum.max_contact_force_n, c.normal_force_n);
    sum.max_indentation_m = std::max(sum.max_indentation_m, c.indentation_m);
    if (force_target > 0.0 && c.in_contact) {
      press_force_sum += c.normal_force_n;
      ++n_press;
    }
    const utime_t tn = t + dt_ctrl;
    if (dt_log > 0 && tn % dt_log == 0) {
      const auto& st = f.robot().lastState();
      const Eigen::Isometry3d wTu = world.probePose();
      const Eigen::Quaterniond qu(wTu.linear());
      const Eigen::Vector3d d = wTu.translation() - goal_w;
      const double e = d.norm();
      // in the surface plane: the force loop commands the goal below the surface on purpose
      const Eigen::Vector3d n = world.phantomPose().linear().col(2);
      const double et = (d - d.dot(n) * n).norm();
      sq_err_t += et * et;
      sum.final_drift_m = et;
      sq_err += e * e;
      ++n_err;
      if (!c.in_contact) {
        sq_err_free += e * e;
        ++n_err_free;
      }
      sum.tracking_max_m = std::max(sum.tracking_max_m, e);
      if (log_bus) {
        log_clock.set(tn);
        fillRobotState(rsm, st, tn, static_cast<int64_t>(n_err), 0);
        log_bus->publish(comm::ch::kRobotState, rsm);
        while (log_bus->handleTimeout(0) > 0) {
        }
      }
      os << fmt(toSeconds(tn));
      double qv[7], dqv[7];
      world.q(qv);
      world.dq(dqv);
      for (double v : qv) os << "," << fmt(v);
      for (double v : dqv) os << "," << fmt(v);
      for (int i = 0; i < 7; ++i) os << "," << fmt(st.tau_J_d[i]);
      for (int i = 0; i < 3; ++i) os << "," << fmt(wTu.translation()[i]);
      os << "," << fmt(qu.w()) << "," << fmt(qu.x()) << "," << fmt(qu.y()) << "," << fmt(qu.z());
      for (int i = 0; i < 3; ++i) os << "," << fmt(goal_w[i]);
      os << "," << fmt(c.normal_force_n) << "," << fmt(c.tangential_force_n) << "," << fmt(c.indentation_m) << ","
         << fmt(c.coupled_fraction) << "\n";
    }
    if (us && tn % dt_us == 0) {
      sim::UltrasoundInput in;
      in.wTp = world.phantomPose();
      in.wTu = world.probePose();
      in.contact = c;
      in.time_us = tn;
      in.noise_seed = sum.ultrasound_frames;
      us->simulate(in, &us_frame);
      if (s.write_frames) sim::saveUltrasoundFrame(framePath(frames_dir, "us", sum.ultrasound_frames, "png"), us_frame);
      if (log_bus) {
        log_clock.set(tn);
        fillUsFrame(usm, us_frame, sTw * us_frame.wTu, tn, static_cast<int64_t>(sum.ultrasound_frames + 1));
        log_bus->publish(comm::ch::kUsFrame, usm);
        while (log_bus->handleTimeout(0) > 0) {
        }
      }
      ++sum.ultrasound_frames;
    }
    if (rgbd_cam && tn % dt_rgbd == 0) {
      rgbd_cam->capture(world.model(), world.data(), tn, &rgbd);
      cv::Mat bgr, depth_mm;
      cv::cvtColor(rgbd.rgb, bgr, cv::COLOR_RGB2BGR);
      rgbd.depth.convertTo(depth_mm, CV_16U, 1000.0);  // 16-bit PNG, millimetres, 0 = no return
      expert::writeImageAtomic(framePath(frames_dir, "rgb", sum.rgbd_frames, "png"), bgr);
      expert::writeImageAtomic(framePath(frames_dir, "depth_mm", sum.rgbd_frames, "png"), depth_mm);
      if (sum.rgbd_frames == 0)
        sim::savePly(framePath(frames_dir, "cloud_r", 0, "ply"), sim::depthToPointCloud(rgbd.depth, rgbd.intrinsics, 1), {}, true);
      ++sum.rgbd_frames;
    }
    if (video && tn % dt_video == 0) {
      // the follower scene beside the live B-mode image, with a status line
      video_cam->capture(world.model(), world.data(), tn, &vframe, true, false);
      if (dt_us == 0 || tn % dt_us != 0) us->simulate(sim::ultrasoundInputFromWorld(world, tn), &us_frame);
      const int H = 2 * s.camera_height;
      cv::Mat scene, usimg, usbgr, canvas;
      cv::resize(vframe.rgb, scene, cv::Size(2 * s.camera_width, H));
      cv::cvtColor(scene, scene, cv::COLOR_RGB2BGR);
      cv::resize(us_frame.image, usimg, cv::Size(H * us_frame.image.cols / us_frame.image.rows, H));
      cv::cvtColor(usimg, usbgr, cv::COLOR_GRAY2BGR);
      cv::hconcat(scene, usbgr, canvas);
      char text[160];
      std::snprintf(text, sizeof(text), "t %.2f s   force %.1f N   indentation %.1f mm   %s", toSeconds(tn),
                    c.normal_force_n, c.indentation_m * 1e3, s.controller.c_str());
      cv::rectangle(canvas, cv::Rect(0, 0, canvas.cols, 26), cv::Scalar(0, 0, 0), cv::FILLED);
      cv::putText(canvas, text, cv::Point(8, 18), cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
      if (canvas.cols % 2) cv::copyMakeBorder(canvas, canvas, 0, 0, 0, 1, cv::BORDER_CONSTANT);
      video->write(canvas);
    }
    const int decile = static_cast<int>(10.0 * toSeconds(tn) / s.duration_s);
    if (progress && decile != last_decile) {
      progress(toSeconds(tn) / s.duration_s);
      last_decile = decile;
    }
  }
  csv.commit();
  if (video) video->close();
  if (log_bus) {
    sum.lcm_log_events = lcm_log->events();
    lcm_log->close();
  }

  const ctrl::SafetyCounters sc = f.counters();
  sum.sim_duration_s = world.timeS();
  sum.torque_clipped_cycles = f.robot().clippedCycles();
  sum.ik_failures = sc.rejected_ik;
  sum.final_error_m = (world.probePose().translation() - goal_w).norm();
  sum.tracking_rms_m = n_err ? std::sqrt(sq_err / n_err) : 0.0;
  sum.tracking_rms_tangential_m = n_err ? std::sqrt(sq_err_t / n_err) : 0.0;
  sum.tracking_rms_free_m = n_err_free ? std::sqrt(sq_err_free / n_err_free) : 0.0;
  sum.mean_press_force_n = n_press ? press_force_sum / n_press : 0.0;
  sum.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  sum.realtime_factor = sum.wall_time_s > 0 ? sum.sim_duration_s / sum.wall_time_s : 0.0;

  nlohmann::json j;
  j["scenario"] = s.source;
  j["name"] = s.name;
  j["seed"] = s.seed;
  j["controller"] = s.controller;
  j["sim_duration_s"] = sum.sim_duration_s;
  j["wall_time_s"] = sum.wall_time_s;
  j["realtime_factor"] = sum.realtime_factor;
  j["max_contact_force_n"] = sum.max_contact_force_n;
  j["mean_press_force_n"] = sum.mean_press_force_n;
  j["max_indentation_m"] = sum.max_indentation_m;
  j["tracking_rms_m"] = sum.tracking_rms_m;
  j["tracking_rms_free_m"] = sum.tracking_rms_free_m;
  j["tracking_max_m"] = sum.tracking_max_m;
  j["final_error_m"] = sum.final_error_m;
  j["tracking_rms_tangential_m"] = sum.tracking_rms_tangential_m;
  j["final_drift_m"] = sum.final_drift_m;
  j["ik_failures"] = sum.ik_failures;
  j["torque_clipped_cycles"] = sum.torque_clipped_cycles;
  j["control_cycles"] = sum.control_cycles;
  j["ultrasound_frames"] = sum.ultrasound_frames;
  j["rgbd_frames"] = sum.rgbd_frames;
  j["lcm_log"] = s.write_lcm_log ? "run.lcm" : "";
  j["lcm_log_events"] = sum.lcm_log_events;
  j["safety"] = {{"goals_received", sc.goals_received}, {"goals_accepted", sc.goals_accepted},
                 {"rejected_invalid", sc.rejected_invalid}, {"rejected_stale", sc.rejected_stale},
                 {"rejected_jump", sc.rejected_jump}, {"rejected_ik", sc.rejected_ik},
                 {"watchdog_holds", sc.watchdog_holds}, {"velocity_clips", sc.velocity_clips},
                 {"torque_clips", sc.torque_clips}, {"torque_rate_clips", sc.torque_rate_clips},
                 {"force_limit_cycles", sc.force_limit_cycles}};
  j["reflex"] = sum.reflex;
  writeFileAtomic((fs::path(out_dir) / "summary.json").string(), j.dump(2) + "\n");
  return sum;
}

}  // namespace vhmmt::runner

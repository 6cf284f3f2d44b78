#include "chain/teleop.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "chain/expert_station.hpp"
#include "chain/follower_station.hpp"
#include "chain/operator_trace.hpp"
#include "chain/output.hpp"
#include "chain/prepare.hpp"
#include "chain/scripted_operator.hpp"
#include "comm/config.hpp"
#include "comm/lcm_log.hpp"
#include "comm/channels.hpp"
#include "comm/link.hpp"
#include "expert/image_metrics.hpp"
#include "sim/rgbd_camera.hpp"
#include "sim/ultrasound.hpp"
#include "vhmmt_msgs/point_cloud_t.hpp"

namespace vhmmt::chain {
namespace fs = std::filesystem;
using Iso = Eigen::Isometry3d;
using Clock_ = std::chrono::steady_clock;

OperatorPtr makeScriptedOperator(const Scenario& s, const OperatorContext& ctx) {
  if (s.teleop.operator_type != "scripted")
    throw ConfigError(s.source + ": key 'operator.type': '" + s.teleop.operator_type +
                      "' is not available here (known: scripted)");
  return std::make_unique<ScriptedOperator>(s.teleop.operator_waypoints, ctx.sTp_script, s.teleop.expert.align_time_s,
                                            s.teleop.expert.press_depth_m);
}

namespace {

/// Preview fidelity against the simulator's true image at the commanded pose (evaluation only),
/// while the follower is in contact and the commanded face is on or in the gel (a commanded lift
/// would compare the sweep with an uncoupled image). Each sample is also a row of
/// preview_eval.csv: where the preview was good and where not.
struct PreviewEval {
  sim::World* world = nullptr;
  sim::UltrasoundSimulator* us = nullptr;
  RateTimer timer = RateTimer(0.0);  ///< output.preview_eval_hz (each evaluation renders one true image)
  double ncc = 0, ncc_raw = 0, cov = 0;
  uint64_t n = 0;
  std::ostringstream csv;
  void operator()(utime_t t, const Iso& sTu, const cv::Mat& preview, const cv::Mat& mask, double coverage, bool teleop) {
    if (!teleop || coverage <= 0.5 || !world->contact().in_contact || !timer.due(t)) return;
    sim::UltrasoundInput in = sim::ultrasoundInputFromWorld(*world, 0);
    in.wTu = world->wTs() * sTu;
    const Iso pTu = in.wTp.inverse() * in.wTu;
    if (pTu.translation().z() > 0.0) return;  // commanded face above the surface
    const cv::Mat truth = us->simulate(in).image;
    cv::Mat fa, fb;
    cv::GaussianBlur(preview, fa, cv::Size(), 4.0);
    cv::GaussianBlur(truth, fb, cv::Size(), 4.0);
    const double r = expert::normalizedCrossCorrelation(preview, truth, mask);
    const double b = expert::normalizedCrossCorrelation(fa, fb, mask);
    ncc += b;
    ncc_raw += r;
    cov += coverage;
    ++n;
    row(t, pTu, in.contact.normal_force_n, coverage, b, r);
  }
  /// t, the commanded probe in the phantom frame p (position, and the angle of its elevational
  /// axis u y to p x, the sweep passes' direction: 0 = a transverse plane like the sweep frames'),
  /// the live contact force, coverage, NCC blurred and raw.
  void row(utime_t t, const Iso& pTu, double force_n, double coverage, double b, double r) {
    if (n == 1) csv << "t_s,x_p_m,y_p_m,z_p_m,elevation_to_sweep_deg,force_n,coverage,ncc,ncc_raw\n";
    const double c = std::abs(pTu.linear().col(1).x());
    const Eigen::Vector3d x = pTu.translation();
    char line[256];
    std::snprintf(line, sizeof line, "%.3f,%.5f,%.5f,%.5f,%.2f,%.3f,%.4f,%.4f,%.4f\n", toSeconds(t), x.x(), x.y(), x.z(),
                  std::acos(std::min(1.0, c)) * 180.0 / M_PI, force_n, coverage, b, r);
    csv << line;
  }
};

/// Follower probe vs the probe pose the expert commanded one delay earlier.
struct CommandTracking {
  utime_t delay_us;
  Iso fTu;
  std::deque<std::pair<utime_t, Iso>> commanded;
  double sq = 0;
  uint64_t n = 0;
  void sample(utime_t now, const Iso& sTf_now) {
    const utime_t want = now - delay_us;
    while (commanded.size() > 1 && commanded[1].first <= want) commanded.pop_front();
    if (commanded.empty() || commanded.front().first > want) return;
    const double e = ((sTf_now * fTu).translation() - (commanded.front().second * fTu).translation()).norm();
    sq += e * e;
    ++n;
  }
};

/// Everything the lockstep teleoperation phase owns.
class TeleopRun {
 public:
  TeleopRun(const Scenario& s, const std::string& out, const TeleopOptions& opt);
  RunSummary run();

 private:
  void prepare();
  void buildExpert();
  void logExpertModels();
  bool tick(utime_t now);
  void finish(RunSummary& sum);

  const Scenario& s_;
  std::string out_;
  const TeleopOptions& opt_;
  Clock_::time_point wall0_ = Clock_::now();
  PreparedChain p_;
  SimClock clock_;
  std::unique_ptr<comm::LockstepLink> link_;
  std::unique_ptr<comm::LogRecorder> log_;
  std::unique_ptr<FollowerStation> follower_;
  std::unique_ptr<expert::HapticDevice> device_;
  OperatorPtr op_;
  std::unique_ptr<expert::ConsoleRecorder> rec_;
  std::unique_ptr<ExpertStation> expert_;
  std::unique_ptr<OperatorTrace> trace_;
  std::unique_ptr<sim::UltrasoundSimulator> eval_us_;
  PreviewEval eval_{};
  CommandTracking track_{};
  RateTimer track_timer_;
  RunSummary sum_;
};

TeleopRun::TeleopRun(const Scenario& s, const std::string& out, const TeleopOptions& opt)
    : s_(s), out_(out), opt_(opt), track_timer_(s.teleop.streams.state_hz) {}

void TeleopRun::prepare() {
  p_ = prepareChain(s_, out_, opt_.cache);
  sum_.tele.phase_wall_s = p_.wall_s;
}

void TeleopRun::buildExpert() {
  const TeleopSpec& T = s_.teleop;
  link_ = std::make_unique<comm::LockstepLink>(linkConfig(T.link), s_.seed, clock_);
  if (s_.output.lcm_log) {
    log_ = std::make_unique<comm::LogRecorder>((fs::path(out_) / "run.lcm").string(), ".*", &clock_);
    log_->attach(link_->expert());
    logExpertModels();
  }
  const FollowerStationConfig fc = followerStationConfig(s_, p_.expert.cal.sTr);
  follower_ = std::make_unique<FollowerStation>(*p_.rig, link_->follower(), clock_, fc);
  follower_->holdCurrentPose();
  device_ = std::make_unique<expert::HapticDevice>();
  device_->reset(Iso::Identity(), 0);
  const OperatorContext ctx = operatorContext(s_, p_);
  op_ = opt_.make_operator ? opt_.make_operator(s_, ctx) : makeScriptedOperator(s_, ctx);
  if (s_.output.video || s_.output.frames)
    rec_ = std::make_unique<expert::ConsoleRecorder>(consoleRecorderConfig(s_, out_));
  expert_ = std::make_unique<ExpertStation>(T, p_.expert, link_->expert(), clock_, *device_, *op_, rec_.get());
  eval_us_ = std::make_unique<sim::UltrasoundSimulator>(p_.rig->world().phantom(), s_.ultrasound);
  eval_.world = &p_.rig->world();
  eval_.us = eval_us_.get();
  eval_.timer = RateTimer(s_.output.preview_eval_hz);
  expert_->setPreviewHook([this](utime_t t, const Iso& sTu, const cv::Mat& p, const cv::Mat& m, double c, bool on) {
    eval_(t, sTu, p, m, c, on);
  });
  track_ = CommandTracking{fromSeconds(T.link.delay_e2f_s), p_.models.kin->fTu(), {}, 0, 0};
  expert_->on_goal = [this](utime_t t, const Iso& sTf) { track_.commanded.emplace_back(t, sTf); };
  trace_ = std::make_unique<OperatorTrace>((fs::path(out_) / "operator_trace.tsv").string(),
                                           s_.output.operator_trace_hz, *op_);
  expert_->on_action = [this](utime_t t, const Action& a) { trace_->record(t, a); };
}

/// The log opens with what the expert holds before teleoperation, at log time 0: the sweep frames
/// it received (SWEEP_FRAME) and the patient model (one POINT_CLOUD), so that a replay needs
/// nothing else. Built from the frames alone: the same log whether the phases ran or came from
/// the cache (a cached volume spares reading the frames, so they are read here).
void TeleopRun::logExpertModels() {
  SweepResult read;
  const SweepResult* sweep = &p_.sweep;
  if (sweep->frames.empty()) {
    read = sweepPhase(setupScenario(s_), p_.models, out_, opt_.cache);
    sweep = &read;
  }
  comm::LogWriter& w = log_->writer();
  for (const auto& m : sweepFrameMessages(sweep->frames)) {
    const std::vector<uint8_t> b = comm::encode(m);
    w.write(0, comm::ch::kSweepFrame, b.data(), b.size());
  }
  vhmmt_msgs::point_cloud_t pc{};
  pc.seq = 1;
  for (const auto& p : p_.expert.pcm->points()) {
    pc.x.push_back(static_cast<float>(p.x()));
    pc.y.push_back(static_cast<float>(p.y()));
    pc.z.push_back(static_cast<float>(p.z()));
  }
  pc.num_points = static_cast<int32_t>(pc.x.size());
  const std::vector<uint8_t> b = comm::encode(pc);
  w.write(0, comm::ch::kPointCloud, b.data(), b.size());
}

bool TeleopRun::tick(utime_t now) {
  clock_.set(now);
  expert_->tick(now);
  link_->pump();
  if (!follower_->stepControl(now)) return false;
  // the streams measured at the end of the period leave then: they arrive one link delay later
  const utime_t end = now + follower_->period();
  clock_.set(end);
  follower_->publishStreams(end);
  link_->pump();
  if (track_timer_.due(p_.rig->now()) && expert_->fsm().state() == expert::TeleopState::Teleoperation)
    track_.sample(p_.rig->now(), p_.rig->robot().lastState().sTf());
  return true;
}

RunSummary TeleopRun::run() {
  prepare();
  buildExpert();
  sum_.tele.wall_to_teleop_s = std::chrono::duration<double>(Clock_::now() - wall0_).count();
  const utime_t dt = fromSeconds(1.0 / s_.rates.control_hz);
  const utime_t t_end = fromSeconds(s_.teleop.duration_s);
  int last_decile = -1;
  utime_t now = 0;
  for (; now < t_end; now += dt) {
    if (opt_.control.stopRequested()) {
      sum_.interrupted = true;
      break;
    }
    if (!tick(now) || expert_->finished()) break;
    const int decile = static_cast<int>(10 * toSeconds(now) / s_.teleop.duration_s);
    if (opt_.control.progress && decile != last_decile) opt_.control.progress(toSeconds(now) / s_.teleop.duration_s);
    last_decile = decile;
  }
  sum_.tele.teleop_duration_s = toSeconds(now);
  finish(sum_);
  return sum_;
}

void TeleopRun::finish(RunSummary& sum) {
  if (rec_) rec_->close();
  trace_->close();
  if (log_) {
    sum.lcm_log_events = log_->events();
    log_->close();
    sum.lcm_log = "run.lcm";
  }
  if (eval_.n) writeFileAtomic((fs::path(out_) / "preview_eval.csv").string(), eval_.csv.str());
  if (s_.output.frames) {
    p_.expert.volume->saveNrrd((fs::path(out_) / "sweep.nrrd").string());
    std::vector<Eigen::Vector3f> v;
    for (const auto& p : p_.patient.cloud_s) v.push_back(p.cast<float>());
    sim::savePly((fs::path(out_) / "cloud.ply").string(), v, {}, true, "follower robot base frame s");
  }
  sum.scenario = s_.source;
  sum.name = s_.name;
  sum.seed = s_.seed;
  sum.controller = s_.controller;
  sum.follower = follower_->figures();
  sum.teleop = true;
  TeleopFigures& t = sum.tele;
  t.mode = s_.teleop.mode;
  t.preview_ncc_samples = eval_.n;
  if (eval_.n) {  // else the means stay NaN (null in the summary)
    t.preview_ncc_mean = eval_.ncc / eval_.n;
    t.preview_ncc_raw_mean = eval_.ncc_raw / eval_.n;
    t.preview_coverage_mean = eval_.cov / eval_.n;
  }
  const expert::PoseError ce = expert::poseError(p_.expert.cal.sTr, p_.sTr_true);
  const expert::PoseError he = expert::poseError(p_.calib.sTr_estimate, p_.sTr_true);
  t.calibration_error_mm = ce.translation_mm;
  t.calibration_error_deg = ce.rotation_deg;
  t.handeye_error_mm = he.translation_mm;
  t.handeye_error_deg = he.rotation_deg;
  t.calibration_markers_used = p_.calib.markers_used;
  const ExpertFigures& ef = expert_->figures();
  t.haptic_force_max_n = ef.haptic_force_max_n;
  t.goals_sent = ef.goals_sent;
  t.console_frames = ef.console_frames;
  t.sweep_frames = p_.sweep.frame_count;
  t.sweep_volume_spacing_m = s_.teleop.sweep.volume_spacing_m;
  t.sweep_volume_margin_m = s_.teleop.sweep.volume_margin_m;
  t.sweep_volume_spacing_z_m = s_.teleop.sweep.volume_spacing_z_m;
  t.sweep_volume_slice_sigma_m = s_.teleop.sweep.slice_sigma_m;
  t.sweep_compression = s_.teleop.sweep.compression;
  t.cloud_points = p_.patient.cloud_s.size();
  t.fsm_state_at_end = expert::toString(expert_->fsm().state());
  if (track_.n) t.command_tracking_rms_m = std::sqrt(track_.sq / track_.n);  // else NaN: null
  t.phases_cached = {{"calibration", p_.calib.cached}, {"sweep", p_.sweep.cached}, {"patient_model", p_.patient.cached},
                      {"sweep_volume", p_.volume_cached}};
  LinkFigures& l = sum.link;
  const auto &e2f = link_->statsE2F(), &f2e = link_->statsF2E();
  // as the receivers measured them from the message time stamps
  l.delay_e2f_mean_s = follower_->goalAge().mean();
  l.delay_e2f_max_s = follower_->goalAge().max();
  l.delay_f2e_mean_s = expert_->stateAge().mean();
  l.delay_f2e_max_s = expert_->stateAge().max();
  l.e2f_sent = e2f.received;
  l.e2f_delivered = e2f.delivered;
  l.f2e_sent = f2e.received;
  l.f2e_delivered = f2e.delivered;
  l.stale_inputs = ef.inputs_rejected;
  sum.task = op_->summary();
  sum.sim_duration_s = toSeconds(p_.rig->now());
  sum.wall_time_s = std::chrono::duration<double>(Clock_::now() - wall0_).count();
  sum.realtime_factor = sum.sim_duration_s / std::max(1e-9, sum.wall_time_s);
}

}  // namespace

RunSummary runTeleop(const Scenario& s, const std::string& out_dir, const TeleopOptions& opt) {
  fs::create_directories(out_dir);
  TeleopRun run(s, out_dir, opt);
  RunSummary sum = run.run();
  writeSummary(out_dir, sum);
  return sum;
}

}  // namespace vhmmt::chain

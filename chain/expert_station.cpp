#include "chain/expert_station.hpp"

#include "chain/messages.hpp"
#include "comm/channels.hpp"
#include "expert/reslice.hpp"
#include "vhmmt_msgs/goal_pose_t.hpp"
#include "vhmmt_msgs/haptic_force_t.hpp"
#include "vhmmt_msgs/rgb_frame_t.hpp"
#include "vhmmt_msgs/robot_state_t.hpp"
#include "vhmmt_msgs/us_frame_t.hpp"

namespace vhmmt::chain {
using Iso = Eigen::Isometry3d;

namespace {

/// The patient model is the depth camera's cloud through sTr: the camera sat at sTr's origin.
expert::VirtualFixtureConfig fixtureConfig(const PatientModelSpec& p, const Eigen::Isometry3d& sTr) {
  expert::VirtualFixtureConfig c;
  c.n_neighbors = p.fixture_neighbors;
  c.search_radius_m = p.fixture_search_radius_m;
  c.use_viewpoint = true;
  c.viewpoint_m = sTr.translation();
  return c;
}

expert::ConsoleConfig consoleConfig(const ExpertSpec& e) {
  expert::ConsoleConfig c;
  c.width = e.console_width;
  c.height = e.console_height;
  return c;
}

comm::InputValidator::Limits inputLimits(const LinkSpec& l) {
  comm::InputValidator::Limits il;
  il.fresh = freshness(l, comm::Direction::F2E);
  return il;
}

}  // namespace

ExpertStation::ExpertStation(const TeleopSpec& t, const ExpertModels& m, comm::Transport& bus, const Clock& clock,
                             expert::InputDevice& device, Operator& op, expert::ConsoleRecorder* recorder)
    : t_(t), visual_model_(t.mode != "mmt"), m_(m), bus_(bus), clock_(clock), dev_(device), op_(op), rec_(recorder),
      fsm_(expert::TeleopMapping(m.cal.sTr, m.cal.fTu)), fixture_(m.pcm, fixtureConfig(t.patient, m.cal.sTr)),
      loop_(dev_, fsm_, &fixture_), console_(consoleConfig(t.expert)), iv_(inputLimits(t.link)) {
  subscribe();
  sched_.add("operator", t.expert.operator_hz, [this](utime_t n) { decide(n); });
  sched_.add("haptics", t.expert.haptic_hz, [this](utime_t n) { haptics(n); });
  sched_.add("goal", t.expert.goal_hz, [this](utime_t n) { sendGoal(n); });
  sched_.add("console", t.expert.console_hz, [this](utime_t n) { console(n); });
}

void ExpertStation::subscribe() {
  bus_.subscribe<vhmmt_msgs::robot_state_t>(comm::ch::kRobotState, [this](const std::string&, const vhmmt_msgs::robot_state_t& r, utime_t) {
    if (iv_.check(r, clock_.now()) != comm::Reject::None) return void(++fig_.inputs_rejected);
    state_age_.add(toSeconds(clock_.now() - r.utime));
    sTf_meas_ = getPose(r.position, r.orientation);
    for (int i = 0; i < 7; ++i) q_meas_[i] = r.q[i];
    force_meas_ = Eigen::Vector3d(r.contact_force[0], r.contact_force[1], r.contact_force[2]).norm();
    have_state_ = true;
  });
  bus_.subscribe<vhmmt_msgs::us_frame_t>(comm::ch::kUsFrame, [this](const std::string&, const vhmmt_msgs::us_frame_t& u, utime_t) {
    if (iv_.check(u, clock_.now()) != comm::Reject::None) return void(++fig_.inputs_rejected);
    live_.image = cv::Mat(u.height, u.width, CV_8UC1, const_cast<uint8_t*>(u.pixels.data())).clone();
    live_.spacing_lateral_m = u.spacing[0];
    live_.spacing_axial_m = u.spacing[1];
    live_.age_s = toSeconds(clock_.now() - u.utime);
    live_.seq = u.seq;
    live_time_ = u.utime;
    ++fig_.live_frames;
    // integrate the live frame into the sweep (the paper keeps the model up to date)
    if (visual_model_ && u.contact_force > m_.volume->config().live_min_contact_force_n) {
      expert::PosedImage pi;
      pi.image = live_.image;
      pi.sTu = getPose(u.sTi.position, u.sTi.orientation);
      pi.spacing_lateral_m = u.spacing[0];
      pi.spacing_axial_m = u.spacing[1];
      pi.utime = u.utime;
      pi.indentation_m = indentation(pi.sTu);
      CpuScope scope(prof_, "live_integration");
      m_.volume->integrateLive(pi);
    }
  });
  bus_.subscribe<vhmmt_msgs::rgb_frame_t>(comm::ch::kRgbFrame, [this](const std::string&, const vhmmt_msgs::rgb_frame_t& r, utime_t) {
    if (iv_.check(r, clock_.now()) != comm::Reject::None) return void(++fig_.inputs_rejected);
    rgb_ = cv::Mat(r.height, r.width, CV_8UC3, const_cast<uint8_t*>(r.data.data())).clone();
  });
}

void ExpertStation::tick(utime_t now) {
  // alignment starts as soon as the station knows where the follower is
  if (fsm_.state() == expert::TeleopState::Idle && have_state_) fsm_.start(now);
  sched_.tick(now);
}

void ExpertStation::haptics(utime_t) {
  tick_ = loop_.step(hand_, sTf_meas_, have_state_);
  if (tick_.teleop.haptics_enabled) fig_.haptic_force_max_n = std::max(fig_.haptic_force_max_n, tick_.fixture.force_n.norm());
}

void ExpertStation::sendGoal(utime_t now) {
  const expert::TeleopOutput& to = tick_.teleop;
  if (!to.send_goal) return;
  vhmmt_msgs::goal_pose_t g{};
  g.utime = now;
  g.seq = ++goal_seq_;
  putPose(to.sTf_goal, g.position, g.orientation);
  g.clutch = to.clutch;
  g.mode = static_cast<int8_t>(to.state);
  g.buttons = static_cast<int32_t>(tick_.device.buttons);
  g.contact_force = tick_.force_m.norm();
  bus_.publish(comm::ch::kGoalPose, g);
  ++fig_.goals_sent;
  if (on_goal) on_goal(now, to.sTf_goal);
}

Iso ExpertStation::commandedProbe() const {
  // indexing holds the follower at the goal of the press; the stylus moves freely meanwhile
  if (fsm_.state() == expert::TeleopState::Indexing) return fsm_.lastGoal() * fsm_.mapping().fTu();
  return fsm_.mapping().commandedProbe(dev_.state().mTh);  // T_off changes at alignment and indexing
}

void ExpertStation::notePreviewPose(utime_t now) {
  if (preview_pose_time_ == now) return;
  preview_sTu_ = commandedProbe();
  preview_pose_time_ = now;
}

double ExpertStation::indentation(const Eigen::Isometry3d& sTu) const {
  const expert::TissueCompression& c = m_.volume->config().compression;
  if (!c.enabled) return 0.0;
  return expert::indentationAlongBeam(*m_.pcm, sTu, c.surface_radius_m).value_or(0.0);
}

void ExpertStation::updatePreview(utime_t now) {
  notePreviewPose(now);
  if (preview_time_ == now) return;
  const expert::ImageGeometry& geom = m_.probe;
  cv::Mat1b img, mask;
  preview_cov_ = expert::reslice(*m_.volume, preview_sTu_, geom, img, mask, indentation(preview_sTu_));
  preview_.image = img;
  preview_.mask = mask;
  preview_.spacing_lateral_m = geom.spacing_lateral_m;
  preview_.spacing_axial_m = geom.spacing_axial_m;
  preview_.age_s = 0.0;
  ++preview_.seq;
  preview_time_ = now;
}

Percept ExpertStation::percept(utime_t now) {
  Percept p;
  p.utime = now;
  p.mode = consoleMode();
  p.delay_s_shown = 0.5 * roundTrip(t_.link);
  if (p.mode == expert::ConsoleMode::kVHMMT) {
    notePreviewPose(now);  // a console frame of this tick re-slices at the pose as perceived
    if (op_.looksAtPreview() && !preview_.image.empty()) {
      // the preview as the console last drew it (console_hz), like the screen a person watches
      p.preview = preview_;
      p.preview.age_s = toSeconds(now - preview_time_);
    }
  }
  p.live_us = live_;
  if (!live_.image.empty()) p.live_us.age_s = toSeconds(now - live_time_);
  p.rgb = rgb_;
  p.device = dev_.state();
  p.fsm_state = fsm_.state();
  p.alignment_error_rad = tick_.teleop.alignment_error_rad;
  p.measured_force_n = force_meas_;
  p.points_s = &m_.pcm->points();
  const expert::TeleopMapping& map = fsm_.mapping();
  p.sTu_commanded = commandedProbe();
  p.sTu_measured = sTf_meas_ * m_.cal.fTu;
  p.sTm = map.T_off() * map.sTr();
  if (have_state_) {
    p.wrist_q_rad = q_meas_[6];
    p.wrist_min_rad = m_.kin->qMin()[6];
    p.wrist_max_rad = m_.kin->qMax()[6];
    p.wrist_axis_s = sTf_meas_.linear().col(2);  // the last joint turns the flange about its z
  }
  p.workspace_center_m = dev_.workspaceCenter();
  p.workspace_half_extent_m = dev_.workspaceHalfExtent();
  return p;
}

void ExpertStation::decide(utime_t now) {
  if (fig_.operator_finished) return;
  const Action a = op_.act(percept(now));
  hand_ = a.hand;
  step_ = a.step;
  fig_.operator_finished = a.finished;
  if (on_action) on_action(now, a);
}

void ExpertStation::console(utime_t now) {
  if (visual_model_) updatePreview(now);
  const Iso sTu_cmd = commandedProbe();
  const bool teleop = fsm_.state() == expert::TeleopState::Teleoperation;
  if (hook_) hook_(now, sTu_cmd, preview_.image, preview_.mask, preview_cov_, teleop);
  fig_.fsm_state = expert::toString(fsm_.state());
  if (!rec_) return;
  expert::ConsoleInput ci;
  ci.mode = consoleMode();
  ci.time_s = toSeconds(now);
  ci.delay_e2f_s = t_.link.delay_e2f_s;
  ci.delay_f2e_s = t_.link.delay_f2e_s;
  ci.force_n = tick_.force_m.norm();
  ci.measured_force_n = force_meas_;
  ci.state = fig_.fsm_state;
  ci.note = step_;
  ci.preview = &preview_.image;
  ci.preview_mask = &preview_.mask;
  ci.preview_coverage = preview_cov_;
  if (!live_.image.empty()) {
    ci.live_us = &live_.image;
    ci.live_us_age_s = toSeconds(now - live_time_);
  }
  if (!rgb_.empty()) ci.rgb = &rgb_;
  ci.points_s = &m_.pcm->points();
  for (const auto& P : m_.kin->linkPoses(q_meas_)) ci.robot_measured_s.push_back(P.translation());
  ci.has_probe = true;
  ci.probe_sTu = sTu_cmd;
  ci.sweep_box = &m_.volume->grid();
  rec_->write(console_.compose(ci));
  ++fig_.console_frames;
}

LcmInputDevice::LcmInputDevice(comm::Transport& bus, const Clock& clock, const expert::HapticDeviceConfig& cfg,
                               const std::string& state_channel, const std::string& force_channel, utime_t max_age_us)
    : bus_(bus), clock_(clock), cfg_(cfg), force_channel_(force_channel), max_age_us_(max_age_us) {
  bus_.subscribe<vhmmt_msgs::haptic_device_state_t>(state_channel, [this](const std::string&, const vhmmt_msgs::haptic_device_state_t& m, utime_t) {
    try {
      state_ = expert::fromMsg(m);
      last_rx_ = clock_.now();
    } catch (const std::invalid_argument&) {
      ++rejected_;
    }
  });
}

const expert::HapticDeviceState& LcmInputDevice::step(const expert::HandTarget&, const Eigen::Vector3d& force_cmd_n) {
  const utime_t now = clock_.now();  // the owner's loop dispatches the bus
  if (last_rx_ < 0 || now - last_rx_ > max_age_us_) state_.buttons = 0;  // stale device: no clutch, no mode
  vhmmt_msgs::haptic_force_t f{};
  f.utime = now;
  f.seq = state_.seq;
  const bool fresh = last_rx_ >= 0 && now - last_rx_ <= max_age_us_;
  for (int i = 0; i < 3; ++i) f.force[i] = fresh ? force_cmd_n[i] : 0.0;
  f.enable = fresh;
  bus_.publish(force_channel_, f);
  return state_;
}

}  // namespace vhmmt::chain

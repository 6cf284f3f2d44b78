#include "chain/follower_station.hpp"

#include <opencv2/imgproc.hpp>

#include "chain/messages.hpp"
#include "comm/channels.hpp"

namespace vhmmt::chain {

namespace {

/// The link's goal checks: freshness from the link, and the same motion guards as the
/// controller (phantom surface, floor, reach, base keep-out) on the probe face.
comm::GoalLimits goalLimits(const Follower& rig, const FollowerStationConfig& cfg) {
  comm::GoalLimits gl;
  gl.fresh = cfg.goal_freshness;
  const SurfaceGuard g = surfaceGuard(rig.world().phantom(), rig.world().wTs());
  gl.fTu = rig.kinematics().fTu();
  gl.surface_plane = true;
  gl.surface_point = g.point_s;
  gl.surface_normal = g.normal_s;
  gl.surface_half_extent = g.half_extent;
  gl.surface_x_axis = g.x_axis_s;
  gl.max_penetration_m = rig.safetyConfig().max_penetration_m;  // the controller's (chain::guardSurface)
  return gl;
}

}  // namespace

FollowerStationConfig followerStationConfig(const Scenario& s, const Eigen::Isometry3d& sTr_calibrated) {
  FollowerStationConfig fc;
  fc.streams = s.teleop.streams;
  fc.goal_freshness = freshness(s.teleop.link, comm::Direction::E2F);
  fc.camera_width = s.output.camera_width;
  fc.camera_height = s.output.camera_height;
  fc.ultrasound = s.ultrasound;
  fc.seed = s.seed;
  fc.sTr_published = sTr_calibrated;
  fc.hold_goal_hz = s.rates.goal_hz;
  return fc;
}

FollowerStation::FollowerStation(Follower& rig, comm::Transport& bus, const Clock& clock,
                                 const FollowerStationConfig& cfg)
    : rig_(rig), bus_(bus), clock_(clock), cfg_(cfg), hold_timer_(cfg.hold_goal_hz),
      period_us_(fromSeconds(rig.robot().config().control_period_s)), gv_(goalLimits(rig, cfg)) {
  const sim::World& w = rig_.world();
  if (cfg_.streams.live_us_hz > 0) us_ = std::make_unique<sim::UltrasoundSimulator>(w.phantom(), cfg_.ultrasound);
  if (cfg_.streams.rgb_hz > 0) {
    sim::RgbdCameraConfig cc;
    cc.width = cfg_.camera_width;
    cc.height = cfg_.camera_height;
    cc.noise.seed = cfg_.seed;
    cam_ = std::make_unique<sim::RgbdCamera>(w.model(), cc);
  }
  streams_.add("ROBOT_STATE", cfg_.streams.state_hz, [this](utime_t t) { publishState(t); });
  streams_.add("US_FRAME", cfg_.streams.live_us_hz, [this](utime_t t) { publishUs(t); });
  streams_.add("RGB_FRAME", cfg_.streams.rgb_hz, [this](utime_t t) { publishRgb(t); });
  bus_.subscribe<vhmmt_msgs::goal_pose_t>(comm::ch::kGoalPose,
                                          [this](const std::string&, const vhmmt_msgs::goal_pose_t& g, utime_t) {
                                            onGoal(g, clock_.now());
                                          });
}

void FollowerStation::holdCurrentPose() {
  hold_sTf_ = rig_.robot().lastState().sTf();
  const Eigen::Quaterniond q0(hold_sTf_.linear());
  gv_.setReference(hold_sTf_.translation(), Eigen::Vector4d(q0.w(), q0.x(), q0.y(), q0.z()), clock_.now());
  rig_.submitGoal(rig_.now(), hold_sTf_);
}

void FollowerStation::onGoal(const vhmmt_msgs::goal_pose_t& g, utime_t now) {
  if (gv_.check(g, now) != comm::Reject::None) return;
  has_goal_ = true;
  goal_age_.add(toSeconds(now - g.utime));
  // indexing: the goal is the pose held since the button went down, and it keeps coming (dropped,
  // the silence tripped the controller's watchdog after goal_timeout_s: a compliant hold at half
  // stiffness, then a slow re-approach)
  // accepted goals enter the controller stamped with their arrival on the robot's clock: the
  // link validator owns the link's freshness window, the controller's own age check then guards
  // the follower's queue
  rig_.submitGoal(rig_.now(), getPose(g.position, g.orientation), g.seq);
}

bool FollowerStation::step(utime_t now) {
  if (!stepControl(now)) return false;
  publishStreams(now + period_us_);  // the state measured at the end of the period
  return true;
}

bool FollowerStation::stepControl(utime_t now) {
  // before the first goal, keep re-issuing the hold goal so that the watchdog stays quiet
  if (!has_goal_ && hold_timer_.due(now)) rig_.submitGoal(rig_.now(), hold_sTf_);
  bool ok;
  {
    CpuScope scope(prof_, "physics_control");
    ok = rig_.step();
  }
  if (!ok) {
    fig_.reflex = rig_.reflex();
    return false;
  }
  accumulate();
  return true;
}

void FollowerStation::accumulate() {
  ++fig_.control_cycles;
  const sim::ContactState& c = rig_.world().contact();
  accumulateContact(c, fig_);
}

void FollowerStation::publishState(utime_t tn) {
  fillRobotState(rsm_, rig_.robot().lastState(), tn, ++state_seq_, static_cast<int64_t>(gv_.counter().total()));
  rsm_.goal_seq = rig_.goalTag();  // what the robot is really doing, not what arrived
  bus_.publish(comm::ch::kRobotState, rsm_);
}

void FollowerStation::publishUs(utime_t tn) {
  us_->simulate(sim::ultrasoundInputFromWorld(rig_.world(), sim::frameNoiseSeed(cfg_.seed, static_cast<uint64_t>(us_seq_))), &usf_);
  fillUsFrame(usm_, usf_, rig_.robot().lastState().sTf() * rig_.kinematics().fTu(), tn, ++us_seq_);
  bus_.publish(comm::ch::kUsFrame, usm_);
  ++fig_.ultrasound_frames;
}

void FollowerStation::publishRgb(utime_t tn) {
  cam_->capture(rig_.world().model(), rig_.world().data(), tn, &rgbd_, true, false);
  cv::Mat bgr;
  cv::cvtColor(rgbd_.rgb, bgr, cv::COLOR_RGB2BGR);
  rgbm_.utime = tn;
  rgbm_.seq = ++rgb_seq_;
  rgbm_.fx = rgbd_.intrinsics.fx;
  rgbm_.fy = rgbd_.intrinsics.fy;
  rgbm_.cx = rgbd_.intrinsics.cx;
  rgbm_.cy = rgbd_.intrinsics.cy;
  putPose(cfg_.sTr_published, rgbm_.sTr.position, rgbm_.sTr.orientation);
  rgbm_.width = bgr.cols;
  rgbm_.height = bgr.rows;
  rgbm_.num_bytes = static_cast<int32_t>(bgr.total() * 3);
  rgbm_.data.assign(bgr.data, bgr.data + rgbm_.num_bytes);
  bus_.publish(comm::ch::kRgbFrame, rgbm_);
  ++fig_.rgbd_frames;
}

FollowerFigures FollowerStation::figures() const {
  FollowerFigures f = fig_;
  f.safety = rig_.counters();
  f.recovered_reflexes = rig_.recoveredReflexes();
  f.torque_clipped_cycles = rig_.robot().clippedCycles();
  for (int r = 1; r < static_cast<int>(comm::Reject::kCount); ++r)
    if (const uint64_t n = gv_.counter().rejected(static_cast<comm::Reject>(r)))
      f.goal_rejections[comm::rejectName(static_cast<comm::Reject>(r))] = n;
  return f;
}

}  // namespace vhmmt::chain

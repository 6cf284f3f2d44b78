#include "expert/teleop_fsm.hpp"

#include <sstream>
#include <stdexcept>

namespace vhmmt::expert {

const char* toString(TeleopState s) {
  switch (s) {
    case TeleopState::Idle: return "idle";
    case TeleopState::Alignment: return "alignment";
    case TeleopState::Calibration: return "calibration";
    case TeleopState::Indexing: return "indexing";
    case TeleopState::Teleoperation: return "teleoperation";
  }
  return "?";
}

vhmmt_msgs::sm_event_t toMsg(const TeleopTransition& t, std::int64_t seq) {
  vhmmt_msgs::sm_event_t m;
  m.utime = t.utime;
  m.seq = seq;
  m.source = "expert";
  m.from_state = toString(t.from);
  m.to_state = toString(t.to);
  m.reason = t.reason;
  m.value = t.value;
  return m;
}

TeleopFsm::TeleopFsm(const TeleopMapping& mapping, const TeleopFsmConfig& cfg) : mapping_(mapping), cfg_(cfg) {
  if (!(cfg.align_threshold_rad > 0.0)) {
    std::ostringstream os;
    os << "TeleopFsmConfig.align_threshold_rad = " << cfg.align_threshold_rad << ": must be > 0";
    throw std::invalid_argument(os.str());
  }
  if (!(cfg.align_hold_s >= 0.0)) {
    std::ostringstream os;
    os << "TeleopFsmConfig.align_hold_s = " << cfg.align_hold_s << ": must be >= 0";
    throw std::invalid_argument(os.str());
  }
}

void TeleopFsm::go(utime_t t, TeleopState to, const std::string& reason, double value) {
  if (to == state_) return;
  transitions_.push_back({t, state_, to, reason, value});
  state_ = to;
}

std::vector<TeleopTransition> TeleopFsm::takeTransitions() {
  std::vector<TeleopTransition> out;
  out.swap(transitions_);
  return out;
}

void TeleopFsm::start(utime_t t) {
  if (state_ != TeleopState::Idle || !have_robot_) return;
  sTf_hold_ = sTf_latest_;
  below_since_ = -1;
  last_log_ = -1;
  go(t, TeleopState::Alignment, "start");
}

void TeleopFsm::stop(utime_t t, const std::string& reason) { go(t, TeleopState::Idle, reason); }

bool TeleopFsm::requestCalibration(utime_t t) {
  if (state_ != TeleopState::Idle) return false;
  go(t, TeleopState::Calibration, "calibration requested");
  return true;
}

void TeleopFsm::finishCalibration(utime_t t, const Eigen::Isometry3d& sTr, const Eigen::Isometry3d& fTu) {
  if (state_ != TeleopState::Calibration) return;
  mapping_.setCalibration(sTr, fTu);
  go(t, TeleopState::Idle, "calibration done");
}

TeleopOutput TeleopFsm::step(const TeleopInput& in) {
  if (in.robot_state_valid) {
    sTf_latest_ = in.sTf_measured;
    have_robot_ = true;
  }
  const std::uint32_t pressed = in.buttons & ~prev_buttons_;
  const std::uint32_t released = prev_buttons_ & ~in.buttons;
  prev_buttons_ = in.buttons;
  handleEvents(in, pressed, released);
  // outputs of the (new) state
  return stateOutputs(in);
}

void TeleopFsm::handleEvents(const TeleopInput& in, std::uint32_t pressed, std::uint32_t released) {
  const bool mode_pressed = (pressed & cfg_.mode_button) != 0;
  switch (state_) {
    case TeleopState::Idle:
      if (mode_pressed) start(in.utime);
      break;
    case TeleopState::Calibration:
      break;  // leaves via finishCalibration()
    case TeleopState::Alignment:
      if (mode_pressed) stop(in.utime, "mode button");
      else stepAlignment(in);
      break;
    case TeleopState::Teleoperation:
      if (mode_pressed) {
        stop(in.utime, "mode button");
      } else if (pressed & cfg_.index_button) {
        sTf0_ = last_goal_;
        go(in.utime, TeleopState::Indexing, "index button pressed");
      }
      break;
    case TeleopState::Indexing:
      if (mode_pressed) {
        stop(in.utime, "mode button");
      } else if ((released & cfg_.index_button) || !(in.buttons & cfg_.index_button)) {
        mapping_.reindex(sTf0_, in.mTh, cfg_.reindex_orientation);
        go(in.utime, TeleopState::Teleoperation, "index button released");
      }
      break;
  }
}

void TeleopFsm::stepAlignment(const TeleopInput& in) {
  const double err = mapping_.alignmentError(sTf_hold_, in.mTh);
  if (last_log_ < 0 || in.utime - last_log_ >= fromSeconds(cfg_.align_log_period_s)) {
    align_log_.emplace_back(in.utime, err);
    last_log_ = in.utime;
  }
  if (err < cfg_.align_threshold_rad) {
    if (below_since_ < 0) below_since_ = in.utime;
    if (in.utime - below_since_ >= fromSeconds(cfg_.align_hold_s)) {
      mapping_.alignTo(sTf_hold_, in.mTh);
      align_log_.emplace_back(in.utime, err);
      go(in.utime, TeleopState::Teleoperation, "aligned", err);
    }
  } else {
    below_since_ = -1;
  }
}

TeleopOutput TeleopFsm::stateOutputs(const TeleopInput& in) {
  TeleopOutput out;
  out.state = state_;
  switch (state_) {
    case TeleopState::Idle:
    case TeleopState::Calibration:
      break;
    case TeleopState::Alignment:
      out.send_goal = true;
      out.sTf_goal = sTf_hold_;
      out.alignment_error_rad = mapping_.alignmentError(sTf_hold_, in.mTh);
      break;
    case TeleopState::Indexing:
      out.send_goal = true;
      out.sTf_goal = sTf0_;
      out.clutch = true;
      break;
    case TeleopState::Teleoperation:
      out.send_goal = true;
      out.sTf_goal = mapping_.commandedFlange(in.mTh);
      out.haptics_enabled = true;
      break;
  }
  if (out.send_goal) last_goal_ = out.sTf_goal;
  return out;
}

TeleopLoop::Tick TeleopLoop::step(const HandTarget& hand, const Eigen::Isometry3d& sTf_measured,
                                  bool robot_state_valid) {
  Tick t;
  t.device = dev_.step(hand, force_m_);
  TeleopInput in;
  in.utime = t.device.utime;
  in.mTh = t.device.mTh;
  in.buttons = t.device.buttons;
  in.sTf_measured = sTf_measured;
  in.robot_state_valid = robot_state_valid;
  t.teleop = fsm_.step(in);
  const TeleopMapping& map = fsm_.mapping();
  t.hip_s = map.hipInBase(t.device.mTh);
  force_m_.setZero();
  if (t.teleop.haptics_enabled && fx_) {
    if (prev_state_ != TeleopState::Teleoperation && prev_state_ != TeleopState::Indexing) fx_->reset(t.hip_s);
    t.fixture = fx_->update(t.hip_s, map.vectorToBase(t.device.velocity_mps));
    force_m_ = map.forceToMaster(t.fixture.force_n);
  }
  t.force_m = force_m_;
  prev_state_ = t.teleop.state;
  last_ = t;
  return t;
}

}  // namespace vhmmt::expert

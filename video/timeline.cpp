#include "video/timeline.hpp"

#include <algorithm>
#include <cstdio>
#include <stdexcept>

#include "comm/channels.hpp"
#include "comm/lcm_log.hpp"
#include "vhmmt_msgs/goal_pose_t.hpp"
#include "vhmmt_msgs/point_cloud_t.hpp"
#include "vhmmt_msgs/rgb_frame_t.hpp"
#include "vhmmt_msgs/robot_state_t.hpp"
#include "vhmmt_msgs/sweep_frame_t.hpp"
#include "vhmmt_msgs/us_frame_t.hpp"

namespace vhmmt::video {
namespace {

Eigen::Isometry3d pose(const double* p, const double* q) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(p[0], p[1], p[2]);
  return T;
}

ImageSample usSample(const vhmmt_msgs::us_frame_t& m, utime_t at) {
  ImageSample s;
  s.t = m.utime;
  s.at = at;
  s.image = cv::Mat(m.height, m.width, CV_8UC1, const_cast<uint8_t*>(m.pixels.data())).clone();
  s.sTi = pose(m.sTi.position, m.sTi.orientation);
  s.spacing_lateral_m = m.spacing[0];
  s.spacing_axial_m = m.spacing[1];
  s.force_n = m.contact_force;
  return s;
}

/// Decodes one record into the timeline; false if it is a known channel that fails to decode.
bool add(Timeline& tl, const comm::LogRecord& r) {
  if (r.channel == comm::ch::kRobotState) {
    vhmmt_msgs::robot_state_t m{};
    if (!r.decode(m)) return false;
    StateSample s;
    s.t = m.utime;
    s.at = r.utime;
    for (int i = 0; i < 7; ++i) s.q[i] = m.q[i];
    s.sTf = pose(m.position, m.orientation);
    s.force_n = Eigen::Vector3d(m.contact_force[0], m.contact_force[1], m.contact_force[2]).norm();
    tl.states.push_back(s);
  } else if (r.channel == comm::ch::kUsFrame) {
    vhmmt_msgs::us_frame_t m{};
    if (!r.decode(m)) return false;
    tl.us.push_back(usSample(m, r.utime));
  } else if (r.channel == comm::ch::kRgbFrame) {
    vhmmt_msgs::rgb_frame_t m{};
    if (!r.decode(m)) return false;
    ImageSample s;
    s.t = m.utime;
    s.at = r.utime;
    s.image = cv::Mat(m.height, m.width, CV_8UC3, const_cast<uint8_t*>(m.data.data())).clone();
    s.sTi = pose(m.sTr.position, m.sTr.orientation);
    tl.rgb.push_back(s);
  } else if (r.channel == comm::ch::kGoalPose) {
    vhmmt_msgs::goal_pose_t m{};
    if (!r.decode(m)) return false;
    tl.goals.push_back({m.utime, r.utime, pose(m.position, m.orientation), m.mode, m.contact_force});
  } else if (r.channel == comm::ch::kSweepFrame) {
    vhmmt_msgs::sweep_frame_t m{};
    if (!r.decode(m)) return false;
    if (m.last && !tl.sweep.empty()) return true;  // the end marker repeats the last frame
    const ImageSample s = usSample(m.frame, r.utime);
    expert::PosedImage pi;
    pi.image = s.image;
    pi.sTu = s.sTi;
    pi.spacing_lateral_m = m.frame.spacing[0];
    pi.spacing_axial_m = m.frame.spacing[1];
    pi.utime = m.frame.utime;
    tl.sweep.push_back(pi);
  } else if (r.channel == comm::ch::kPointCloud) {
    vhmmt_msgs::point_cloud_t m{};
    if (!r.decode(m) || m.x.size() != m.y.size() || m.x.size() != m.z.size()) return false;
    for (size_t i = 0; i < m.x.size(); ++i) tl.cloud.emplace_back(m.x[i], m.y[i], m.z[i]);
  }
  return true;
}

template <class V>
auto seen(const V& v, utime_t at) -> decltype(&v.front()) {
  auto it = std::upper_bound(v.begin(), v.end(), at, [](utime_t a, const auto& s) { return a < s.at; });
  return it == v.begin() ? nullptr : &*(it - 1);
}

}  // namespace

Timeline Timeline::load(const std::string& path) {
  Timeline tl;
  tl.path = path;
  comm::LogReader reader(path);
  comm::LogRecord r;
  while (reader.next(r))
    if (!add(tl, r)) ++tl.bad_messages;
  tl.corrupt_regions = reader.corruptRegions();
  tl.corrupt_bytes = reader.corruptBytes();
  tl.truncated_bytes = reader.fileBytes() - reader.goodBytes();
  if (tl.bad_messages + tl.corrupt_regions + tl.truncated_bytes > 0)
    std::fprintf(stderr, "%s: damaged log, replayed what is intact: %llu messages failed to decode, %llu corrupt "
                 "regions (%llu bytes) skipped, %llu bytes of a cut last event\n", path.c_str(),
                 (unsigned long long)tl.bad_messages, (unsigned long long)tl.corrupt_regions,
                 (unsigned long long)tl.corrupt_bytes, (unsigned long long)tl.truncated_bytes);
  if (tl.states.empty()) throw std::runtime_error(path + ": no ROBOT_STATE messages (not a vhmmt run log?)");
  auto by_t = [](const StateSample& a, const StateSample& b) { return a.t < b.t; };
  tl.t_begin = std::min_element(tl.states.begin(), tl.states.end(), by_t)->t;
  tl.t_end = std::max_element(tl.states.begin(), tl.states.end(), by_t)->t;
  return tl;
}

const StateSample& Timeline::stateAt(utime_t t) const {
  auto it = std::lower_bound(states.begin(), states.end(), t, [](const StateSample& s, utime_t x) { return s.t < x; });
  if (it == states.end()) return states.back();
  if (it != states.begin() && (t - (it - 1)->t) < (it->t - t)) return *(it - 1);
  return *it;
}

ctrl::Vec7 Timeline::qAt(utime_t t) const {
  auto it = std::lower_bound(states.begin(), states.end(), t, [](const StateSample& s, utime_t x) { return s.t < x; });
  if (it == states.begin()) return it->q;
  if (it == states.end()) return states.back().q;
  const StateSample &a = *(it - 1), &b = *it;
  const double u = b.t > a.t ? double(t - a.t) / double(b.t - a.t) : 1.0;
  return a.q + u * (b.q - a.q);
}

const StateSample* Timeline::stateSeen(utime_t at) const { return seen(states, at); }
const ImageSample* Timeline::imageSeen(const std::vector<ImageSample>& v, utime_t at) const { return seen(v, at); }
const GoalSample* Timeline::goalSeen(utime_t at) const { return seen(goals, at); }

}  // namespace vhmmt::video

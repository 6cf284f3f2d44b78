// GoalValidator and InputValidator: bad messages are rejected, counted by reason, logged rate-limited.
#include "comm/validate.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

using namespace vhmmt;
using namespace vhmmt::comm;
using vhmmt_msgs::goal_pose_t;

namespace {
goal_pose_t goal(int64_t seq, utime_t t, double x = 0.4, double y = 0.0, double z = 0.3) {
  goal_pose_t g{};
  g.utime = t;
  g.seq = seq;
  g.position[0] = x;
  g.position[1] = y;
  g.position[2] = z;
  g.orientation[0] = 1.0;
  g.mode = 4;
  return g;
}
struct Lines {
  std::vector<std::string> v;
  RateLimitedLog::Sink sink() {
    return [this](const std::string& s) { v.push_back(s); };
  }
};
}  // namespace

TEST(GoalValidator, AcceptsAStreamOfGoodGoals) {
  GoalValidator v;
  for (int i = 0; i < 100; ++i) EXPECT_EQ(v.check(goal(i, i * 2000, 0.4 + i * 1e-4), i * 2000 + 300), Reject::None);
  EXPECT_EQ(v.counter().accepted(), 100u);
  EXPECT_EQ(v.counter().rejectedTotal(), 0u);
}

TEST(GoalValidator, RejectsEachBadKindAndCounts) {
  Lines lines;
  GoalLimits l;
  l.fresh.expected_delay_us = 500000;
  l.fresh.max_age_us = 100000;
  GoalValidator v(l, "GOAL_POSE", 1000000, lines.sink());
  const utime_t now = 10000000;
  const utime_t t = now - 500000;  // sent one link delay ago
  ASSERT_EQ(v.check(goal(10, t), now), Reject::None);

  EXPECT_EQ(v.check(goal(11, now - 700000), now), Reject::Stale);
  EXPECT_EQ(v.check(goal(12, now + 100000), now), Reject::Future);
  EXPECT_EQ(v.check(goal(10, t + 1), now), Reject::Sequence);  // duplicate seq
  EXPECT_EQ(v.check(goal(9, t + 1), now), Reject::Sequence);   // older seq
  auto g = goal(13, t + 2);
  g.position[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(v.check(g, now), Reject::NonFinite);
  g = goal(14, t + 3);
  g.orientation[2] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(v.check(g, now), Reject::NonFinite);
  g = goal(15, t + 4);
  g.orientation[0] = 0.9;  // norm 0.9
  EXPECT_EQ(v.check(g, now), Reject::Quaternion);
  EXPECT_EQ(v.check(goal(16, t + 5, 0.4, 0.0, 2.0), now), Reject::Workspace);     // above the box
  EXPECT_EQ(v.check(goal(17, t + 6, 0.9, 0.6, 0.3), now), Reject::Workspace);     // in the box, outside the sphere
  EXPECT_EQ(v.check(goal(18, t + 1000, 0.6, 0.0, 0.3), now), Reject::Jump);       // 20 cm in 1 ms
  g = goal(19, t + 1000);
  g.orientation[0] = std::cos(0.25);
  g.orientation[3] = std::sin(0.25);  // 0.5 rad about z in 1 ms
  EXPECT_EQ(v.check(g, now), Reject::Jump);
  g = goal(20, t + 1000);
  g.mode = 9;
  EXPECT_EQ(v.check(g, now), Reject::Field);
  // corrupted bytes
  auto bytes = encode(goal(21, t + 1000));
  goal_pose_t out;
  EXPECT_EQ(v.checkRaw(bytes.data(), bytes.size() - 1, now, out), Reject::Corrupt);  // truncated
  auto bad = bytes;
  bad[0] ^= 0xff;  // fingerprint
  EXPECT_EQ(v.checkRaw(bad.data(), bad.size(), now, out), Reject::Corrupt);
  bad = bytes;
  bad.push_back(7);  // wrong size
  EXPECT_EQ(v.checkRaw(bad.data(), bad.size(), now, out), Reject::Corrupt);
  // and a good one still goes through after all that (small move, later seq)
  EXPECT_EQ(v.checkRaw(bytes.data(), bytes.size(), now, out), Reject::None);
  EXPECT_EQ(out.seq, 21);

  const auto& c = v.counter();
  EXPECT_EQ(c.accepted(), 2u);
  EXPECT_EQ(c.rejected(Reject::Stale), 1u);
  EXPECT_EQ(c.rejected(Reject::Future), 1u);
  EXPECT_EQ(c.rejected(Reject::Sequence), 2u);
  EXPECT_EQ(c.rejected(Reject::NonFinite), 2u);
  EXPECT_EQ(c.rejected(Reject::Quaternion), 1u);
  EXPECT_EQ(c.rejected(Reject::Workspace), 2u);
  EXPECT_EQ(c.rejected(Reject::Jump), 2u);
  EXPECT_EQ(c.rejected(Reject::Field), 1u);
  EXPECT_EQ(c.rejected(Reject::Corrupt), 3u);
  EXPECT_EQ(c.rejectedTotal(), 15u);
  // one line per reason within the interval
  EXPECT_EQ(lines.v.size(), 9u);
  EXPECT_NE(c.summary().find("corrupt 3"), std::string::npos);
}

TEST(GoalValidator, JumpLimitGrowsWithTimeAndReferenceCanBeSet) {
  GoalValidator v;
  v.setReference({0.4, 0.0, 0.3}, {1, 0, 0, 0}, 0);
  EXPECT_EQ(v.check(goal(0, 1000, 0.45, 0.0, 0.3), 1000), Reject::Jump);   // 5 cm in 1 ms
  EXPECT_EQ(v.check(goal(1, 100000, 0.45, 0.0, 0.3), 100000), Reject::None);  // 5 cm in 100 ms: ok (1 + 5 cm)
  v.reset();
  EXPECT_EQ(v.check(goal(0, 200000, 0.2, 0.1, 0.4), 200000), Reject::None);  // fresh start: seq and reference forgotten
}

TEST(RateLimitedLog, SuppressesAndReports) {
  Lines lines;
  RateLimitedLog log(1000000, lines.sink());
  for (int i = 0; i < 100; ++i) log.log("k", "line", i * 1000);
  EXPECT_EQ(lines.v.size(), 1u);
  log.log("k", "line", 2000000);
  ASSERT_EQ(lines.v.size(), 2u);
  EXPECT_NE(lines.v[1].find("99 similar suppressed"), std::string::npos);
  log.log("other", "x", 2000001);
  EXPECT_EQ(lines.v.size(), 3u);
  EXPECT_EQ(log.suppressed(), 99u);
}

TEST(InputValidator, ChecksStateAndImages) {
  Lines lines;
  InputValidator::Limits l;
  l.fresh.expected_delay_us = 1000000;
  InputValidator v(l, 1000000, lines.sink());
  const utime_t now = 5000000, t = now - 1000000;
  vhmmt_msgs::robot_state_t s{};
  s.utime = t;
  s.seq = 1;
  s.orientation[0] = 1;
  EXPECT_EQ(v.check(s, now), Reject::None);
  s.seq = 2;
  s.q[3] = NAN;
  EXPECT_EQ(v.check(s, now), Reject::NonFinite);
  s.q[3] = 0;
  s.utime = now - 2000000;
  EXPECT_EQ(v.check(s, now), Reject::Stale);
  s.utime = t;
  s.seq = 1;
  EXPECT_EQ(v.check(s, now), Reject::Sequence);

  vhmmt_msgs::us_frame_t f{};
  f.utime = t;
  f.seq = 1;
  f.width = 256;
  f.height = 384;
  f.num_pixels = 256 * 384;
  f.pixels.assign(f.num_pixels, 100);
  f.spacing[0] = f.spacing[1] = 1.5e-4;
  f.sTi.orientation[0] = 1;
  EXPECT_EQ(v.check(f, now), Reject::None);
  f.seq = 2;
  f.width = 255;  // inconsistent with num_pixels
  EXPECT_EQ(v.check(f, now), Reject::Field);
  f.width = 256;
  f.spacing[0] = 0;
  EXPECT_EQ(v.check(f, now), Reject::Field);
  f.spacing[0] = 1.5e-4;
  f.sTi.orientation[1] = 1;
  EXPECT_EQ(v.check(f, now), Reject::Quaternion);
  f.sTi.orientation[1] = 0;
  auto bytes = encode(f);
  vhmmt_msgs::us_frame_t out;
  EXPECT_EQ(v.checkRaw(bytes.data(), bytes.size() / 2, now, out), Reject::Corrupt);
  EXPECT_EQ(v.checkRaw(bytes.data(), bytes.size(), now, out), Reject::None);

  vhmmt_msgs::depth_frame_t d{};
  d.utime = t;
  d.seq = 1;
  d.width = 4;
  d.height = 2;
  d.num_pixels = 8;
  d.depth.assign(8, 0.5f);
  d.fx = d.fy = 300;
  d.sTr.orientation[0] = 1;
  EXPECT_EQ(v.check(d, now), Reject::None);
  d.seq = 2;
  d.depth[3] = -1.0f;
  EXPECT_EQ(v.check(d, now), Reject::Field);

  vhmmt_msgs::sweep_frame_t sw{};
  sw.utime = 0;  // sweeps skip the age check
  sw.sweep_id = 1;
  sw.index = 0;
  sw.count = 2;
  sw.frame = f;
  EXPECT_EQ(v.check(sw, now), Reject::None);
  sw.index = 2;
  EXPECT_EQ(v.check(sw, now), Reject::Field);
  sw.index = 0;
  EXPECT_EQ(v.check(sw, now), Reject::Sequence);
  sw.index = 1;
  EXPECT_EQ(v.check(sw, now), Reject::None);
  // the most negative sweep id with a negative index: a field rejection (its sequence number
  // would overflow int64; found by fuzz_lcm, tests/fuzz/regressions/lcm_sweep_seq_overflow)
  sw.sweep_id = std::numeric_limits<int32_t>::min();
  sw.index = -1;
  EXPECT_EQ(v.check(sw, now), Reject::Field);

  EXPECT_EQ(v.robotState().accepted(), 1u);
  EXPECT_EQ(v.robotState().rejectedTotal(), 3u);
  EXPECT_EQ(v.counter("us_frame").rejected(Reject::Corrupt), 1u);
  EXPECT_EQ(v.counter("us_frame").rejected(Reject::Field), 2u);
  EXPECT_FALSE(v.summary().empty());
}

TEST(GoalLimits, FromConfig) {
  auto c = Config::parse(
      "expected_delay_ms: 1000\nmax_age_ms: 50\nworkspace_min: [0, -0.5, 0]\nworkspace_max: [0.8, 0.5, 0.8]\n"
      "sphere_radius: 0\nmax_jump_m: 0.02\n",
      "goal.yaml");
  auto l = GoalLimits::fromConfig(c);
  c.finish();
  EXPECT_EQ(l.fresh.expected_delay_us, 1000000);
  EXPECT_EQ(l.fresh.max_age_us, 50000);
  EXPECT_DOUBLE_EQ(l.box_max.z(), 0.8);
  EXPECT_DOUBLE_EQ(l.max_jump_m, 0.02);
  auto bad = Config::parse("workspace_min: [1, 1, 1]\nworkspace_max: [0, 0, 0]\n", "bad.yaml");
  EXPECT_THROW(GoalLimits::fromConfig(bad), ConfigError);
}

#include "comm/link.hpp"

// End to end in lockstep: bad goals sent by the expert cross the delayed link and are rejected
// and counted at the follower; good ones pass.
TEST(GoalValidator, AtTheFollowerSideOfTheLockstepLink) {
  SimClock clock;
  LinkParams p;
  p.delay_us = 500000;
  LockstepLink link(LinkConfig::symmetric(p), 1, clock);
  GoalLimits l;
  l.fresh.expected_delay_us = 500000;
  l.fresh.max_age_us = 50000;
  Lines lines;
  GoalValidator v(l, "GOAL_POSE", 1000000, lines.sink());
  std::vector<int64_t> accepted;
  link.follower().subscribe<goal_pose_t>(
      "GOAL_POSE",
      [&](const std::string&, const goal_pose_t& g, utime_t) {
        if (v.check(g, clock.now()) == Reject::None) accepted.push_back(g.seq);
      },
      [&](const std::string&, size_t n) { v.countCorrupt(n, clock.now()); });
  for (int i = 0; i < 100; ++i) {
    const utime_t t = i * 10000;
    clock.set(t);
    goal_pose_t g = goal(i, t, 0.4 + 1e-4 * i);
    switch (i % 10) {
      case 1: g.utime = t - 100000; break;            // stale on arrival (600 ms old)
      case 2: g.position[0] = NAN; break;             // NaN
      case 3: g.orientation[0] = 0.5; break;          // not unit
      case 4: g.position[2] = -0.5; break;            // below the workspace
      case 5: g.position[1] = 0.3; break;             // far jump
      default: break;
    }
    if (i % 10 == 6) {
      auto b = encode(g);
      link.expert().publishRaw("GOAL_POSE", b.data(), b.size() - 10);  // truncated
    } else if (i % 10 == 7) {
      auto b = encode(g);
      b[3] ^= 0x5a;  // bad fingerprint
      link.expert().publishRaw("GOAL_POSE", b.data(), b.size());
    } else {
      link.expert().publish("GOAL_POSE", g);
    }
    link.pump();
  }
  for (int k = 0; k < 600; ++k) {
    clock.advance(1000);
    link.pump();
  }
  const auto& c = v.counter();
  EXPECT_EQ(c.accepted(), 30u);  // i % 10 in {0, 8, 9}
  EXPECT_EQ(c.rejected(Reject::Stale), 10u);
  EXPECT_EQ(c.rejected(Reject::NonFinite), 10u);
  EXPECT_EQ(c.rejected(Reject::Quaternion), 10u);
  EXPECT_EQ(c.rejected(Reject::Workspace), 10u);
  EXPECT_EQ(c.rejected(Reject::Jump), 10u);
  EXPECT_EQ(c.rejected(Reject::Corrupt), 20u);
  EXPECT_EQ(link.follower().decodeErrorsTotal(), 20u);
  for (auto s : accepted) EXPECT_TRUE(s % 10 == 0 || s % 10 >= 8) << s;
}

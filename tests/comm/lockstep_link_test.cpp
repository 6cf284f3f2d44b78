// LockstepLink: two private memq:// instances joined by the delay line on the simulated clock.
#include <gtest/gtest.h>

#include "comm/link.hpp"
#include "vhmmt_msgs/goal_pose_t.hpp"
#include "vhmmt_msgs/robot_state_t.hpp"

using namespace vhmmt;
using namespace vhmmt::comm;
using vhmmt_msgs::goal_pose_t;
using vhmmt_msgs::robot_state_t;

namespace {
goal_pose_t goal(int64_t seq, utime_t t) {
  goal_pose_t g{};
  g.utime = t;
  g.seq = seq;
  g.position[0] = 0.4;
  g.position[2] = 0.3;
  g.orientation[0] = 1.0;
  g.mode = 4;
  return g;
}
}  // namespace

TEST(Transport, MemqIsPrivatePerInstance) {
  Transport a("memq://"), b("memq://");
  int got_a = 0, got_b = 0;
  a.subscribeRaw("X", [&](const std::string&, const uint8_t*, size_t, utime_t) { ++got_a; });
  b.subscribeRaw("X", [&](const std::string&, const uint8_t*, size_t, utime_t) { ++got_b; });
  uint8_t d[3] = {1, 2, 3};
  a.publishRaw("X", d, 3);
  EXPECT_EQ(a.drain() + b.drain(), 1);
  EXPECT_EQ(got_a, 1);
  EXPECT_EQ(got_b, 0);
  EXPECT_EQ(a.handleTimeout(0), 0);
}

TEST(Transport, TypedSubscribeCountsUndecodable) {
  Transport t("memq://");
  int good = 0, bad = 0;
  t.subscribe<goal_pose_t>(
      "GOAL_POSE", [&](const std::string&, const goal_pose_t& g, utime_t) { good += g.seq == 5; },
      [&](const std::string&, size_t) { ++bad; });
  auto g = goal(5, 0);
  t.publish("GOAL_POSE", g);
  robot_state_t s{};
  t.publish("GOAL_POSE", s);  // wrong type: fingerprint mismatch
  auto bytes = encode(g);
  t.publishRaw("GOAL_POSE", bytes.data(), bytes.size() - 3);  // truncated
  bytes.push_back(0);
  t.publishRaw("GOAL_POSE", bytes.data(), bytes.size());  // trailing byte
  t.drain();
  EXPECT_EQ(good, 1);
  EXPECT_EQ(bad, 3);
  EXPECT_EQ(t.decodeErrorsTotal(), 3u);
}

TEST(Transport, BadUrlThrows) { EXPECT_THROW(Transport("nonsense://x"), std::runtime_error); }

class LockstepDelay : public ::testing::TestWithParam<utime_t> {};

TEST_P(LockstepDelay, ExactToTheMicrosecond) {
  const utime_t delay = GetParam();
  LinkParams p;
  p.delay_us = delay;
  SimClock clock;
  LockstepLink link(LinkConfig::symmetric(p), 1, clock);
  std::vector<utime_t> e2f_lat, f2e_lat;
  link.follower().subscribe<goal_pose_t>("GOAL_POSE", [&](const std::string&, const goal_pose_t& g, utime_t) {
    e2f_lat.push_back(clock.now() - g.utime);
    robot_state_t s{};
    s.utime = clock.now();
    s.seq = g.seq;
    s.orientation[0] = 1;
    link.follower().publish("ROBOT_STATE", s);  // reply from inside the callback
  });
  link.expert().subscribe<robot_state_t>("ROBOT_STATE", [&](const std::string&, const robot_state_t& s, utime_t) {
    f2e_lat.push_back(clock.now() - s.utime);
  });
  int sent = 0;
  for (utime_t t = 0; t <= 3 * delay + 200000; t += 1000) {  // 1 kHz lockstep ticks
    clock.set(t);
    if (t % 10000 == 0 && t < 100000) link.expert().publish("GOAL_POSE", goal(sent++, t));
    link.pump();
  }
  ASSERT_EQ(static_cast<int>(e2f_lat.size()), sent);
  ASSERT_EQ(static_cast<int>(f2e_lat.size()), sent);
  for (auto l : e2f_lat) EXPECT_EQ(l, delay);
  for (auto l : f2e_lat) EXPECT_EQ(l, delay);
  EXPECT_EQ(link.statsE2F().delivered, static_cast<uint64_t>(sent));
  EXPECT_EQ(link.statsF2E().delay_max_us, delay);
}

INSTANTIATE_TEST_SUITE_P(Delays, LockstepDelay, ::testing::Values(0, 1000, 500000, 1000000));

TEST(LockstepLink, OddDelayExactWhenPumpedAtNextDelivery) {
  LinkParams p;
  p.delay_us = 1234;
  p.jitter_us = 377;
  p.reorder = true;
  SimClock clock;
  LockstepLink link(LinkConfig::symmetric(p), 11, clock);
  std::vector<std::pair<utime_t, utime_t>> got;  // (receive time, send time)
  link.follower().subscribe<goal_pose_t>("GOAL_POSE", [&](const std::string&, const goal_pose_t& g, utime_t) {
    got.emplace_back(clock.now(), g.utime);
  });
  for (int i = 0; i < 200; ++i) {
    clock.set(i * 1000);
    link.expert().publish("GOAL_POSE", goal(i, clock.now()));
    link.pump();
    // deliver everything due before the next tick at its exact time
    while (link.nextDelivery() < (i + 1) * 1000) {
      clock.set(link.nextDelivery());
      link.pump();
    }
  }
  while (link.nextDelivery() != DelayLine::kNever) {
    clock.set(link.nextDelivery());
    link.pump();
  }
  ASSERT_EQ(got.size(), 200u);
  // the delay line's own record of each packet's delay matches what the subscriber saw
  utime_t sum = 0;
  for (auto& [r, s] : got) {
    EXPECT_GE(r - s, 1234 - 377);
    EXPECT_LE(r - s, 1234 + 377);
    sum += r - s;
  }
  EXPECT_EQ(sum, link.statsE2F().delay_sum_us);
}

TEST(LockstepLink, DeterministicWithSeed) {
  auto run = [](uint64_t seed) {
    LinkParams p;
    p.delay_us = 20000;
    p.jitter_us = 5000;
    p.reorder = true;
    p.loss = 0.3;
    p.burst = 2;
    SimClock clock;
    LockstepLink link(LinkConfig::symmetric(p), seed, clock);
    std::vector<std::pair<int64_t, utime_t>> got;
    link.follower().subscribe<goal_pose_t>("GOAL_POSE", [&](const std::string&, const goal_pose_t& g, utime_t) {
      got.emplace_back(g.seq, clock.now());
    });
    for (int i = 0; i < 2000; ++i) {
      clock.set(i * 1000);
      link.expert().publish("GOAL_POSE", goal(i, clock.now()));
      link.pump();
    }
    for (int i = 0; i < 100; ++i) {
      clock.advance(1000);
      link.pump();
    }
    return got;
  };
  auto a = run(5), b = run(5), c = run(6);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  EXPECT_GT(a.size(), 1100u);
  EXPECT_LT(a.size(), 1700u);
}

TEST(LockstepLink, ChannelsOnlyCrossInTheirDirection) {
  SimClock clock;
  LinkConfig cfg;
  cfg.channels = "GOAL_POSE|ROBOT_STATE";
  LockstepLink link(cfg, 1, clock);
  int follower_goal = 0, expert_goal = 0, follower_cmd = 0, expert_state = 0;
  auto counter = [](int& n) { return [&n](const std::string&, const uint8_t*, size_t, utime_t) { ++n; }; };
  link.follower().subscribeRaw("GOAL_POSE", counter(follower_goal));
  link.expert().subscribeRaw("GOAL_POSE", counter(expert_goal));
  link.follower().subscribeRaw("CONTROL_CMD", counter(follower_cmd));
  link.expert().subscribeRaw("ROBOT_STATE", counter(expert_state));
  uint8_t d[4] = {};
  link.expert().publishRaw("GOAL_POSE", d, 4);
  link.expert().publishRaw("CONTROL_CMD", d, 4);   // e2f channel, but filtered out
  link.expert().publishRaw("ROBOT_STATE", d, 4);   // f2e channel published on the wrong side: stays local
  link.pump();
  EXPECT_EQ(follower_goal, 1);
  EXPECT_EQ(expert_goal, 1);  // the expert's local subscriber still sees its own message
  EXPECT_EQ(follower_cmd, 0);
  EXPECT_EQ(expert_state, 1);  // local only
  EXPECT_EQ(link.relay().filtered(), 1u);
  EXPECT_EQ(link.statsE2F().delivered, 1u);
}

TEST(LinkConfig, FromConfigPerDirection) {
  auto c = Config::parse("delay_ms: 500\nloss: 0.01\nf2e:\n  delay_ms: 700\n  jitter_ms: 3\nchannels: 'GOAL_POSE|US_FRAME'\n",
                         "link.yaml");
  auto l = LinkConfig::fromConfig(c);
  c.finish();
  EXPECT_EQ(l.e2f.delay_us, 500000);
  EXPECT_EQ(l.f2e.delay_us, 700000);
  EXPECT_EQ(l.f2e.jitter_us, 3000);
  EXPECT_DOUBLE_EQ(l.f2e.loss, 0.01);
  EXPECT_EQ(l.channels, "GOAL_POSE|US_FRAME");
  auto bad = Config::parse("channels: '('\n", "bad.yaml");
  EXPECT_THROW(LinkConfig::fromConfig(bad), ConfigError);
}

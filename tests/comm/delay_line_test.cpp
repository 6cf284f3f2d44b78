// DelayLine: exact delays, FIFO under jitter unless reordering, loss models, bandwidth, seeds.
#include "comm/delay_line.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace vhmmt;
using namespace vhmmt::comm;

namespace {
std::vector<Packet> runAll(DelayLine& dl, int n, utime_t period, size_t size = 10) {
  std::vector<uint8_t> buf(size, 0);
  std::vector<Packet> out;
  for (int i = 0; i < n; ++i) {
    buf[0] = static_cast<uint8_t>(i);
    dl.push("X", buf.data(), buf.size(), i * period);
  }
  dl.release(DelayLine::kNever - 1, [&](const Packet& p) { out.push_back(p); });
  return out;
}
}  // namespace

TEST(DelayLine, FixedDelayIsExact) {
  LinkParams p;
  p.delay_us = 500000;
  DelayLine dl(p, 1);
  std::vector<uint8_t> msg{1, 2, 3};
  EXPECT_TRUE(dl.push("GOAL_POSE", msg.data(), msg.size(), 1000));
  EXPECT_EQ(dl.nextRelease(), 501000);
  int got = 0;
  EXPECT_EQ(dl.release(500999, [&](const Packet&) { ++got; }), 0u);
  EXPECT_EQ(dl.release(501000, [&](const Packet& pk) {
    ++got;
    EXPECT_EQ(pk.channel, "GOAL_POSE");
    EXPECT_EQ(pk.data, msg);
    EXPECT_EQ(pk.release - pk.arrival, 500000);
  }),
            1u);
  EXPECT_EQ(got, 1);
  EXPECT_EQ(dl.nextRelease(), DelayLine::kNever);
}

TEST(DelayLine, JitterWithoutReorderKeepsOrder) {
  LinkParams p;
  p.delay_us = 10000;
  p.jitter_us = 5000;
  DelayLine dl(p, 7);
  auto out = runAll(dl, 1000, 100);
  ASSERT_EQ(out.size(), 1000u);
  for (size_t i = 1; i < out.size(); ++i) EXPECT_GT(out[i].id, out[i - 1].id);
  EXPECT_EQ(dl.stats().reordered, 0u);
  for (auto& pk : out) EXPECT_GE(pk.release - pk.arrival, 5000);
}

TEST(DelayLine, JitterWithReorderReorders) {
  LinkParams p;
  p.delay_us = 10000;
  p.jitter_us = 5000;
  p.reorder = true;
  DelayLine dl(p, 7);
  auto out = runAll(dl, 1000, 100);
  ASSERT_EQ(out.size(), 1000u);
  EXPECT_GT(dl.stats().reordered, 100u);
  double sum = 0;
  for (auto& pk : out) {
    const utime_t d = pk.release - pk.arrival;
    EXPECT_GE(d, 5000);
    EXPECT_LE(d, 15000);
    sum += d;
  }
  EXPECT_NEAR(sum / out.size(), 10000.0, 300.0);
  for (size_t i = 1; i < out.size(); ++i) EXPECT_GE(out[i].release, out[i - 1].release);
}

TEST(DelayLine, NormalJitterHasConfiguredSpread) {
  LinkParams p;
  p.delay_us = 50000;
  p.jitter_us = 4000;
  p.jitter_dist = JitterDist::Normal;
  p.reorder = true;
  DelayLine dl(p, 3);
  auto out = runAll(dl, 20000, 10);
  double s = 0, s2 = 0;
  for (auto& pk : out) {
    const double d = static_cast<double>(pk.release - pk.arrival);
    s += d;
    s2 += d * d;
  }
  const double m = s / out.size(), sd = std::sqrt(s2 / out.size() - m * m);
  EXPECT_NEAR(m, 50000, 150);
  EXPECT_NEAR(sd, 4000, 150);
}

TEST(DelayLine, BernoulliLossRate) {
  LinkParams p;
  p.loss = 0.1;
  DelayLine dl(p, 42);
  auto out = runAll(dl, 100000, 10);
  const double loss = 1.0 - out.size() / 100000.0;
  EXPECT_NEAR(loss, 0.1, 0.005);
  EXPECT_EQ(dl.stats().dropped_loss + dl.stats().delivered, 100000u);
}

TEST(DelayLine, GilbertElliottLossIsBursty) {
  LinkParams p;
  p.loss = 0.1;
  p.burst = 8.0;
  DelayLine dl(p, 42);
  std::vector<uint8_t> b(4);
  std::vector<bool> lost;
  for (int i = 0; i < 200000; ++i) lost.push_back(!dl.push("X", b.data(), b.size(), i));
  int bursts = 0, nlost = 0;
  for (size_t i = 0; i < lost.size(); ++i) {
    nlost += lost[i];
    if (lost[i] && (i == 0 || !lost[i - 1])) ++bursts;
  }
  EXPECT_NEAR(nlost / 200000.0, 0.1, 0.01);
  EXPECT_NEAR(static_cast<double>(nlost) / bursts, 8.0, 0.6);
  EXPECT_NEAR(p.expectedLoss(), 0.1, 1e-12);
}

TEST(DelayLine, ExplicitGilbertElliott) {
  LinkParams p;
  p.ge_p = 0.01;
  p.ge_r = 0.2;
  p.ge_loss_good = 0.01;
  p.ge_loss_bad = 0.5;
  DelayLine dl(p, 5);
  auto out = runAll(dl, 200000, 1);
  EXPECT_NEAR(1.0 - out.size() / 200000.0, p.expectedLoss(), 0.01);
}

TEST(DelayLine, BandwidthSerialises) {
  LinkParams p;
  p.bandwidth_bps = 8e6;  // 1 byte per us
  p.delay_us = 1000;
  DelayLine dl(p, 1);
  std::vector<uint8_t> big(10000);
  dl.push("A", big.data(), big.size(), 0);
  dl.push("B", big.data(), big.size(), 0);
  std::vector<Packet> out;
  dl.release(DelayLine::kNever - 1, [&](const Packet& pk) { out.push_back(pk); });
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].release, 10000 + 1000);
  EXPECT_EQ(out[1].release, 20000 + 1000);
}

TEST(DelayLine, QueueLimitDrops) {
  LinkParams p;
  p.bandwidth_bps = 8e6;
  p.queue_limit_bytes = 25000;
  DelayLine dl(p, 1);
  std::vector<uint8_t> big(10000);
  int accepted = 0;
  for (int i = 0; i < 10; ++i) accepted += dl.push("A", big.data(), big.size(), 0);
  EXPECT_EQ(accepted, 3);  // backlogs 0, 10 kB, 20 kB accepted; 30 kB > 25 kB dropped
  EXPECT_EQ(dl.stats().dropped_queue, 7u);
}

TEST(DelayLine, SameSeedSameRun) {
  LinkParams p;
  p.delay_us = 1000;
  p.jitter_us = 800;
  p.reorder = true;
  p.loss = 0.2;
  p.burst = 3;
  DelayLine a(p, 99), b(p, 99), c(p, 100);
  auto oa = runAll(a, 5000, 50), ob = runAll(b, 5000, 50), oc = runAll(c, 5000, 50);
  ASSERT_EQ(oa.size(), ob.size());
  for (size_t i = 0; i < oa.size(); ++i) {
    EXPECT_EQ(oa[i].id, ob[i].id);
    EXPECT_EQ(oa[i].release, ob[i].release);
  }
  bool differ = oa.size() != oc.size();
  for (size_t i = 0; !differ && i < oa.size(); ++i) differ = oa[i].release != oc[i].release;
  EXPECT_TRUE(differ);
}

TEST(DelayLine, BadParametersThrow) {
  LinkParams p;
  p.loss = 1.5;
  EXPECT_THROW(DelayLine(p, 1), std::invalid_argument);
  p = {};
  p.delay_us = -1;
  EXPECT_THROW(DelayLine(p, 1), std::invalid_argument);
  p = {};
  p.burst = 0.5;
  EXPECT_THROW(DelayLine(p, 1), std::invalid_argument);
}

TEST(LinkParams, FromConfig) {
  auto c = Config::parse("delay_ms: 500\njitter_ms: 2\njitter: normal\nreorder: true\nloss: 0.05\nburst: 4\n"
                         "bandwidth_kbps: 1000\n",
                         "t.yaml");
  auto p = LinkParams::fromConfig(c);
  c.finish();
  EXPECT_EQ(p.delay_us, 500000);
  EXPECT_EQ(p.jitter_us, 2000);
  EXPECT_EQ(p.jitter_dist, JitterDist::Normal);
  EXPECT_TRUE(p.reorder);
  EXPECT_DOUBLE_EQ(p.loss, 0.05);
  EXPECT_DOUBLE_EQ(p.burst, 4);
  EXPECT_DOUBLE_EQ(p.bandwidth_bps, 1e6);
  auto bad = Config::parse("loss: 2\n", "bad.yaml");
  EXPECT_THROW(LinkParams::fromConfig(bad), ConfigError);
}

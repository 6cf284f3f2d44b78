// Input that cannot hurt: overflow-safe time stamps, the motion guards of GoalValidator, the
// link faults of DelayLine (outages, delay spikes), and the strict YAML reader (types,
// duplicate keys, files that are not files, cross-field checks).
#include <gtest/gtest.h>

#include <climits>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "comm/config.hpp"
#include "comm/delay_line.hpp"
#include "comm/transport.hpp"
#include "comm/validate.hpp"

using namespace vhmmt;
using namespace vhmmt::comm;

namespace {
vhmmt_msgs::goal_pose_t goal(int64_t seq, utime_t t, double x = 0.5, double y = 0.0, double z = 0.3) {
  vhmmt_msgs::goal_pose_t g{};
  g.utime = t;
  g.seq = seq;
  g.position[0] = x;
  g.position[1] = y;
  g.position[2] = z;
  g.orientation[0] = 1.0;
  g.mode = 4;
  return g;
}
std::string errorOf(const std::string& yaml) {
  try {
    Config c = Config::parse(yaml, "s.yaml");
    Config safety = c.child("safety");
    safety.getDouble("force_limit_n", 30.0);
    for (const Config& w : c.child("waypoints").elements()) w.getDouble("t_s", 0.0);
    c.finish();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

// ---------------------------------------------------------------- time stamps

TEST(Freshness, Int64MinStampIsStaleNotFuture) {
  // before the fix: now - INT64_MIN overflowed to a negative age, counted as "future"
  GoalValidator v;
  EXPECT_EQ(v.check(goal(1, INT64_MIN), 1000000), Reject::Stale);
  EXPECT_EQ(v.check(goal(2, INT64_MAX), 1000000), Reject::Future);
  EXPECT_EQ(v.check(goal(3, INT64_MIN), INT64_MIN), Reject::None);  // same instant: fresh
  EXPECT_EQ(v.check(goal(4, 1000000), INT64_MAX), Reject::Stale);
  FreshnessGuard g;
  std::string d;
  EXPECT_EQ(g.check(INT64_MIN, 1, INT64_MAX, &d), Reject::Stale) << d;
  EXPECT_EQ(g.check(INT64_MAX, 1, INT64_MIN, &d), Reject::Future) << d;
}

TEST(Freshness, JumpReferenceAtTheEndsOfTime) {
  GoalValidator v;
  FreshnessLimits f;
  f.max_age_us = -1;  // no age check: the jump allowance sees the extreme time difference
  GoalLimits l;
  l.fresh = f;
  GoalValidator w(l);
  EXPECT_EQ(w.check(goal(1, INT64_MAX), 0), Reject::None);
  EXPECT_EQ(w.check(goal(2, INT64_MIN, 0.9), 0), Reject::Jump);  // dt clamps to 0: 0.4 m jump
}

// ---------------------------------------------------------------- motion guards

TEST(GoalGuards, PenetrationFloorAndBaseKeepout) {
  GoalLimits l;
  l.surface_plane = true;
  l.surface_point = {0.5, 0.0, 0.06};
  l.max_penetration_m = 0.02;
  l.fTu.translation() = Eigen::Vector3d(0, 0, 0.1);  // probe face 10 cm along the flange z
  l.max_jump_m = 10;
  GoalValidator v(l);
  auto down = [](vhmmt_msgs::goal_pose_t g) {  // flange z pointing down
    g.orientation[0] = 0.0;
    g.orientation[1] = 1.0;
    return g;
  };
  EXPECT_EQ(v.check(down(goal(1, 0, 0.5, 0, 0.17)), 0), Reject::None);   // face 1 cm above
  EXPECT_EQ(v.check(down(goal(2, 0, 0.5, 0, 0.145)), 0), Reject::None);  // 1.5 cm into the gel
  EXPECT_EQ(v.check(down(goal(3, 0, 0.5, 0, 0.0)), 0), Reject::Guard);   // 16 cm below the top
  EXPECT_EQ(v.check(down(goal(4, 0, 0.5, 0, 0.135)), 0), Reject::Guard); // 2.5 cm: too deep
  l.surface_plane = false;
  GoalValidator w(l);
  EXPECT_EQ(w.check(down(goal(1, 0, 0.5, 0, 0.0)), 0), Reject::Guard);   // face at -0.1: floor
  EXPECT_EQ(w.check(goal(2, 0, 0.05, 0.05, 0.2), 0), Reject::Guard);     // inside the base
  EXPECT_EQ(w.check(goal(3, 0, 0.05, 0.05, 0.6), 0), Reject::None);      // above the base
  EXPECT_EQ(w.counter().rejected(Reject::Guard), 2u);
  EXPECT_STREQ(rejectName(Reject::Guard), "guard");
}

TEST(GoalGuards, FromConfig) {
  const Config c = Config::parse(
      "surface_point: [0.5, 0, 0.06]\nmax_penetration_m: 0.01\nfloor_z_m: 0.0\n", "g.yaml");
  const GoalLimits l = GoalLimits::fromConfig(c);
  EXPECT_TRUE(l.surface_plane);
  EXPECT_DOUBLE_EQ(l.max_penetration_m, 0.01);
  EXPECT_DOUBLE_EQ(l.floor_z_m, 0.0);
  EXPECT_THROW(GoalLimits::fromConfig(Config::parse("surface_normal: [0, 0, 0]\n", "g.yaml")),
               ConfigError);
}

// ---------------------------------------------------------------- link faults

TEST(LinkFaults, FixedOutageWindowDropsEverythingInside) {
  LinkParams p;
  p.delay_us = 1000;
  p.outage_windows = {{100000, 300000}};
  DelayLine dl(p, 1);
  int delivered = 0;
  for (utime_t t = 0; t < 400000; t += 1000) {
    const bool in = t >= 100000 && t < 300000;
    EXPECT_EQ(dl.push("X", "a", 1, t), !in) << t;
    delivered += dl.release(t, [](const Packet&) {});
  }
  EXPECT_EQ(dl.stats().dropped_outage, 200u);
  EXPECT_EQ(dl.stats().dropped_loss, 0u);
}

TEST(LinkFaults, RandomOutagesHaveTheirRateAndLengthAndAreSeeded) {
  LinkParams p;
  p.outage_rate_hz = 0.2;
  p.outage_min_s = 1.0;
  p.outage_max_s = 5.0;
  auto run = [&](uint64_t seed) {
    DelayLine dl(p, seed);
    std::vector<bool> got;
    for (utime_t t = 0; t < 3600 * kUsPerS; t += 10000) got.push_back(dl.push("X", "a", 1, t));
    return std::make_pair(got, dl.stats());
  };
  const auto [a, sa] = run(7);
  const auto [b, sb] = run(7);
  EXPECT_EQ(a, b);  // deterministic per seed
  // expected fraction in outage: mean length 3 s / (mean gap 5 s + 3 s) = 0.375
  const double frac = double(sa.dropped_outage) / double(sa.received);
  EXPECT_NEAR(frac, 0.375, 0.05);
  // longest silence between delivered messages never exceeds max_s by more than a gap merge
  int64_t run_len = 0, longest = 0;
  for (bool ok : a) {
    run_len = ok ? 0 : run_len + 1;
    longest = std::max(longest, run_len);
  }
  EXPECT_GE(longest * 10000, 4 * kUsPerS);
  const auto [c, sc] = run(8);
  EXPECT_NE(a, c);
}

TEST(LinkFaults, DelaySpikesAddTheirDelayAndKeepOrder) {
  LinkParams p;
  p.delay_us = 10000;
  p.spike_rate_hz = 1.0;
  p.spike_duration_s = 0.1;
  p.spike_delay_us = 250000;
  DelayLine dl(p, 3);
  std::vector<Packet> out;
  for (utime_t t = 0; t < 20 * kUsPerS; t += 2000) {
    dl.push("X", "a", 1, t);
    dl.release(t, [&](const Packet& q) { out.push_back(q); });
  }
  EXPECT_GT(dl.stats().spiked, 0u);
  EXPECT_EQ(dl.stats().delay_min_us, 10000);
  EXPECT_GE(dl.stats().delay_max_us, 250000);
  for (size_t i = 1; i < out.size(); ++i) EXPECT_LT(out[i - 1].id, out[i].id);  // no reorder
  EXPECT_EQ(dl.stats().reordered, 0u);
}

TEST(LinkFaults, FromConfigAndBadValues) {
  const Config c = Config::parse(
      "delay_ms: 5\noutages: {rate_hz: 0.1, min_s: 0.5, max_s: 3, windows: [[1, 2]]}\n"
      "delay_spikes: {rate_hz: 0.5, duration_s: 0.3, delay_ms: 400}\n",
      "link.yaml");
  const LinkParams p = LinkParams::fromConfig(c);
  EXPECT_DOUBLE_EQ(p.outage_rate_hz, 0.1);
  EXPECT_DOUBLE_EQ(p.outage_max_s, 3.0);
  ASSERT_EQ(p.outage_windows.size(), 1u);
  EXPECT_EQ(p.outage_windows[0].first, kUsPerS);
  EXPECT_EQ(p.spike_delay_us, 400000);
  c.finish();
  EXPECT_THROW(LinkParams::fromConfig(Config::parse("outages: {min_s: 3, max_s: 1}\n", "l.yaml")),
               ConfigError);
  EXPECT_THROW(LinkParams::fromConfig(Config::parse("outages: {windows: [[2, 1]]}\n", "l.yaml")),
               ConfigError);
  EXPECT_THROW(LinkParams::fromConfig(Config::parse("outages: [1, 2]\n", "l.yaml")), ConfigError);
}

// ---------------------------------------------------------------- strict YAML

TEST(StrictConfig, ListWhereAMapIsExpectedIsAnError) {
  // before the fix: `safety: [1, 2, 3]` was read as a map without keys (defaults, silently)
  const std::string e = errorOf("safety: [1, 2, 3]\n");
  EXPECT_NE(e.find("s.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("'safety'"), std::string::npos) << e;
  EXPECT_NE(e.find("expected a map"), std::string::npos) << e;
  EXPECT_NE(e.find("[1, 2, 3]"), std::string::npos) << e;
  EXPECT_NE(errorOf("safety: 5\n"), "");
}

TEST(StrictConfig, MapWhereAListIsExpectedIsAnError) {
  const std::string e = errorOf("waypoints: {t_s: 1}\n");
  EXPECT_NE(e.find("'waypoints'"), std::string::npos) << e;
  EXPECT_NE(e.find("expected a list"), std::string::npos) << e;
  EXPECT_EQ(errorOf("waypoints: [{t_s: 1}, {t_s: 2}]\n"), "");
  EXPECT_EQ(errorOf(""), "");  // missing optional map and list
}

TEST(StrictConfig, DuplicateKeysAreRejectedAtAnyDepth) {
  // before the fix: yaml-cpp kept the first value silently
  std::string e = errorOf("safety: {force_limit_n: 5}\nsafety: {force_limit_n: 50}\n");
  EXPECT_NE(e.find("duplicate key"), std::string::npos) << e;
  EXPECT_NE(e.find("'safety'"), std::string::npos) << e;
  EXPECT_NE(e.find("line 2"), std::string::npos) << e;
  e = errorOf("safety:\n  force_limit_n: 5\n  force_limit_n: 50\n");
  EXPECT_NE(e.find("'safety.force_limit_n'"), std::string::npos) << e;
  EXPECT_NE(e.find("50"), std::string::npos) << e;
  e = errorOf("waypoints:\n  - {t_s: 1, t_s: 2}\n");
  EXPECT_NE(e.find("waypoints[0].t_s"), std::string::npos) << e;
}

TEST(StrictConfig, DirectoryMissingAndEmptyPathAreConfigErrors) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "vhmmt_hardening_dir";
  fs::create_directories(dir);
  try {
    Config::load(dir.string());
    FAIL() << "a directory loaded";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(dir.string()), std::string::npos) << e.what();
  }
  EXPECT_THROW(Config::load((dir / "missing.yaml").string()), ConfigError);
  EXPECT_THROW(Config::load(""), ConfigError);
  const fs::path f = dir / "dup.yaml";
  std::ofstream(f) << "a: 1\na: 2\n";
  EXPECT_THROW(Config::load(f.string()), ConfigError);
  std::ofstream(f) << "a: [1, 2\n";
  EXPECT_THROW(Config::load(f.string()), ConfigError);
  fs::remove_all(dir);
}

TEST(StrictConfig, CrossFieldHelpersNameFileKeyAndValue) {
  const Config c = Config::parse("initial_q: [0, 0, 0, -1.5, 0, 1.5, 9]\n", "s.yaml");
  const std::vector<double> q = c.getVector("initial_q", 7, {});
  const std::vector<double> lo(7, -2.9), hi(7, 2.9);
  try {
    c.requireWithin("initial_q", q, lo, hi, {"j1", "j2", "j3", "j4", "j5", "j6", "j7"});
    FAIL();
  } catch (const ConfigError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("s.yaml"), std::string::npos) << m;
    EXPECT_NE(m.find("'initial_q'"), std::string::npos) << m;
    EXPECT_NE(m.find("j7"), std::string::npos) << m;
    EXPECT_NE(m.find("'9'"), std::string::npos) << m;
  }
  EXPECT_NO_THROW(c.requireWithin("initial_q", {0, 0}, lo, hi));
  EXPECT_THROW(c.requireNonEmpty("lines_y_m", 0), ConfigError);
  EXPECT_NO_THROW(c.requireNonEmpty("lines_y_m", 2));
  EXPECT_NO_THROW(c.requireRate("ultrasound_hz", 25, 1000));
  EXPECT_THROW(c.requireRate("ultrasound_hz", 0, 1000), ConfigError);
  EXPECT_THROW(c.requireRate("ultrasound_hz", 300, 1000), ConfigError);  // 3.33 ticks
  EXPECT_THROW(c.requireRate("ultrasound_hz", 2000, 1000), ConfigError);
}

TEST(GoalGuards, NoPenetrationBesideTheFootprint) {
  // beside the block the probe would hit its side wall: no goal below the top there
  GoalLimits l;
  l.surface_plane = true;
  l.surface_point = {0.5, 0.0, 0.06};
  l.surface_half_extent = {0.055, 0.03};
  l.max_jump_m = 10;
  GoalValidator v(l);
  EXPECT_EQ(v.check(goal(1, 0, 0.55, 0.0, 0.05), 0), Reject::None);   // over the block, 1 cm in
  EXPECT_EQ(v.check(goal(2, 0, 0.58, 0.0, 0.05), 0), Reject::Guard);  // beside it
  EXPECT_EQ(v.check(goal(3, 0, 0.58, 0.0, 0.07), 0), Reject::None);   // beside it, above the top
}

TEST(GoalGuards, TheFootprintIsTheTurnedBlocks) {
  // a block turned 0.6 rad on the board: its corner lies outside the base-axes box of its half
  // extents, and a point beside it inside that box
  const double c = std::cos(0.6), s = std::sin(0.6);
  auto at = [&](int seq, double x, double y) { return goal(seq, 0, 0.5 + c * x - s * y, s * x + c * y, 0.05); };
  GoalLimits l;
  l.surface_plane = true;
  l.surface_point = {0.5, 0.0, 0.06};
  l.surface_half_extent = {0.07, 0.045};
  l.surface_x_axis = {c, s, 0.0};
  l.max_jump_m = 10;
  GoalValidator v(l);
  EXPECT_EQ(v.check(at(1, 0.065, 0.04), 0), Reject::None);  // the corner, 1 cm in
  EXPECT_EQ(v.check(at(2, 0.0, 0.05), 0), Reject::Guard);   // beside the block
  const GoalLimits f = GoalLimits::fromConfig(Config::parse(
      "surface_point: [0.5, 0, 0.06]\nsurface_half_extent: [0.07, 0.045]\nsurface_x_axis: [0.8253356, 0.5646425, 0]\n",
      "g.yaml"));
  EXPECT_NEAR(f.surface_x_axis.y(), s, 1e-6);
  EXPECT_THROW(GoalLimits::fromConfig(Config::parse("surface_point: [0.5, 0, 0.06]\nsurface_x_axis: [0, 0, 2]\n", "g.yaml")),
               ConfigError);  // along the normal: no footprint axis
}

TEST(StrictConfig, PathThatIsADirectoryNamesKeyAndValue) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "vhmmt_hardening_urdf_dir";
  fs::create_directories(dir);
  const Config c = Config::parse("urdf: " + dir.string() + "\n", "s.yaml");
  try {
    c.getPath("urdf", "");
    FAIL();
  } catch (const ConfigError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("'urdf'"), std::string::npos) << m;
    EXPECT_NE(m.find("is a directory"), std::string::npos) << m;
    EXPECT_NE(m.find(dir.string()), std::string::npos) << m;
  }
  fs::remove_all(dir);
}

// ---------------------------------------------------------------- LCM decoding (fuzz finds)

#include "comm/transport.hpp"

TEST(DecodeStrict, NegativeOrHugeArrayLengthIsRejectedNotThrown) {
  // found by fuzz_lcm (tests/fuzz/regressions/lcm_sweep_negative_length): lcm-gen's decode
  // resized the pixel vector to a negative length (std::length_error -> terminate)
  vhmmt_msgs::us_frame_t us{};
  us.width = 2;
  us.height = 2;
  us.num_pixels = 4;
  us.pixels.assign(4, 9);
  std::vector<uint8_t> b = encode(us);
  vhmmt_msgs::us_frame_t out;
  ASSERT_TRUE(decodeStrict(b.data(), b.size(), out));
  const size_t off = b.size() - 4 - 4;  // the int32 num_pixels before the 4 pixels
  for (uint32_t bad : {0xFFFFFFFFu, 0x80000000u, 0x7FFFFFFFu, 5u}) {
    std::vector<uint8_t> c = b;
    c[off] = uint8_t(bad >> 24);
    c[off + 1] = uint8_t(bad >> 16);
    c[off + 2] = uint8_t(bad >> 8);
    c[off + 3] = uint8_t(bad);
    EXPECT_FALSE(decodeStrict(c.data(), c.size(), out)) << bad;
  }
  vhmmt_msgs::sweep_frame_t sw{};
  sw.frame = us;
  b = encode(sw);
  vhmmt_msgs::sweep_frame_t sout;
  ASSERT_TRUE(decodeStrict(b.data(), b.size(), sout));
  b[b.size() - 8] = 0xFF;  // frame.num_pixels negative
  EXPECT_FALSE(decodeStrict(b.data(), b.size(), sout));
  vhmmt_msgs::point_cloud_t pc{};
  pc.num_points = 1;
  pc.x = {1.f};
  pc.y = {2.f};
  pc.z = {3.f};
  b = encode(pc);
  vhmmt_msgs::point_cloud_t pout;
  ASSERT_TRUE(decodeStrict(b.data(), b.size(), pout));
  b[b.size() - 12 - 1] = 2;  // num_points 2 with the bytes of one point
  EXPECT_FALSE(decodeStrict(b.data(), b.size(), pout));
}

TEST(RateLimitedLog, ExtremeClocksDoNotOverflow) {
  // found by fuzz_lcm: now - last overflowed (UBSan) with time stamps from hostile messages
  int lines = 0;
  RateLimitedLog log(1000000, [&](const std::string&) { ++lines; });
  EXPECT_TRUE(log.log("k", "a", INT64_MIN + 1));
  EXPECT_TRUE(log.log("k", "b", INT64_MAX));   // INT64_MAX - (INT64_MIN + 1) overflowed
  EXPECT_FALSE(log.log("k", "c", INT64_MAX));  // same instant: suppressed
  EXPECT_FALSE(log.log("k", "d", -7638104968020359216));  // a clock that jumps back: suppressed
  EXPECT_EQ(lines, 2);
  EXPECT_EQ(log.suppressed(), 2u);
}

TEST(StrictConfig, ListOrMapAsAKeyIsAConfigError) {
  // found by fuzz_config (tests/fuzz/regressions/config_nonscalar_key): Config::finish() called
  // as<std::string>() on a list key and a YAML exception escaped instead of a ConfigError
  for (const char* y : {"? [1, 2]\n: 3\n", "{[a]: 1}\n", "safety: {? {x: 1}: 2}\n"}) {
    try {
      Config c = Config::parse(y, "k.yaml");
      c.finish();
      ADD_FAILURE() << "accepted: " << y;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("plain name"), std::string::npos) << e.what();
    }
  }
}

TEST(TransportUrl, MulticastBeyondThisHostAndBadRegexesAreConfigErrors) {
  // ttl > 0 would let udpm traffic leave the machine: refused before LCM opens a socket (checked
  // on the URL alone, so that the test itself never opens a socket with such a URL)
  for (const char* url : {"udpm://239.255.76.67:7667?ttl=1", "udpm://239.255.76.67:7667?recv_buf_size=4096&ttl=3"}) {
    try {
      comm::checkLcmUrl(url);
      FAIL() << "accepted " << url;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(url), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("use ttl=0"), std::string::npos) << e.what();
    }
  }
  EXPECT_NO_THROW(comm::checkLcmUrl("udpm://239.255.76.67:7667?ttl=0"));
  EXPECT_NO_THROW(comm::checkLcmUrl("memq://"));
  EXPECT_THROW(comm::Transport("bogus://nowhere"), ConfigError);
  comm::Transport ok("memq://");
  EXPECT_THROW(ok.subscribeRaw("(", [](const std::string&, const uint8_t*, size_t, utime_t) {}, 10), ConfigError);
}

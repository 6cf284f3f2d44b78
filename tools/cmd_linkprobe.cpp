// vhmmt linkprobe: measure a link. `send` publishes N time-stamped goal_pose_t messages at a fixed
// rate; `recv` receives them and reports one-way delay (receive time - send time stamp, same host
// clock) and loss, optionally as JSON.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <thread>
#include <vector>

#include "comm/channels.hpp"
#include "comm/transport.hpp"
#include "comm/validate.hpp"
#include "tools/command.hpp"
#include "tools/stop_signal.hpp"
#include "vhmmt_msgs/goal_pose_t.hpp"

namespace {

std::atomic<bool>& g_stop = vhmmt::tools::stopRequested();

struct Options {
  std::string url = "udpm://239.255.76.67:7667?ttl=0";
  std::string channel = vhmmt::comm::ch::kGoalPose;
  int64_t count = 1000;
  double rate_hz = 1000.0;
  double timeout_s = 30.0, idle_s = 3.0;
  std::string ready_file, json;
  int64_t faults = 0;              // send: every N-th message is a faulty one
  bool validate = false;           // recv: run the follower's GoalValidator
  double expected_delay_ms = 0.0, max_age_ms = 200.0;
};

// The faults `send --faults N` injects, in turn.
const char* kFaultKinds[] = {"stale", "nan", "quaternion", "workspace", "jump", "truncated", "fingerprint", "duplicate"};
constexpr int kNumFaultKinds = 8;

/// Goal i of the probe: a fixed pose (0.4, 0, 0.3) m, identity orientation, stamped now (us).
vhmmt_msgs::goal_pose_t probeGoal(int64_t i) {
  vhmmt_msgs::goal_pose_t g{};
  g.seq = i;
  g.position[0] = 0.4;
  g.position[2] = 0.3;
  g.orientation[0] = 1.0;
  g.mode = 4;
  g.utime = vhmmt::wallNowUs();
  return g;
}

/// Makes goal i a fault of kind `kind` (kFaultKinds): edits g, or returns the raw bytes to
/// publish instead of g (truncated, fingerprint); empty: publish g.
std::vector<uint8_t> injectFault(vhmmt_msgs::goal_pose_t& g, int64_t i, int kind) {
  std::vector<uint8_t> b;
  switch (kind) {
    case 0: g.utime -= 10 * vhmmt::kUsPerS; break;
    case 1: g.position[1] = NAN; break;
    case 2: g.orientation[0] = 0.7; break;
    case 3: g.position[2] = -0.5; break;
    case 4: g.position[1] = 0.3; break;
    case 5:
      b = vhmmt::comm::encode(g);
      b.resize(b.size() / 2);
      break;
    case 6:
      b = vhmmt::comm::encode(g);
      b[0] ^= 0xff;
      break;
    case 7: g.seq = i - 1; break;
  }
  return b;
}

/// The send summary on stdout: faults injected per kind (if any), messages and publish errors.
void printSendSummary(const Options& o, const int64_t injected[kNumFaultKinds], int64_t failed) {
  if (o.faults > 0) {
    std::cout << "linkprobe send: injected";
    for (int k = 0; k < kNumFaultKinds; ++k) std::cout << " " << kFaultKinds[k] << " " << injected[k];
    std::cout << "\n";
  }
  std::cout << "linkprobe send: " << o.count << " messages on " << o.channel << " at " << o.rate_hz << " Hz, "
            << failed << " publish errors" << std::endl;
}

int runSend(const Options& o) {
  vhmmt::comm::Transport t(o.url);
  using clock = std::chrono::steady_clock;
  const auto period = std::chrono::nanoseconds(static_cast<int64_t>(1e9 / o.rate_hz));
  auto next = clock::now();
  int64_t failed = 0;
  int64_t injected[kNumFaultKinds] = {};
  for (int64_t i = 0; i < o.count && !g_stop; ++i) {
    std::this_thread::sleep_until(next);
    next += period;
    vhmmt_msgs::goal_pose_t g = probeGoal(i);
    if (o.faults > 0 && i % o.faults == o.faults - 1) {
      const int kind = static_cast<int>((i / o.faults) % kNumFaultKinds);
      const std::vector<uint8_t> b = injectFault(g, i, kind);
      ++injected[kind];
      if (!b.empty()) {
        if (t.publishRaw(o.channel, b.data(), b.size()) != 0) ++failed;
        continue;
      }
    }
    if (t.publish(o.channel, g) != 0) ++failed;
  }
  printSendSummary(o, injected, failed);
  return failed ? 1 : 0;
}

double pct(std::vector<int64_t>& v, double p) {
  if (v.empty()) return NAN;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(std::floor(p * (v.size() - 1) + 0.5)));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k] / 1000.0;
}

/// What `recv` counted: one-way delays of the first arrival of each seq in range, duplicates,
/// reordering, the time of the last message.
struct RecvStats {
  std::vector<int64_t> delay;  // us
  std::vector<char> seen;      // per seq
  int64_t duplicates = 0, reordered = 0, out_of_range = 0, last_seq = -1;
  vhmmt::utime_t last_rx = 0;  // wall clock (us), 0 before the first message
};

/// Counts the probe's messages on o.channel into st (through the validator with --validate).
void subscribeProbe(const Options& o, vhmmt::comm::Transport& t, vhmmt::comm::GoalValidator& validator,
                    RecvStats& st) {
  t.subscribe<vhmmt_msgs::goal_pose_t>(
      o.channel,
      [&](const std::string&, const vhmmt_msgs::goal_pose_t& g, vhmmt::utime_t recv) {
        st.last_rx = vhmmt::wallNowUs();
        if (o.validate && validator.check(g, recv) != vhmmt::comm::Reject::None) return;
        if (g.seq < 0 || g.seq >= o.count) {
          ++st.out_of_range;
          return;
        }
        if (st.seen[g.seq]) {
          ++st.duplicates;
          return;
        }
        st.seen[g.seq] = 1;
        if (g.seq < st.last_seq) ++st.reordered;
        st.last_seq = std::max(st.last_seq, g.seq);
        st.delay.push_back(recv - g.utime);
      },
      [&](const std::string&, size_t n) {
        st.last_rx = vhmmt::wallNowUs();
        if (o.validate) validator.countCorrupt(n, st.last_rx);
      },
      100000);
}

/// The received count, loss and one-way delay statistics (ms) of a recv run.
struct DelaySummary {
  int64_t got = 0;
  double loss = NAN, mean = NAN, mn = NAN, mx = NAN, med = NAN, p99 = NAN;
};

/// Summarises st against the o.count messages the sender publishes.
DelaySummary summarise(const Options& o, const RecvStats& st) {
  const std::vector<int64_t>& delay = st.delay;
  DelaySummary d;
  const int64_t got = d.got = static_cast<int64_t>(delay.size());
  d.loss = 1.0 - static_cast<double>(got) / static_cast<double>(o.count);
  double mean = 0;
  for (auto v : delay) mean += v / 1000.0;
  d.mean = got ? mean / got : NAN;
  auto sorted = delay;
  d.mn = got ? *std::min_element(delay.begin(), delay.end()) / 1000.0 : NAN;
  d.mx = got ? *std::max_element(delay.begin(), delay.end()) / 1000.0 : NAN;
  d.med = pct(sorted, 0.5);
  d.p99 = pct(sorted, 0.99);
  return d;
}

/// Writes the recv results as JSON to o.json (via a .part file and a rename).
void writeRecvJson(const Options& o, vhmmt::comm::Transport& t, const vhmmt::comm::GoalValidator& validator,
                   const RecvStats& st, const DelaySummary& d) {
  std::ofstream j(o.json + ".part");
  j << "{\"count\": " << o.count << ", \"received\": " << d.got << ", \"loss\": " << d.loss
    << ", \"duplicates\": " << st.duplicates << ", \"reordered\": " << st.reordered
    << ", \"undecodable\": " << t.decodeErrorsTotal() << ", \"out_of_range\": " << st.out_of_range;
  auto num = [](double v) { return std::isnan(v) ? std::string("null") : std::to_string(v); };
  j << ", \"delay_ms\": {\"min\": " << num(d.mn) << ", \"median\": " << num(d.med) << ", \"mean\": " << num(d.mean)
    << ", \"p99\": " << num(d.p99) << ", \"max\": " << num(d.mx) << "}";
  if (o.validate) {
    const auto& c = validator.counter();
    j << ", \"accepted\": " << c.accepted() << ", \"rejected\": {";
    for (int r = 1; r < static_cast<int>(vhmmt::comm::Reject::kCount); ++r)
      j << (r > 1 ? ", " : "") << "\"" << vhmmt::comm::rejectName(static_cast<vhmmt::comm::Reject>(r))
        << "\": " << c.rejected(static_cast<vhmmt::comm::Reject>(r));
    j << "}";
  }
  j << "}\n";
  j.close();
  std::rename((o.json + ".part").c_str(), o.json.c_str());
}

int runRecv(const Options& o) {
  vhmmt::comm::Transport t(o.url);
  RecvStats st;
  st.seen.assign(static_cast<size_t>(o.count), 0);
  vhmmt::comm::GoalLimits limits;
  limits.fresh.expected_delay_us = vhmmt::fromSeconds(o.expected_delay_ms * 1e-3);
  limits.fresh.max_age_us = vhmmt::fromSeconds(o.max_age_ms * 1e-3);
  vhmmt::comm::GoalValidator validator(limits, o.channel);
  subscribeProbe(o, t, validator, st);
  if (!o.ready_file.empty()) std::ofstream(o.ready_file) << "ready\n";
  const vhmmt::utime_t t0 = vhmmt::wallNowUs();
  while (!g_stop && static_cast<int64_t>(st.delay.size()) < o.count) {
    t.handleTimeout(50);
    const vhmmt::utime_t now = vhmmt::wallNowUs();
    if (now - t0 > vhmmt::fromSeconds(o.timeout_s)) break;
    if (st.last_rx && now - st.last_rx > vhmmt::fromSeconds(o.idle_s)) break;
  }
  const DelaySummary d = summarise(o, st);
  char line[512];
  std::snprintf(line, sizeof line,
                "linkprobe recv: %lld of %lld received (loss %.4f), duplicates %lld, reordered %lld, undecodable %llu; "
                "one-way delay ms: min %.3f median %.3f mean %.3f p99 %.3f max %.3f",
                static_cast<long long>(d.got), static_cast<long long>(o.count), d.loss,
                static_cast<long long>(st.duplicates), static_cast<long long>(st.reordered),
                static_cast<unsigned long long>(t.decodeErrorsTotal()), d.mn, d.med, d.mean, d.p99, d.mx);
  std::cout << line << std::endl;
  if (o.validate) std::cout << "linkprobe recv: " << validator.counter().summary() << std::endl;
  if (!o.json.empty()) writeRecvJson(o, t, validator, st, d);
  return d.got > 0 ? 0 : 1;
}

std::function<int()> setup(CLI::App& app) {
  auto o = std::make_shared<Options>();
  app.description(
      "Measure an LCM link (e.g. through `vhmmt netem`). Start `recv` first, then `send`, on the same "
      "host (one-way delay compares the sender's time stamp with the receive time).");
  app.require_subcommand(1);
  CLI::App* send = app.add_subcommand("send", "publish --count time-stamped goal_pose_t messages at --rate-hz");
  CLI::App* recv = app.add_subcommand("recv", "receive them; report one-way delay and loss");
  for (CLI::App* s : {send, recv}) {
    s->add_option("--url", o->url, "LCM URL")->capture_default_str();
    s->add_option("--channel", o->channel, "channel")->capture_default_str();
    s->add_option("--count", o->count, "number of messages (seq 0..count-1)")
        ->check(CLI::Range(int64_t{1}, int64_t{100000000}))
        ->capture_default_str();
  }
  send->add_option("--faults", o->faults,
                   "make every N-th message faulty, in turn: stale, NaN, non-unit quaternion, outside the "
                   "workspace, far jump, truncated, bad fingerprint, duplicate seq (0: none)");
  recv->add_flag("--validate", o->validate, "check messages with the follower's GoalValidator; count rejections");
  recv->add_option("--expected-delay-ms", o->expected_delay_ms, "the link's delay (for the age check)")
      ->capture_default_str();
  recv->add_option("--max-age-ms", o->max_age_ms, "allowed age beyond the expected delay")->capture_default_str();
  send->add_option("--rate-hz", o->rate_hz, "send rate")->check(CLI::Range(0.001, 1e6))->capture_default_str();
  recv->add_option("--timeout-s", o->timeout_s, "give up after this long")->capture_default_str();
  recv->add_option("--idle-s", o->idle_s, "stop this long after the last message")->capture_default_str();
  recv->add_option("--ready-file", o->ready_file, "write this file once subscribed");
  recv->add_option("--json", o->json, "write the results as JSON here");
  return [o, send]() -> int {
    vhmmt::tools::installStopHandlers();
    return send->parsed() ? runSend(*o) : runRecv(*o);
  };
}

}  // namespace

VHMMT_COMMAND(linkprobe, "measure one-way delay and loss of an LCM link (send / recv)", setup);

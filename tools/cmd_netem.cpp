// vhmmt netem: relay LCM traffic between the expert side and the follower side with emulated
// delay, jitter, loss and bandwidth, independently per direction.
#include <csignal>
#include <cmath>
#include <iostream>
#include <regex>

#include "comm/netem.hpp"
#include "chain/spec.hpp"
#include "tools/command.hpp"
#include "tools/stop_signal.hpp"

namespace {

std::atomic<bool>& g_stop = vhmmt::tools::stopRequested();

/// One link parameter as three options: --NAME (both directions), --NAME-e2f, --NAME-f2e.
struct Triple {
  double both = NAN, e2f = NAN, f2e = NAN;
  void add(CLI::App& app, const std::string& name, const std::string& help) {
    app.add_option("--" + name, both, help + " (both directions)");
    app.add_option("--" + name + "-e2f", e2f, help + ", expert to follower only");
    app.add_option("--" + name + "-f2e", f2e, help + ", follower to expert only");
  }
  double get(bool f2e_dir) const {
    const double v = f2e_dir ? f2e : e2f;
    return std::isnan(v) ? both : v;
  }
};

struct Options {
  std::string from = "udpm://239.255.76.67:7667?ttl=0";
  std::string to = "udpm://239.255.76.68:7668?ttl=0";
  std::string config, scenario;
  Triple delay_ms, jitter_ms, loss, burst, bandwidth_kbps, queue_kb;
  Triple outage_rate_hz, outage_min_s, outage_max_s, spike_rate_hz, spike_duration_s, spike_delay_ms;
  bool reorder = false, reorder_e2f = false, reorder_f2e = false;
  std::string jitter_dist = "uniform";
  uint64_t seed = 1;
  std::string channels = ".*";
  std::string e2f_channels, f2e_channels;
  double stats_period_s = 0.0, duration_s = 0.0;
  std::string ready_file;
};

vhmmt::comm::LinkParams apply(const Options& o, const vhmmt::comm::LinkParams& base, bool f2e) {
  vhmmt::comm::LinkParams p = base;
  auto set = [&](const Triple& t, auto fn) {
    const double v = t.get(f2e);
    if (!std::isnan(v)) fn(v);
  };
  set(o.delay_ms, [&](double v) { p.delay_us = vhmmt::fromSeconds(v * 1e-3); });
  set(o.jitter_ms, [&](double v) { p.jitter_us = vhmmt::fromSeconds(v * 1e-3); });
  set(o.loss, [&](double v) { p.loss = v; });
  set(o.burst, [&](double v) { p.burst = v; });
  set(o.bandwidth_kbps, [&](double v) { p.bandwidth_bps = v * 1000.0; });
  set(o.queue_kb, [&](double v) { p.queue_limit_bytes = static_cast<uint64_t>(v * 1000.0); });
  set(o.outage_rate_hz, [&](double v) { p.outage_rate_hz = v; });
  set(o.outage_min_s, [&](double v) { p.outage_min_s = v; });
  set(o.outage_max_s, [&](double v) { p.outage_max_s = v; });
  set(o.spike_rate_hz, [&](double v) { p.spike_rate_hz = v; });
  set(o.spike_duration_s, [&](double v) { p.spike_duration_s = v; });
  set(o.spike_delay_ms, [&](double v) { p.spike_delay_us = vhmmt::fromSeconds(v * 1e-3); });
  if (o.reorder || (f2e ? o.reorder_f2e : o.reorder_e2f)) p.reorder = true;
  p.jitter_dist = o.jitter_dist == "normal" ? vhmmt::comm::JitterDist::Normal : vhmmt::comm::JitterDist::Uniform;
  p.validate();
  return p;
}

/// the description and the endpoint options: URLs, scenario, link config file.
void addEndpointOptions(CLI::App& app, Options& o) {
  app.description(
      "Relay LCM messages between the expert side (--from) and the follower side (--to) through an "
      "emulated network: each message is held until its delay has elapsed (as in the paper's "
      "experiments), with optional jitter, reordering, random or bursty (Gilbert-Elliott) loss, "
      "outages (silence windows), delay spikes and a bandwidth cap. Every setting applies to both directions unless given per direction with the "
      "-e2f (expert to follower) or -f2e (follower to expert) form. Channels cross in the direction "
      "the channel table gives them (docs/channels.md), or as --e2f-channels/--f2e-channels say. "
      "Prints a stats line on exit (SIGINT/SIGTERM or --duration-s).\n"
      "Keep udpm URLs at ttl=0 (traffic stays on this host).");
  app.add_option("--from", o.from, "expert-side LCM URL")->capture_default_str();
  app.add_option("--to", o.to, "follower-side LCM URL")->capture_default_str();
  app.add_option("--scenario", o.scenario, "take the link (delay, jitter, loss, bursts) from this teleop scenario")
      ->check(CLI::ExistingFile);
  app.add_option("--config", o.config,
                 "YAML with link settings (keys as in docs/link.md, optionally under 'link:'); options override it")
      ->check(CLI::ExistingFile);
}

/// the link options, per direction: delay, jitter, loss, bandwidth, outages, spikes, reordering.
void addLinkOptions(CLI::App& app, Options& o) {
  o.delay_ms.add(app, "delay-ms", "one-way delay, ms");
  o.jitter_ms.add(app, "jitter-ms", "jitter, ms (uniform: +-value; normal: standard deviation)");
  o.loss.add(app, "loss", "mean loss rate in [0, 1)");
  o.burst.add(app, "burst", "mean loss-burst length in messages (> 1: Gilbert-Elliott bursty loss)");
  o.bandwidth_kbps.add(app, "bandwidth-kbps", "bandwidth cap, kbit/s (0: none)");
  o.queue_kb.add(app, "queue-kb", "transmit queue limit under the bandwidth cap, kB (0: none)");
  o.outage_rate_hz.add(app, "outage-rate-hz", "random outages (all messages dropped) per second (0: none)");
  o.outage_min_s.add(app, "outage-min-s", "shortest random outage, s (default 0.5)");
  o.outage_max_s.add(app, "outage-max-s", "longest random outage, s (default 5)");
  o.spike_rate_hz.add(app, "spike-rate-hz", "delay spikes per second (0: none)");
  o.spike_duration_s.add(app, "spike-duration-s", "length of a delay spike, s (default 0.2)");
  o.spike_delay_ms.add(app, "spike-delay-ms", "extra delay during a spike, ms (default 200)");
  app.add_option("--jitter-dist", o.jitter_dist, "jitter distribution")
      ->check(CLI::IsMember({"uniform", "normal"}))
      ->capture_default_str();
  app.add_flag("--reorder", o.reorder, "let jitter reorder messages (default: keep arrival order)");
  app.add_flag("--reorder-e2f", o.reorder_e2f, "reorder expert to follower only");
  app.add_flag("--reorder-f2e", o.reorder_f2e, "reorder follower to expert only");
}

/// the relay options: seed, channel filters, stats period, duration, ready file.
void addRelayOptions(CLI::App& app, Options& o) {
  app.add_option("--seed", o.seed, "random seed (same seed, same losses and jitter)")->capture_default_str();
  app.add_option("--channels", o.channels, "relay only channels matching this regex")->capture_default_str();
  app.add_option("--e2f-channels", o.e2f_channels,
                 "regex of channels relayed expert to follower (default: the channel table's)");
  app.add_option("--f2e-channels", o.f2e_channels,
                 "regex of channels relayed follower to expert (default: the channel table's)");
  app.add_option("--stats-period-s", o.stats_period_s, "print a stats line (and publish LINK_STATS on both sides) every this many seconds (0: only a line at exit)");
  app.add_option("--duration-s", o.duration_s, "exit after this many seconds (0: run until SIGINT/SIGTERM)");
  app.add_option("--ready-file", o.ready_file, "touch this file once subscribed (for scripts)");

}

/// the link before the command-line overrides: the scenario's, the config file's or the defaults.
vhmmt::comm::LinkConfig baseLinkConfig(const Options& o) {
  vhmmt::comm::LinkConfig cfg;
  if (!o.scenario.empty()) {  // the scenario's teleop link: the one home of its delay
    const auto s = vhmmt::chain::loadScenario(o.scenario);
    if (!s.teleop.enabled) throw vhmmt::ConfigError(o.scenario + ": no 'teleop' section (no link)");
    cfg = vhmmt::chain::linkConfig(s.teleop.link);
  } else if (!o.config.empty()) {
    vhmmt::Config c = vhmmt::Config::load(o.config);
    if (c.has("link")) {  // e.g. a scenario file: only its link section is ours
      vhmmt::Config l = c.child("link");
      cfg = vhmmt::comm::LinkConfig::fromConfig(l);
      l.finish();
    } else {
      cfg = vhmmt::comm::LinkConfig::fromConfig(c);
      c.finish();
    }
  }
  return cfg;
}

/// applies the command-line overrides to cfg; the exit code 2 (after a message) on a bad link or
/// channel regex, 0 when the link is good.
int applyOverrides(const Options& o, vhmmt::comm::LinkConfig& cfg) {
  try {
    cfg.e2f = apply(o, cfg.e2f, false);
    cfg.f2e = apply(o, cfg.f2e, true);
  } catch (const std::invalid_argument& e) {
    std::cerr << "vhmmt netem: " << e.what() << "\n";
    return 2;
  }
  if (o.channels != ".*") cfg.channels = o.channels;
  if (!o.e2f_channels.empty()) cfg.e2f_channels = o.e2f_channels;
  if (!o.f2e_channels.empty()) cfg.f2e_channels = o.f2e_channels;
  for (auto* r : {&cfg.channels, &cfg.e2f_channels, &cfg.f2e_channels}) {
    try {
      std::regex re(*r);
    } catch (const std::regex_error& e) {
      std::cerr << "vhmmt netem: bad channel regex '" << *r << "': " << e.what() << "\n";
      return 2;
    }
  }
  return 0;
}

/// relays until SIGINT/SIGTERM or --duration-s, then prints the stats line.
int runRelay(const Options& o, const vhmmt::comm::LinkConfig& cfg) {
  using namespace vhmmt::comm;
  NetemRelay relay(o.from, o.to, cfg, o.seed);
  vhmmt::tools::installStopHandlers();
  std::cerr << "netem: " << o.from << " -> " << o.to << "\n  e2f (" << cfg.e2f_channels << "): "
            << cfg.e2f.describe() << "\n  f2e (" << cfg.f2e_channels << "): " << cfg.f2e.describe() << "\n";
  if (!o.ready_file.empty()) {
    FILE* f = std::fopen(o.ready_file.c_str(), "w");
    if (f) std::fclose(f);
  }
  relay.run(g_stop, vhmmt::fromSeconds(o.duration_s), vhmmt::fromSeconds(o.stats_period_s),
            [](NetemRelay& r) {
              std::cerr << r.statsLine() << std::endl;
              r.publishStats();
            });
  // deliver what is still in flight? No: a stopped link drops it, as a cut network would.
  std::cout << relay.statsLine() << std::endl;
  return 0;
}

std::function<int()> setup(CLI::App& app) {
  auto o = std::make_shared<Options>();
  addEndpointOptions(app, *o);
  addLinkOptions(app, *o);
  addRelayOptions(app, *o);
  return [o]() -> int {
    vhmmt::comm::LinkConfig cfg = baseLinkConfig(*o);
    if (const int rc = applyOverrides(*o, cfg)) return rc;
    return runRelay(*o, cfg);
  };
}

}  // namespace

VHMMT_COMMAND(netem, "network emulator: relay LCM between two URLs with delay, jitter, loss, bandwidth", setup);

// vhmmt lcmlog: record an LCM bus to an lcm-logger-format file (with a channel filter), and
// summarise a log (per-channel count, size, rate, time span).
#include <atomic>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>

#include "comm/lcm_log.hpp"
#include "tools/command.hpp"
#include "tools/stop_signal.hpp"

namespace {

std::atomic<bool>& g_stop = vhmmt::tools::stopRequested();

struct Options {
  std::string url = "udpm://239.255.76.67:7667?ttl=0";
  std::string out, in;
  std::string channels = ".*";
  double duration_s = 0.0;
  int64_t max_events = 0;
  std::string ready_file;
};

int runRecord(const Options& o) {
  vhmmt::comm::Transport t(o.url);
  vhmmt::comm::LogRecorder rec(o.out, o.channels);
  rec.attach(t);
  if (!o.ready_file.empty()) std::ofstream(o.ready_file) << "ready\n";
  const vhmmt::utime_t t0 = vhmmt::wallNowUs();
  while (!g_stop) {
    t.handleTimeout(50);
    if (o.duration_s > 0 && vhmmt::wallNowUs() - t0 >= vhmmt::fromSeconds(o.duration_s)) break;
    if (o.max_events > 0 && static_cast<int64_t>(rec.events()) >= o.max_events) break;
  }
  const uint64_t n = rec.events();
  rec.close();
  std::cout << "lcmlog record: " << n << " events to " << o.out << std::endl;
  return 0;
}

int runInfo(const Options& o) {
  struct Ch {
    uint64_t n = 0, bytes = 0;
    vhmmt::utime_t first = 0, last = 0;
  };
  std::map<std::string, Ch> chans;
  vhmmt::comm::LogReader r(o.in);
  vhmmt::comm::LogRecord rec;
  uint64_t total = 0;
  while (r.next(rec)) {
    Ch& c = chans[rec.channel];
    if (c.n == 0) c.first = rec.utime;
    c.last = rec.utime;
    ++c.n;
    c.bytes += rec.data.size();
    ++total;
  }
  if (total == 0 && r.fileBytes() > 0) {
    std::fprintf(stderr, "lcmlog info: %s: not an LCM event log (no event in its %llu bytes)\n", o.in.c_str(),
                 static_cast<unsigned long long>(r.fileBytes()));
    return 2;
  }
  std::printf("%-24s %10s %12s %10s %12s\n", "channel", "events", "bytes", "rate_hz", "span_s");
  for (auto& [name, c] : chans) {
    const double span = vhmmt::toSeconds(c.last - c.first);
    std::printf("%-24s %10llu %12llu %10.2f %12.3f\n", name.c_str(), static_cast<unsigned long long>(c.n),
                static_cast<unsigned long long>(c.bytes), span > 0 ? (c.n - 1) / span : 0.0, span);
  }
  std::printf("total %llu events\n", static_cast<unsigned long long>(total));
  if (r.corruptRegions() > 0) {
    std::printf("corrupt: %llu regions (%llu bytes) skipped; the events between them were read\n",
                static_cast<unsigned long long>(r.corruptRegions()), static_cast<unsigned long long>(r.corruptBytes()));
    std::fprintf(stderr, "lcmlog info: %s has %llu corrupt regions (%llu bytes)\n", o.in.c_str(),
                 static_cast<unsigned long long>(r.corruptRegions()), static_cast<unsigned long long>(r.corruptBytes()));
  }
  if (r.truncated()) {
    // an interrupted writer (e.g. run.lcm.part): the last event is incomplete
    std::printf("truncated: %llu bytes after the last complete event (event %llu ends at byte "
                "%llu of %llu); the last event is incomplete\n",
                static_cast<unsigned long long>(r.fileBytes() - r.goodBytes()),
                static_cast<unsigned long long>(r.events()),
                static_cast<unsigned long long>(r.goodBytes()),
                static_cast<unsigned long long>(r.fileBytes()));
    std::fprintf(stderr, "lcmlog info: %s is truncated (%llu trailing bytes)\n", o.in.c_str(),
                 static_cast<unsigned long long>(r.fileBytes() - r.goodBytes()));
  }
  return 0;
}

std::function<int()> setup(CLI::App& app) {
  auto o = std::make_shared<Options>();
  app.description("LCM event logs (lcm-logger format; replay with lcm-logplayer).");
  app.require_subcommand(1);
  CLI::App* rec = app.add_subcommand("record", "record channels matching --channels from --url until SIGINT/SIGTERM");
  rec->add_option("--url", o->url, "LCM URL")->capture_default_str();
  rec->add_option("--out", o->out, "log file (written as FILE.part, renamed at the end)")->required();
  rec->add_option("--channels", o->channels, "channel regex")->capture_default_str();
  rec->add_option("--duration-s", o->duration_s, "stop after this long (0: until a signal)")
      ->check(CLI::Range(0.0, 1e7));
  rec->add_option("--max-events", o->max_events, "stop after this many events (0: no limit)")
      ->check(CLI::Range(int64_t(0), int64_t(1e15)));
  rec->add_option("--ready-file", o->ready_file, "write this file once subscribed");
  CLI::App* info = app.add_subcommand("info", "per-channel summary of a log");
  info->add_option("log", o->in, "log file")->required()->check(CLI::ExistingFile);
  return [o, rec]() -> int {
    vhmmt::tools::installStopHandlers();
    return rec->parsed() ? runRecord(*o) : runInfo(*o);
  };
}

}  // namespace

VHMMT_COMMAND(lcmlog, "record an LCM bus to a log file, or summarise a log", setup);

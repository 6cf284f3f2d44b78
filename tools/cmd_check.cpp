// vhmmt check ROOT --out DIR: the physics regression suite (scenarios/regression/README.md).
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <thread>

#include "comm/config.hpp"
#include "regress/golden.hpp"
#include "regress/overrides.hpp"
#include "tools/command.hpp"
#include "chain/output.hpp"

namespace {
namespace fs = std::filesystem;
using namespace vhmmt::regress;

struct CheckOptions {
  std::string root = "scenarios/regression";
  std::string out = "out/check";
  std::string only;
  std::vector<std::string> sets;
  int jobs = 2;
  bool update = false, quiet = false;
};

struct CaseOutcome {
  int rc = -1;
  double wall_s = 0.0;
  std::vector<MetricResult> results;
  bool pass() const {
    if (rc != 0 || results.empty()) return false;
    for (const auto& r : results)
      if (!r.pass) return false;
    return true;
  }
};

std::string quoted(const std::string& s) { return "'" + s + "'"; }

/// Runs one case as a subprocess of this binary (`vhmmt run` or `vhmmt probe`) into DIR/CASE.
CaseOutcome runCase(const RegressionCase& c, const std::vector<Override>& sets, const std::string& out) {
  const fs::path dir = fs::path(out) / c.name;
  fs::create_directories(dir);
  const std::string scen = (dir / "scenario.yaml").string(), run = (dir / "run").string();
  writeOverridden(c.scenario_path, sets, scen);
  fs::remove(fs::path(run) / "summary.json");
  const std::string self = vhmmt::tools::selfExecutable();
  const std::string cmd = quoted(self) + (c.probe.empty() ? " run -q " : " probe " + c.probe + " ") + quoted(scen) +
                          " --out " + quoted(run) + " > " + quoted((dir / "log.txt").string()) + " 2>&1";
  const auto t0 = std::chrono::steady_clock::now();
  CaseOutcome o;
  const int st = std::system(cmd.c_str());
  o.rc = WIFEXITED(st) ? WEXITSTATUS(st) : 128;
  o.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::ifstream in(fs::path(run) / "summary.json");
  if (in) o.results = compare(c, nlohmann::json::parse(in, nullptr, false));
  return o;
}

std::vector<CaseOutcome> runAll(const std::vector<RegressionCase>& cases, const std::vector<Override>& sets,
                                const CheckOptions& o) {
  std::vector<CaseOutcome> res(cases.size());
  std::atomic<size_t> next{0}, done{0};
  std::mutex mu;
  auto worker = [&] {
    for (size_t i; (i = next++) < cases.size();) {
      res[i] = runCase(cases[i], sets, o.out);
      std::lock_guard<std::mutex> lk(mu);
      if (!o.quiet)
        std::fprintf(stderr, "[%zu/%zu] %-22s %s (%.1f s)\n", ++done, cases.size(), cases[i].name.c_str(),
                     res[i].rc != 0 ? "RUN FAILED" : res[i].pass() ? "pass" : "FAIL", res[i].wall_s);
    }
  };
  std::vector<std::thread> pool;
  for (int k = 0; k < std::min<int>(o.jobs, cases.size()); ++k) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  return res;
}

std::string num(const std::optional<double>& v) {
  if (!v) return "-";
  char b[32];
  std::snprintf(b, sizeof(b), "%.6g", *v);
  return b;
}

/// Prints the diff table and returns check.json.
nlohmann::json report(const std::vector<RegressionCase>& cases, const std::vector<CaseOutcome>& res) {
  std::printf("%-22s %-30s %14s %14s %12s  %s\n", "case", "metric", "golden", "now", "tolerance", "pass");
  nlohmann::json j = nlohmann::json::array();
  for (size_t i = 0; i < cases.size(); ++i) {
    nlohmann::json jc{{"case", cases[i].name}, {"rc", res[i].rc}, {"pass", res[i].pass()},
                      {"wall_s", res[i].wall_s}, {"metrics", nlohmann::json::array()}};
    if (res[i].rc != 0)
      std::printf("%-22s %-30s (run exited with %d: see its log.txt)\n", cases[i].name.c_str(), "-", res[i].rc);
    for (const auto& r : res[i].results) {
      std::printf("%-22s %-30s %14s %14s %12s  %s\n", cases[i].name.c_str(), r.metric.name.c_str(),
                  num(r.metric.golden).c_str(), num(r.now).c_str(), num(r.metric.tolerance()).c_str(),
                  r.pass ? "yes" : "NO");
      jc["metrics"].push_back({{"name", r.metric.name}, {"path", r.metric.path},
                               {"golden", r.metric.golden ? nlohmann::json(*r.metric.golden) : nlohmann::json()},
                               {"now", r.now ? nlohmann::json(*r.now) : nlohmann::json()},
                               {"tolerance", r.metric.tolerance()}, {"pass", r.pass}});
    }
    j.push_back(jc);
  }
  return j;
}

int finish(const std::vector<RegressionCase>& cases, const std::vector<CaseOutcome>& res, const CheckOptions& o) {
  nlohmann::json j{{"root", o.root}, {"sets", o.sets}, {"update", o.update}, {"cases", report(cases, res)}};
  int failed = 0, metrics_failed = 0;
  for (size_t i = 0; i < cases.size(); ++i) {
    failed += !res[i].pass();
    for (const auto& r : res[i].results) metrics_failed += !r.pass;
  }
  j["cases_failed"] = failed;
  j["metrics_failed"] = metrics_failed;
  vhmmt::chain::writeFileAtomic((fs::path(o.out) / "check.json").string(), j.dump(2) + "\n");
  if (o.update) {
    int runs_failed = 0;
    for (size_t i = 0; i < cases.size(); ++i) {
      if (res[i].rc != 0) {
        ++runs_failed;
        continue;
      }
      for (const auto& line : updateGolden(cases[i], res[i].results)) std::printf("updated %s\n", line.c_str());
    }
    return runs_failed ? 1 : 0;
  }
  std::printf("%d of %zu cases failed (%d metrics); %s/check.json\n", failed, cases.size(), metrics_failed,
              o.out.c_str());
  return failed ? 1 : 0;
}

std::function<int()> setupCheck(CLI::App& app) {
  auto o = std::make_shared<CheckOptions>();
  app.add_option("root", o->root, "folder of regression cases (CASE/scenario.yaml + CASE/golden.json)")
      ->capture_default_str();
  app.add_option("--out,-o", o->out, "output folder: CASE/ (scenario, run, log.txt) and check.json")
      ->capture_default_str();
  app.add_option("--jobs,-j", o->jobs, "cases run at once")->check(CLI::Range(1, 64))->capture_default_str();
  app.add_option("--only", o->only, "comma-separated case names (default: every case)");
  app.add_option("--set", o->sets, "KEY=VALUE scenario override applied to every case (repeatable), "
                                   "e.g. phantom.contact_stiffness_n_per_m=6300");
  app.add_flag("--update", o->update, "rewrite the goldens with the measured values and print what changed");
  app.add_flag("--quiet,-q", o->quiet, "no progress lines");
  app.footer(
      "Runs every case (vhmmt run, or vhmmt probe for built-in probes), prints the diff table "
      "(case, metric, golden, now, tolerance, pass), writes DIR/check.json. Exit 0: all pass; 1: a "
      "metric is out of tolerance or a run failed; 2: bad case files or options. Format: "
      "scenarios/regression/README.md.");
  return [o]() {
    std::vector<Override> sets;
    for (const auto& s : o->sets) sets.push_back(parseOverride(s));
    if (o->update && !sets.empty()) throw vhmmt::ConfigError("options --update and --set: goldens come from the committed scenarios only");
    const auto cases = discoverCases(o->root, o->only);
    fs::create_directories(o->out);
    if (!o->quiet)
      std::fprintf(stderr, "vhmmt check: %zu cases from %s, %d at a time -> %s\n", cases.size(), o->root.c_str(),
                   o->jobs, o->out.c_str());
    const auto res = runAll(cases, sets, *o);
    return finish(cases, res, *o);
  };
}

}  // namespace

VHMMT_COMMAND(check, "physics regression: run the regression cases, compare with golden metrics", setupCheck);

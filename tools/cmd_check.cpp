// vhmmt check ROOT --out DIR: the physics regression suite (scenarios/regression/README.md).
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "comm/config.hpp"
#include "comm/out_folder.hpp"
#include "regress/golden.hpp"
#include "regress/overrides.hpp"
#include "regress/runner.hpp"
#include "tools/command.hpp"
#include "tools/stop_signal.hpp"
#include "chain/output.hpp"

namespace {
namespace fs = std::filesystem;
using namespace vhmmt::regress;

struct CheckOptions {
  std::string root = "scenarios/regression";
  std::string out = "out/check";
  std::string only;
  std::vector<std::string> sets;
  std::string cache = ".vhmmt-cache";
  int jobs = 2;
  bool update = false, quiet = false, no_cache = false;
};

struct CaseOutcome {
  int rc = -1;  ///< -1: not run (or stopped by an interrupt)
  double wall_s = 0.0;
  std::vector<MetricResult> results;
  bool pass() const {
    if (rc != 0 || results.empty()) return false;
    for (const auto& r : results)
      if (!r.pass) return false;
    return true;
  }
};

fs::path caseDir(const CheckOptions& o, const RegressionCase& c) { return fs::path(o.out) / c.name; }

/// The case's process: `vhmmt run` (with the phase cache options) or `vhmmt probe`, into DIR/CASE/run.
Command caseCommand(const RegressionCase& c, const CheckOptions& o) {
  const fs::path dir = caseDir(o, c);
  const std::string scen = (dir / "scenario.yaml").string(), run = (dir / "run").string();
  std::vector<std::string> a{vhmmt::tools::selfExecutable()};
  if (!c.probe.empty()) {
    a.insert(a.end(), {"probe", c.probe, scen, "--out", run});
  } else {
    a.insert(a.end(), {"run", "-q", scen, "--out", run});
    if (o.no_cache) a.push_back("--no-cache");
    else a.insert(a.end(), {"--cache", o.cache});
  }
  return {a, (dir / "log.txt").string()};
}

CaseOutcome outcome(const RegressionCase& c, const CheckOptions& o, int rc, double wall_s) {
  CaseOutcome r{rc, wall_s, {}};
  std::ifstream in(caseDir(o, c) / "run" / "summary.json");
  if (in) r.results = compare(c, nlohmann::json::parse(in, nullptr, false));
  return r;
}

/// Runs the cases as child processes; false if SIGINT/SIGTERM stopped them.
bool runAll(const std::vector<RegressionCase>& cases, const CheckOptions& o, std::vector<CaseOutcome>& res) {
  std::vector<Command> cmds;
  for (const auto& c : cases) cmds.push_back(caseCommand(c, o));
  size_t done = 0;
  return runCommands(cmds, o.jobs, vhmmt::tools::stopRequested(), [&](size_t i, int rc, double wall_s) {
    res[i] = outcome(cases[i], o, rc, wall_s);
    if (!o.quiet)
      std::fprintf(stderr, "[%zu/%zu] %-22s %s (%.1f s)\n", ++done, cases.size(), cases[i].name.c_str(),
                   rc != 0 ? "RUN FAILED" : res[i].pass() ? "pass" : "FAIL", wall_s);
  });
}

/// After SIGINT/SIGTERM: the stopped cases' outputs are removed, nothing is recorded.
int interrupted(const std::vector<RegressionCase>& cases, const std::vector<CaseOutcome>& res, const CheckOptions& o) {
  size_t finished = 0;
  for (size_t i = 0; i < cases.size(); ++i) {
    std::error_code ec;
    if (res[i].rc < 0) fs::remove_all(caseDir(o, cases[i]) / "run", ec);
    else ++finished;
  }
  std::fprintf(stderr, "vhmmt check: interrupted; %zu of %zu cases finished, nothing recorded (no check.json%s)\n",
               finished, cases.size(), o.update ? ", no golden updated" : "");
  return 130;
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

/// --update: rewrites each case's golden from its run; 1 if a run failed or a metric could not
/// be measured (its golden stays as it was).
int updateGoldens(const std::vector<RegressionCase>& cases, const std::vector<CaseOutcome>& res) {
  int not_updated = 0;
  for (size_t i = 0; i < cases.size(); ++i) {
    if (res[i].rc != 0) {
      ++not_updated;
      continue;
    }
    for (const auto& line : updateGolden(cases[i], res[i].results)) std::printf("updated %s\n", line.c_str());
    for (const auto& m : unmeasured(cases[i], res[i].results)) {
      std::fprintf(stderr, "vhmmt check: warning: %s: not a number in the run's summary.json; golden not updated\n",
                   m.c_str());
      ++not_updated;
    }
  }
  if (not_updated) std::fprintf(stderr, "vhmmt check --update: %d failed runs or unmeasured metrics\n", not_updated);
  return not_updated ? 1 : 0;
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
  if (o.update) return updateGoldens(cases, res);
  std::printf("%d of %zu cases failed (%d metrics); %s/check.json\n", failed, cases.size(), metrics_failed,
              o.out.c_str());
  return failed ? 1 : 0;
}

/// The absolute path without symlinks and without a trailing separator.
fs::path normalized(const fs::path& p) {
  const fs::path n = fs::weakly_canonical(fs::absolute(p));
  return n.has_filename() ? n : n.parent_path();
}

bool within(const fs::path& p, const fs::path& dir) {
  return std::mismatch(dir.begin(), dir.end(), p.begin(), p.end()).first == dir.end();
}

/// The outputs (DIR/check.json, DIR/CASE/...) must not land on the committed case files.
void refuseOverlap(const CheckOptions& o, const std::vector<RegressionCase>& cases) {
  const fs::path root = normalized(o.root), out = normalized(o.out);
  bool clash = within(out, root);
  for (const auto& c : cases) clash = clash || within(root, out / c.name);
  if (clash)
    throw vhmmt::ConfigError("option --out " + o.out + ": overlaps the regression cases in " + o.root +
                             " (their files would be overwritten); choose a folder outside it");
}

/// Every case's scenario (with the overrides) is checked before anything runs or is written.
std::vector<Override> validated(const CheckOptions& o, const std::vector<RegressionCase>& cases) {
  std::vector<Override> sets;
  for (const auto& s : o.sets) sets.push_back(parseOverride(s));
  if (o.update && !sets.empty())
    throw vhmmt::ConfigError("options --update and --set: goldens come from the committed scenarios only");
  vhmmt::comm::checkOutFolder(o.out);
  refuseOverlap(o, cases);
  for (const auto& c : cases) validateOverridden(c.scenario_path, sets);
  return sets;
}

/// DIR/CASE/scenario.yaml for every case, no outputs of an earlier check left to be mistaken for this one's.
void prepare(const CheckOptions& o, const std::vector<RegressionCase>& cases, const std::vector<Override>& sets) {
  fs::create_directories(o.out);
  fs::remove(fs::path(o.out) / "check.json");
  for (const auto& c : cases) {
    fs::create_directories(caseDir(o, c));
    fs::remove_all(caseDir(o, c) / "run");
    writeOverridden(c.scenario_path, sets, (caseDir(o, c) / "scenario.yaml").string());
  }
}

std::function<int()> setupCheck(CLI::App& app) {
  auto o = std::make_shared<CheckOptions>();
  app.add_option("root", o->root, "folder of regression cases (CASE/scenario.yaml + CASE/golden.json)")
      ->capture_default_str();
  app.add_option("--out,-o", o->out, "output folder (outside ROOT): CASE/ (scenario, run, log.txt) and check.json")
      ->capture_default_str();
  app.add_option("--jobs,-j", o->jobs, "cases run at once")->check(CLI::Range(1, 64))->capture_default_str();
  app.add_option("--only", o->only, "comma-separated case names (default: every case)");
  app.add_option("--set", o->sets, "KEY=VALUE scenario override applied to every case (repeatable), "
                                   "e.g. phantom.contact_stiffness_n_per_m=6300");
  app.add_flag("--update", o->update, "rewrite the goldens with the measured values and print what changed");
  app.add_option("--cache", o->cache,
                 "phase cache of the cases run with vhmmt run (calibration, sweep, patient model; passed on "
                 "as vhmmt run --cache); a relative path is taken from the working directory")
      ->capture_default_str();
  app.add_flag("--no-cache", o->no_cache, "run every phase again, store nothing (vhmmt run --no-cache)");
  app.add_flag("--quiet,-q", o->quiet, "no progress lines");
  app.footer(
      "Checks every case's files and scenario (with the --set overrides) first, then runs the cases "
      "(vhmmt run, or vhmmt probe for built-in probes) as child processes, prints the diff table "
      "(case, metric, golden, now, tolerance, pass), writes DIR/check.json. The phase cache goes to "
      "./.vhmmt-cache in the working directory unless --cache DIR moves it (the suite's teleop cases "
      "store ~0.5 GB there; it is shared with vhmmt run, study and tune started from the same folder). "
      "SIGINT/SIGTERM stop the check: the running cases are stopped, nothing is recorded. Exit 0: all "
      "pass; 1: a metric is out of tolerance or a run failed (--update: or a metric could not be "
      "measured); 2: bad case files or options; 130: interrupted. Format: scenarios/regression/README.md.");
  return [o]() {
    vhmmt::tools::installStopHandlers();
    const auto cases = discoverCases(o->root, o->only);
    const auto sets = validated(*o, cases);
    prepare(*o, cases, sets);
    if (!o->quiet)
      std::fprintf(stderr, "vhmmt check: %zu cases from %s, %d at a time -> %s\n", cases.size(), o->root.c_str(),
                   o->jobs, o->out.c_str());
    std::vector<CaseOutcome> res(cases.size());
    if (!runAll(cases, *o, res)) return interrupted(cases, res, *o);
    return finish(cases, res, *o);
  };
}

}  // namespace

VHMMT_COMMAND(check, "physics regression: run the regression cases, compare with golden metrics", setupCheck);

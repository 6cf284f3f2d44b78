// vhmmt study STUDY.yaml --out DIR: a batch simulated user study (conditions x subjects x
// repetitions), each case a `vhmmt run` subprocess; resumable, parallel, sharded; then the report.
// vhmmt study merge --out DIR SHARD_DIR...: combines shard outputs and writes the report.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <cmath>
#include <map>

#include "comm/config.hpp"
#include "comm/out_folder.hpp"
#include "study/report.hpp"
#include "study/runner.hpp"
#include "study/spec.hpp"
#include "tools/command.hpp"
#include "chain/tuning.hpp"

namespace {
namespace fs = std::filesystem;
using namespace vhmmt::study;

struct StudyOptions {
  std::string study, out = "out/study", shard = "1/1", runner;
  std::vector<std::string> merge_dirs;
  int jobs = 2;
  bool quiet = false, no_plot = false, no_report = false, retry_failed = false, no_runs = false, list = false,
       no_validate = false;
};

std::string plotScript(bool no_plot) { return no_plot ? "" : std::string(VHMMT_SOURCE_DIR) + "/tools/plot_study.py"; }

/// A whole number of 1 to 6 digits (no sign, no spaces, nothing after it).
bool isCount(const std::string& s) {
  return !s.empty() && s.size() <= 6 && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

void parseShard(const std::string& s, RunOptions& o) {
  const auto slash = s.find('/');
  const std::string i = s.substr(0, slash), n = slash == std::string::npos ? "" : s.substr(slash + 1);
  if (!isCount(i) || !isCount(n)) throw vhmmt::ConfigError("--shard: '" + s + "' is not i/N (two whole numbers)");
  o.shard = std::stoi(i);
  o.shards = std::stoi(n);
  if (o.shards < 1 || o.shard < 1 || o.shard > o.shards) throw vhmmt::ConfigError("--shard: '" + s + "' needs 1 <= i <= N");
}

void writeTiming(const std::string& out, const RunStats& r, const ReportTiming* rt, double total_s) {
  const double report_s = rt ? rt->collect_s + rt->stats_s + rt->tables_s + rt->plots_s + rt->html_s : 0.0;
  const double overhead = std::max(0.0, total_s - r.busy_wall_s) + r.sched_cpu_s;
  nlohmann::json j{{"wall_s", total_s}, {"setup_s", r.setup_s}, {"busy_wall_s", r.busy_wall_s},
                   {"cases_wall_sum_s", r.cases_wall_s}, {"scheduler_cpu_s", r.sched_cpu_s}, {"report_s", report_s},
                   {"cases_run", r.ran}, {"cases_resumed", r.skipped}, {"cases_failed", r.failed},
                   {"overhead_s", overhead}, {"overhead_fraction", total_s > 0 ? overhead / total_s : 0.0}};
  if (rt) j["report"] = {{"collect_s", rt->collect_s}, {"stats_s", rt->stats_s}, {"tables_s", rt->tables_s}, {"plots_s", rt->plots_s}, {"html_s", rt->html_s}};
  writeAtomic(out + "/timing.json", j.dump(1) + "\n");
}

int runCommand(const StudyOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  if (o.study.empty()) throw vhmmt::ConfigError("vhmmt study: give a study file (or `vhmmt study merge`)");
  const Study st = expandStudy(loadStudy(o.study));
  RunOptions ro;
  parseShard(o.shard, ro);
  if (o.list) {
    for (const auto& c : st.cases)
      if (c.index % ro.shards == ro.shard - 1) std::cout << c.index << " " << c.id << " " << c.label << "\n";
    return 0;
  }
  ro.out_dir = o.out, ro.jobs = o.jobs, ro.vhmmt_exe = o.runner, ro.retry_failed = o.retry_failed, ro.quiet = o.quiet;
  ro.run_in_process = vhmmt::tools::runCaseInProcess;  // used when no --runner is given
  ro.keep_runs = !o.no_runs;
  if (!o.no_validate) ro.validate = vhmmt::chain::validateCases;
  if (!o.quiet)
    std::cerr << "vhmmt study: " << st.spec.name << ": " << st.cases.size() << " cases (" << st.spec.conditions.size()
              << " conditions) -> " << o.out << (ro.shards > 1 ? ", shard " + o.shard : "") << ", " << o.jobs << " jobs\n";
  const RunStats r = runStudy(st, ro);
  if (r.interrupted) {
    std::cerr << "vhmmt study: interrupted; " << r.ran << " cases recorded, run the same command again to resume\n";
    return 130;
  }
  ReportTiming rt;
  const bool report = ro.shards == 1 && !o.no_report;
  if (report) rt = writeReport(o.out, plotScript(o.no_plot), o.quiet);
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  writeTiming(o.out, r, report ? &rt : nullptr, total);
  if (!o.quiet) {
    std::cerr << "vhmmt study: " << r.ran << " run, " << r.skipped << " resumed, " << r.failed << " failed, wall "
              << total << " s (cases " << r.cases_wall_s << " s summed)\n";
    if (report) std::cerr << "report: " << o.out << "/report.html\n";
    else if (ro.shards > 1) std::cerr << "shard done; after every shard: vhmmt study merge --out DIR SHARD_DIRS...\n";
  }
  return r.failed > 0 || (report && rt.failed > 0) ? 1 : 0;
}

/// A folder's results: id -> record. @throws vhmmt::ConfigError naming an unreadable one.
std::map<std::string, nlohmann::json> resultsOf(const std::string& dir) {
  std::map<std::string, nlohmann::json> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(fs::path(dir) / "results", ec)) {
    if (e.path().extension() != ".json") continue;  // ID.json.tmp.PID, ID.json.corrupt
    const auto r = readResult(e.path().string());
    if (r.is_null())
      throw vhmmt::ConfigError(e.path().string() + ": unreadable result (run that shard again: the case runs again)");
    out[e.path().stem().string()] = r;
  }
  return out;
}

/// Two results of one case agree when their status and every measure agree (n/a = n/a).
bool sameResult(const nlohmann::json& a, const nlohmann::json& b, const nlohmann::json& measures) {
  if (a["status"] != b["status"]) return false;
  for (const auto& m : measures) {
    const double x = jsonPathNumber(a.value("summary", nlohmann::json()), m["path"]);
    const double y = jsonPathNumber(b.value("summary", nlohmann::json()), m["path"]);
    if (!(x == y || (std::isnan(x) && std::isnan(y)))) return false;
  }
  return true;
}

struct MergeSource {
  std::string dir;
  std::map<std::string, nlohmann::json> results;
};

/// Refuses two folders holding different results for one case (whatever the argument order).
void checkConflicts(const std::vector<MergeSource>& src, const nlohmann::json& man) {
  std::map<std::string, std::string> label;
  for (const auto& c : man["cases"]) label[c["id"]] = c["label"];
  std::map<std::string, const MergeSource*> first;
  for (const auto& s : src)
    for (const auto& [id, r] : s.results) {
      const auto [it, fresh] = first.emplace(id, &s);
      const nlohmann::json& q = it->second->results.at(id);
      if (fresh || sameResult(q, r, man["measures"])) continue;
      throw vhmmt::ConfigError("case " + (label.count(id) ? label[id] : std::string("?")) + " (" + id + ") has different results in " +
                               it->second->dir + " (" + q["status"].get<std::string>() + ") and " + s.dir + " (" +
                               r["status"].get<std::string>() + "): remove the wrong results/" + id + ".json, then merge again");
    }
}

/// Every input checked before anything is written: this study's manifests, readable results
/// that agree. --out itself comes first when it already holds the study.
std::vector<MergeSource> checkShards(const StudyOptions& o, const nlohmann::json& man, bool out_has_study) {
  std::vector<MergeSource> src;
  if (out_has_study) src.push_back({o.out, resultsOf(o.out)});
  for (const auto& d : o.merge_dirs) {
    if (fs::weakly_canonical(d) == fs::weakly_canonical(o.out)) continue;
    const auto m = readStudyManifest(d);
    if (m["digest"] != man["digest"])
      throw vhmmt::ConfigError(d + ": key 'digest': '" + m["digest"].get<std::string>() + "' is another study than " + o.out +
                               " ('" + man["digest"].get<std::string>() + "')");
    src.push_back({d, resultsOf(d)});
  }
  checkConflicts(src, man);
  return src;
}

/// DIR/cases/ID.yaml, DIR/results/ID.json, DIR/runs/ID (ID: 16 hex digits; no .tmp, .part).
bool isCaseEntry(const std::string& sub, const std::string& name) {
  const std::string ext = sub == "cases" ? ".yaml" : sub == "results" ? ".json" : "";
  if (name.size() != 16 + ext.size() || name.compare(16, std::string::npos, ext) != 0) return false;
  return std::all_of(name.begin(), name.begin() + 16, [](char c) { return std::isxdigit(static_cast<unsigned char>(c)); });
}

/// Copies what `from` has and `to` lacks (cases, results, runs), each through NAME.part + rename.
void copyMissing(const std::string& from, const std::string& to) {
  for (const char* sub : {"cases", "results", "runs"}) {
    const fs::path src = fs::path(from) / sub, dst = fs::path(to) / sub;
    if (!fs::exists(src)) continue;
    fs::create_directories(dst);
    for (const auto& e : fs::directory_iterator(src)) {
      const std::string name = e.path().filename().string();
      if (!isCaseEntry(sub, name) || fs::exists(dst / name)) continue;
      const fs::path part = dst / (name + ".part");
      fs::remove_all(part);
      fs::copy(e.path(), part, fs::copy_options::recursive);
      fs::rename(part, dst / name);
    }
  }
}

int mergeCommand(const StudyOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  vhmmt::comm::checkOutFolder(o.out);
  const bool own = fs::exists(o.out + "/study.json");
  if (!own && o.merge_dirs.empty())
    throw vhmmt::ConfigError("vhmmt study merge: " + o.out + " has no study.json and no shard folders were given");
  const nlohmann::json man = readStudyManifest(own ? o.out : o.merge_dirs.front());
  const auto sources = checkShards(o, man, own);  // nothing is written before this
  fs::create_directories(o.out);
  if (!own) writeAtomic(o.out + "/study.json", man.dump(1) + "\n");
  for (const auto& s : sources)
    if (s.dir != o.out) copyMissing(s.dir, o.out);
  const auto rt = writeReport(o.out, plotScript(o.no_plot), o.quiet);
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!o.quiet)
    std::cerr << "vhmmt study merge: " << man["cases"].size() << " cases, " << rt.failed << " failed, " << rt.missing
              << " missing, " << total << " s; report: " << o.out << "/report.html\n";
  if (rt.missing > 0) {
    std::cerr << "vhmmt study merge: " << rt.missing << " cases have no result (a shard did not finish?)\n";
    return 1;
  }
  return rt.failed > 0 ? 1 : 0;
}

std::function<int()> setupStudy(CLI::App& app) {
  auto o = std::make_shared<StudyOptions>();
  app.add_option("study", o->study, "study YAML (schema: scenarios/studies/README.md)")->check(CLI::ExistingFile);
  app.add_option("--out,-o", o->out, "output folder (running again resumes)")->capture_default_str();
  app.add_option("--jobs,-j", o->jobs, "cases run at once, each a process (results do not depend on it)")
      ->check(CLI::Range(1, 256))->capture_default_str();
  app.add_option("--shard", o->shard, "run slice i of N (cases with index % N == i-1); then `vhmmt study merge`")
      ->capture_default_str();
  app.add_option("--runner", o->runner, "program run as `RUNNER run CASE.yaml --out DIR --quiet` (default: this vhmmt)");
  app.add_flag("--retry-failed", o->retry_failed, "run cases recorded as failed again");
  app.add_flag("--no-runs", o->no_runs, "keep only results/ (drop each case's run folder: frames, state.csv)");
  app.add_flag("--no-report", o->no_report, "skip the report at the end");
  app.add_flag("--no-plot", o->no_plot, "report without PNG plots (python3-matplotlib)");
  app.add_flag("--no-validate", o->no_validate, "do not load each condition's first case as a scenario before running");
  app.add_flag("--list", o->list, "print the cases (index, id, label) of --shard and exit");
  app.add_flag("--quiet,-q", o->quiet, "no progress output");
  CLI::App* merge = app.add_subcommand("merge", "combine shard output folders into --out and write the report");
  merge->add_option("shards", o->merge_dirs, "shard output folders (none: the shards wrote into --out itself)");
  merge->add_option("--out,-o", o->out, "merged output folder")->required();
  merge->add_flag("--no-plot", o->no_plot, "report without PNG plots");
  merge->add_flag("--quiet,-q", o->quiet, "no progress output");
  app.footer(
      "Writes DIR/study.json (manifest), DIR/cases/ID.yaml, DIR/runs/ID/, DIR/results/ID.json (atomic, per case), "
      "DIR/results.csv, DIR/stats.json, DIR/report/ (tables as CSV and Markdown, PNG plots), DIR/report.html, "
      "DIR/report.md and DIR/timing.json. Exit code 0: every case ok; 1: some failed; 2: bad input; 130: interrupted "
      "(run again to resume).");
  return [o, merge]() { return merge->parsed() ? mergeCommand(*o) : runCommand(*o); };
}

}  // namespace

VHMMT_COMMAND(study, "run a batch simulated user study (parallel, resumable, sharded) and write its report", setupStudy);

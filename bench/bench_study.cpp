// The study machinery's own cost for the paper's study (75 cases, 12 measures): expanding the
// study file into cases, a resume pass over a finished folder (what scheduling costs besides
// waiting for the cases), the statistics, and the report without plots. Compare with the
// cases' own wall time (DIR/timing.json) for the < 2 % overhead goal.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "study/report.hpp"
#include "study/runner.hpp"
#include "study/spec.hpp"

namespace fs = std::filesystem;
using namespace vhmmt::study;

namespace {

/// scenarios/studies copied next to a stand-in ../task_paper.yaml (the sonographer's scenario).
struct PaperFixture {
  fs::path dir = fs::temp_directory_path() / ("vhmmt_bench_study_" + std::to_string(::getpid()));
  std::string study;
  PaperFixture() {
    fs::create_directories(dir / "studies");
    fs::copy_file(VHMMT_SOURCE_DIR "/scenarios/teleop_demo.yaml", dir / "task_paper.yaml", fs::copy_options::overwrite_existing);
    for (const char* f : {"paper.yaml", "paper_reference.yaml"})
      fs::copy_file(fs::path(VHMMT_SOURCE_DIR "/scenarios/studies") / f, dir / "studies" / f, fs::copy_options::overwrite_existing);
    study = (dir / "studies" / "paper.yaml").string();
  }
  ~PaperFixture() { fs::remove_all(dir); }
};

PaperFixture& fixture() {
  static PaperFixture f;
  return f;
}

/// A finished output folder: manifest, case files and one result per case with a task summary.
std::string finishedFolder() {
  static std::string out;
  if (!out.empty()) return out;
  out = (fixture().dir / "out").string();
  const Study st = expandStudy(loadStudy(fixture().study));
  RunOptions o;
  o.out_dir = out;
  o.shard = 1, o.shards = 1;
  fs::create_directories(out + "/results");
  Rng r(1);
  for (const auto& c : st.cases) {
    nlohmann::json task{{"time_finding_s", 60 + 30 * r.normal()}, {"time_sweeping_s", 90 + 20 * r.normal()},
                        {"time_total_s", 160 + 40 * r.normal()}, {"lateral_rmse_px", 200 + 30 * r.normal()},
                        {"ecc_large_mean", 0.2 + 0.05 * r.normal()}, {"ecc_branch_mean", 0.4 + 0.1 * r.normal()},
                        {"ecc_large_sd", 0.1}, {"ecc_branch_sd", 0.2}, {"completed", true},
                        {"proxies", {{"submovements", 40}, {"waiting_time_s", 20.0 + r.normal()}, {"corrections", 12}}}};
    nlohmann::json res{{"id", c.id}, {"label", c.label}, {"status", "ok"}, {"exit_code", 0}, {"error", ""},
                       {"wall_s", 10.0}, {"summary", {{"task", task}}}};
    writeAtomic(out + "/results/" + c.id + ".json", res.dump(1));
  }
  o.quiet = true;
  runStudy(st, o);  // writes the manifest and case files; every case is already finished
  return out;
}

void BM_ExpandPaperStudy(benchmark::State& s) {
  for (auto _ : s) benchmark::DoNotOptimize(expandStudy(loadStudy(fixture().study)).cases.size());
}
BENCHMARK(BM_ExpandPaperStudy)->Unit(benchmark::kMillisecond);

void BM_ResumeFinishedPaperStudy(benchmark::State& s) {
  const std::string out = finishedFolder();
  const Study st = expandStudy(loadStudy(fixture().study));
  RunOptions o;
  o.out_dir = out;
  o.quiet = true;
  for (auto _ : s) benchmark::DoNotOptimize(runStudy(st, o).skipped);
}
BENCHMARK(BM_ResumeFinishedPaperStudy)->Unit(benchmark::kMillisecond);

void BM_StatsPaperStudy(benchmark::State& s) {
  const Collected c = collect(finishedFolder());
  for (auto _ : s) benchmark::DoNotOptimize(computeStats(c).size());
}
BENCHMARK(BM_StatsPaperStudy)->Unit(benchmark::kMillisecond);

void BM_ReportPaperStudyNoPlots(benchmark::State& s) {
  const std::string out = finishedFolder();
  for (auto _ : s) benchmark::DoNotOptimize(writeReport(out, "", true).missing);
}
BENCHMARK(BM_ReportPaperStudyNoPlots)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

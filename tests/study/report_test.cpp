// The report of the paper's study on made-up results (the paper's design, 75 cases, no
// simulation): the Table I layout, the comparisons tables, the side-by-side with the paper's
// published values and its direction marks, statistics that agree with comparePaired on the same
// pairs, missing and failed cases counted, and one HTML page.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "comm/config.hpp"
#include "study/report.hpp"
#include "study/runner.hpp"
#include "study/spec.hpp"
#include "study/stats.hpp"

namespace fs = std::filesystem;
using namespace vhmmt::study;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

struct PaperFolder {
  fs::path dir = fs::temp_directory_path() / ("vhmmt_report_test_" + std::to_string(::getpid()));
  Study st;
  /// time_total_s: VH-MMT 30 s faster than MMT at 500 ms (as in the paper); lateral RMSE:
  /// VH-MMT *worse* at 1000 ms (against the paper); s15's mmt_0 case failed, s14's vhmmt_1000 missing.
  PaperFolder() {
    fs::create_directories(dir / "studies");
    fs::copy_file(VHMMT_SOURCE_DIR "/scenarios/teleop_demo.yaml", dir / "task_paper.yaml");
    for (const char* f : {"paper.yaml", "paper_reference.yaml"})
      fs::copy_file(fs::path(VHMMT_SOURCE_DIR "/scenarios/studies") / f, dir / "studies" / f);
    st = expandStudy(loadStudy((dir / "studies" / "paper.yaml").string()));
    fs::create_directories(dir / "out" / "results");
    writeAtomic((dir / "out" / "study.json").string(), manifest(st).dump());
    for (const auto& c : st.cases) {
      if (c.subject_id == "s14" && c.condition == "vhmmt_1000") continue;
      const bool failed = c.subject_id == "s15" && c.condition == "mmt_0";
      nlohmann::json task{{"time_total_s", total(c)}, {"lateral_rmse_px", rmse(c)}, {"completed", true}, {"time_finding_s", nullptr}};
      nlohmann::json r{{"id", c.id}, {"status", failed ? "failed" : "ok"}, {"error", failed ? "exit code 3: the robot stopped" : ""},
                       {"summary", {{"task", task}}}};
      writeAtomic((dir / "out" / "results" / (c.id + ".json")).string(), r.dump());
    }
  }
  ~PaperFolder() { fs::remove_all(dir); }
  static double total(const Case& c) {
    const double base = 150.0 + 7.0 * c.subject + (c.subject % 3) * 4.0;
    return base + (c.condition.rfind("mmt", 0) == 0 ? 30.0 + (c.subject % 4) : 0.0);
  }
  static double rmse(const Case& c) {
    return 200.0 + c.subject + (c.condition == "vhmmt_1000" ? 20.0 + (c.subject % 5) : 0.0);
  }
};

}  // namespace

TEST(StudyReport, PaperTablesStatisticsAndSideBySide) {
  PaperFolder f;
  const std::string out = (f.dir / "out").string();
  const auto t = writeReport(out, "", true);
  EXPECT_EQ(t.missing, 1);
  EXPECT_EQ(t.failed, 1);

  // statistics = comparePaired on the pairs built here (s14 drops out of "1000 ms")
  const auto stats = nlohmann::json::parse(slurp(f.dir / "out" / "stats.json"));
  std::vector<double> a, b;
  for (int s = 0; s < 15; ++s)
    for (const auto& c : f.st.cases)
      if (c.subject == s && c.condition == "mmt_500") {
        a.push_back(PaperFolder::total(c));
        for (const auto& d : f.st.cases)
          if (d.subject == s && d.condition == "vhmmt_500") b.push_back(PaperFolder::total(d));
      }
  const auto ref = comparePaired(a, b);
  const auto& c500 = stats["comparisons"]["time_total_s"][0];
  EXPECT_EQ(c500["comparison"], "500 ms");
  EXPECT_EQ(c500["n"], 15);
  EXPECT_DOUBLE_EQ(c500["mean_diff"].get<double>(), ref.mean_diff);
  EXPECT_LT(c500["mean_diff"].get<double>(), -29.0);
  EXPECT_DOUBLE_EQ(c500["p_w"].get<double>(), ref.w.p);
  EXPECT_EQ(stats["comparisons"]["lateral_rmse_px"][1]["n"], 14);
  EXPECT_EQ(stats["comparisons"]["time_total_s"][2]["n"], 14);  // s15's mmt_0 failed
  EXPECT_TRUE(stats["comparisons"]["time_finding_s"][0]["mean_diff"].is_null());  // null in every summary
  const auto holm_t = holm({stats["comparisons"]["time_total_s"][0]["p_t"].get<double>(),
                            stats["comparisons"]["time_total_s"][1]["p_t"].get<double>(),
                            stats["comparisons"]["time_total_s"][2]["p_t"].get<double>()});
  EXPECT_DOUBLE_EQ(stats["comparisons"]["time_total_s"][1]["p_t_holm"].get<double>(), holm_t[1]);

  // Table I layout: 5 condition rows, then 2 p-value rows per comparison
  const std::string t1 = slurp(f.dir / "out" / "report" / "table1_completion.csv");
  EXPECT_EQ(std::count(t1.begin(), t1.end(), '\n'), 1 + 5 + 6);
  EXPECT_NE(t1.find("Vessel finding (s),Sweeping (s),Total (s)"), std::string::npos);
  EXPECT_NE(t1.find("p (Wilcoxon, Holm) 1000 ms"), std::string::npos);

  // side-by-side: total time at 500 ms agrees with the paper (VH-MMT faster), lateral RMSE at
  // 1000 ms does not (made worse here)
  const std::string sbs = slurp(f.dir / "out" / "report" / "paper_side_by_side.csv");
  std::istringstream lines(sbs);
  std::string line, total500, rmse1000;
  while (std::getline(lines, line)) {
    if (line.rfind("Total (s),500 ms,", 0) == 0) total500 = line;
    if (line.rfind("Lateral RMSE (px),1000 ms,", 0) == 0) rmse1000 = line;
  }
  EXPECT_NE(total500.find("220 → 163,b < a"), std::string::npos) << total500;
  EXPECT_NE(total500.find(",yes,"), std::string::npos) << total500;
  EXPECT_NE(rmse1000.find(",NO,"), std::string::npos) << rmse1000;
  EXPECT_NE(rmse1000.find(",0.031,"), std::string::npos) << rmse1000;  // the paper's p
  const std::string conds = slurp(f.dir / "out" / "report" / "paper_conditions.csv");
  EXPECT_NE(conds.find("Total (s),mmt_0,189 ± 1.5e+02"), std::string::npos) << conds;

  // one HTML page with every table; results.csv in case order with the failure's error
  const std::string html = slurp(f.dir / "out" / "report.html");
  for (const char* title : {"Table I: completion times", "Table III", "Table IV", "effect direction"})
    EXPECT_NE(html.find(title), std::string::npos) << title;
  const std::string csv = slurp(f.dir / "out" / "results.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 76);
  EXPECT_NE(csv.find(",failed,"), std::string::npos);
  EXPECT_NE(csv.find("the robot stopped"), std::string::npos);
  EXPECT_NE(csv.find(",missing,"), std::string::npos);
}

TEST(StudyReport, Base64) {
  EXPECT_EQ(base64(""), "");
  EXPECT_EQ(base64("f"), "Zg==");
  EXPECT_EQ(base64("fo"), "Zm8=");
  EXPECT_EQ(base64("foo"), "Zm9v");
  EXPECT_EQ(base64("foobar"), "Zm9vYmFy");
}

// #17: a measure no ok case gives as a number is named in a warning (time_finding_s is null in
// every summary here); #21: Markdown cells escape `|` (HTML escapes <, >, &; CSV quotes)
TEST(StudyReport, WarnsAboutUnmeasuredMeasuresAndEscapesPipesInMarkdown) {
  PaperFolder f;
  const fs::path out = f.dir / "out";
  auto man = nlohmann::json::parse(slurp(out / "study.json"));
  for (auto& m : man["measures"])
    if (m["name"] == "time_total_s") m["label"] = "Total | (s)";
  writeAtomic((out / "study.json").string(), man.dump());
  const Collected c = collect(out.string());
  bool finding = false;
  for (const auto& w : c.warnings) {
    finding |= w.find("measure 'time_finding_s' (path 'task.time_finding_s')") != std::string::npos;
    EXPECT_EQ(w.find("'time_total_s'"), std::string::npos) << w;
  }
  EXPECT_TRUE(finding) << "no warning names time_finding_s";
  writeReport(out.string(), "", true);
  const std::string md = slurp(out / "report" / "table1_completion.md");
  EXPECT_NE(md.find("| Total \\| (s) |"), std::string::npos) << md;
  std::istringstream lines(md);
  std::string line;
  std::set<long> cells;  // unescaped pipes per table line
  while (std::getline(lines, line)) {
    if (line.empty() || line[0] != '|') continue;
    long n = 0;
    for (size_t i = 0; i < line.size(); ++i) n += line[i] == '|' && (i == 0 || line[i - 1] != '\\');
    cells.insert(n);
  }
  EXPECT_EQ(cells.size(), 1u) << md;
}

// #3, #18: the report reads study folders only; a missing, truncated or sweep manifest is bad
// input (vhmmt::ConfigError: exit 2) that says which
TEST(StudyReport, RefusesMissingUnreadableAndSweepManifests) {
  PaperFolder f;
  const fs::path out = f.dir / "out";
  auto what = [&](const fs::path& d) -> std::string {
    try {
      collect(d.string());
    } catch (const vhmmt::ConfigError& e) {
      return e.what();
    }
    return "";
  };
  fs::create_directories(f.dir / "empty");
  EXPECT_NE(what(f.dir / "empty").find("no study.json"), std::string::npos);
  const std::string full = slurp(out / "study.json");
  writeAtomic((out / "study.json").string(), full.substr(0, 200));
  EXPECT_NE(what(out).find("study.json: unreadable"), std::string::npos) << what(out);
  auto man = nlohmann::json::parse(full);
  man["kind"] = "tune";
  writeAtomic((out / "study.json").string(), man.dump());
  EXPECT_NE(what(out).find("is the output folder of tune 'paper'"), std::string::npos) << what(out);
}

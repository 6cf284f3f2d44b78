// vhmmt tune on the study machinery: expansion of a teleop sweep (points x seeds, values at their
// dotted keys, stable content-hash ids), strict sweep files, the mean +- Student-t CI against
// SciPy's t.ppf constants, the Pareto front of a hand-made set and the per-point table written
// from hand-made case results.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <unistd.h>

#include "chain/spec.hpp"
#include "comm/config.hpp"
#include "study/runner.hpp"
#include "study/tune.hpp"

using namespace vhmmt;
using namespace vhmmt::study;
namespace fs = std::filesystem;

namespace {

std::string write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
  return p.string();
}

const char* kTeleopBase =
    "name: tb\nseed: 7\noutput: {frames: false, video: false}\n"
    "teleop:\n  mode: vhmmt\n  delay_s: 0.5\n  duration_s: 2.0\n"
    "  operator_waypoints:\n    - {t: 0.0, xyz: [-0.045, 0.010, 0.020], rpy: [0, 0, 1.5708]}\n";

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string sweepFile(const fs::path& d, const std::string& extra) {
  write(d / "base.yaml", kTeleopBase);
  return write(d / "sweep.yaml",
               "name: tt\nbase: base.yaml\n"
               "set: {teleop.duration_s: 1.5}\n"
               "variants:\n"
               "  - {name: vh, set: {teleop: {mode: vhmmt}}}\n"
               "  - {name: mmt, set: {teleop.mode: mmt, safety: {force_limit_n: 30}}}\n"
               "grid:\n"
               "  - {key: teleop.delay_s, values: [0.1, 0.5]}\n"
               "  - {key: teleop.press_depth_m, values: [0.002, 0.004, 0.006]}\n" +
                   extra);
}

std::string expectError(const std::string& sweep_path) {
  try {
    expandTune(loadTune(sweep_path));
  } catch (const ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected a ConfigError from " << sweep_path;
  return "";
}

}  // namespace

TEST(TuneExpansion, TeleopSweepCrossesVariantsGridAndSeedsWithValuesAtTheirKeys) {
  const fs::path d = freshDir("vhmmt_tune_expand");
  const Tune t = expandTune(loadTune(sweepFile(d, "seeds: [1, 2, 3]\n")));
  ASSERT_EQ(t.points.size(), 2u * 2u * 3u);
  ASSERT_EQ(t.study.cases.size(), 2u * 2u * 3u * 3u);
  // point 0: vh, delay 0.1, press 0.002; the first factor changes fastest
  EXPECT_EQ(t.points[0].label, "vh__delay_s_0.1__press_depth_m_0.002");
  EXPECT_EQ(t.points[1].label, "vh__delay_s_0.5__press_depth_m_0.002");
  EXPECT_EQ(t.points[6].variant, "mmt");
  std::set<std::string> ids;
  for (size_t i = 0; i < t.study.cases.size(); ++i) {
    const Case& c = t.study.cases[i];
    ids.insert(c.id);
    EXPECT_EQ(t.case_point[i], static_cast<int>(i / 3));
    EXPECT_EQ(t.case_seed[i], static_cast<int64_t>(i % 3 + 1));
    const YAML::Node sc = YAML::Load(c.yaml);
    const TunePoint& p = t.points[t.case_point[i]];
    EXPECT_DOUBLE_EQ(getDotted(sc, "teleop.delay_s").as<double>(), p.params[0].second.get<double>());
    EXPECT_DOUBLE_EQ(getDotted(sc, "teleop.press_depth_m").as<double>(), p.params[1].second.get<double>());
    EXPECT_EQ(sc["seed"].as<int64_t>(), t.case_seed[i]);
    EXPECT_DOUBLE_EQ(getDotted(sc, "teleop.duration_s").as<double>(), 1.5);  // the sweep's `set`
    EXPECT_EQ(getDotted(sc, "teleop.mode").as<std::string>(), p.variant == "vh" ? "vhmmt" : "mmt");
    EXPECT_EQ(getDotted(sc, "safety.force_limit_n").IsDefined(), p.variant == "mmt");
    // the id is the hash of the resolved scenario without its name, recomputed here from the file
    YAML::Node no_name = YAML::Clone(sc);
    no_name.remove("name");
    EXPECT_EQ(c.id, hex16(fnv1a64(canonicalText(no_name))));
  }
  EXPECT_EQ(ids.size(), t.study.cases.size());
}

TEST(TuneExpansion, IdsAreStableAndIndependentOfTheSweepName) {
  const fs::path d = freshDir("vhmmt_tune_ids");
  const Tune a = expandTune(loadTune(sweepFile(d, "repetitions: 2\n")));
  const Tune b = expandTune(loadTune(sweepFile(d, "repetitions: 2\n")));
  std::string text = sweepFile(d, "seeds: [1, 2]\n");
  std::ifstream f(text);
  std::stringstream ss;
  ss << f.rdbuf();
  std::string renamed = ss.str();
  renamed.replace(renamed.find("name: tt"), 8, "name: other");
  const Tune c = expandTune(loadTune(write(d / "renamed.yaml", renamed)));
  ASSERT_EQ(a.study.cases.size(), 24u);
  ASSERT_EQ(c.study.cases.size(), a.study.cases.size());
  for (size_t i = 0; i < a.study.cases.size(); ++i) {
    EXPECT_EQ(a.study.cases[i].id, b.study.cases[i].id);
    EXPECT_EQ(a.study.cases[i].id, c.study.cases[i].id);  // repetitions: 2 == seeds [1, 2]
  }
  EXPECT_EQ(a.study.digest, c.study.digest);
}

TEST(TuneExpansion, CasesAreValidTeleopScenarios) {
  const fs::path d = freshDir("vhmmt_tune_valid");
  const Tune t = expandTune(loadTune(sweepFile(d, "seeds: [4]\n")));
  const std::string p = write(d / "case.yaml", t.study.cases.back().yaml);
  const chain::Scenario s = chain::loadScenario(p);
  EXPECT_TRUE(s.teleop.enabled);
  EXPECT_EQ(s.teleop.mode, "mmt");
  EXPECT_DOUBLE_EQ(s.teleop.link.delay_e2f_s, 0.5);
  EXPECT_DOUBLE_EQ(s.teleop.expert.press_depth_m, 0.006);
  EXPECT_EQ(s.seed, 4u);
  EXPECT_DOUBLE_EQ(s.safety.force_limit_n, 30.0);
}

TEST(TuneExpansion, WithoutSeedsEachPointRunsOnceWithTheBaseSeed) {
  const fs::path d = freshDir("vhmmt_tune_noseed");
  const Tune t = expandTune(loadTune(sweepFile(d, "")));
  ASSERT_EQ(t.study.cases.size(), t.points.size());
  EXPECT_EQ(t.case_seed[0], 7);
  EXPECT_EQ(t.study.cases[0].label, t.points[0].label);
  // teleop base: the teleop default metrics, Pareto of tracking against peak force
  EXPECT_EQ(t.spec.metrics[0].name, "command_tracking_rms_m");
  EXPECT_EQ(t.spec.pareto_x, "command_tracking_rms_m");
  EXPECT_EQ(t.spec.pareto_y, "max_contact_force_n");
  EXPECT_EQ(t.spec.heat_x, "teleop.delay_s");
  EXPECT_EQ(t.spec.heat_y, "teleop.press_depth_m");
}

TEST(TuneExpansion, VariantsOnlySweepHasOnePointPerVariantAndAManifest) {
  const fs::path d = freshDir("vhmmt_tune_variants");
  write(d / "base.yaml", kTeleopBase);
  const std::string sweep = write(d / "sweep.yaml",
                                  "base: base.yaml\nvariants:\n  - {name: a, set: {teleop.delay_s: 0.2}}\n"
                                  "  - {name: b, set: {teleop: {delay_s: 0.3}}}\n");
  const Tune t = expandTune(loadTune(sweep));
  ASSERT_EQ(t.points.size(), 2u);
  EXPECT_EQ(t.points[1].label, "b");
  EXPECT_TRUE(t.spec.heat_x.empty());
  EXPECT_DOUBLE_EQ(getDotted(YAML::Load(t.study.cases[1].yaml), "teleop.delay_s").as<double>(), 0.3);
  const auto m = manifest(t.study);  // what the runner writes as study.json
  EXPECT_EQ(m["cases"].size(), 2u);
  EXPECT_EQ(m["conditions"][1], "b");
}

TEST(TuneSpecErrors, BadSweepFilesNameFileKeyAndValue) {
  const fs::path d = freshDir("vhmmt_tune_errors");
  auto has = [](const std::string& msg, const std::string& part) {
    EXPECT_NE(msg.find(part), std::string::npos) << "'" << part << "' not in: " << msg;
  };
  std::string m = expectError(sweepFile(d, "seeds: [1, 2]\nrepetitions: 3\n"));
  has(m, "sweep.yaml"), has(m, "repetitions");
  m = expectError(sweepFile(d, "seeds: [1, x]\n"));
  has(m, "seeds"), has(m, "'x'");
  m = expectError(sweepFile(d, "pareto: {x: command_tracking_rms_m, y: peak_forse}\n"));
  has(m, "pareto.y"), has(m, "peak_forse");
  m = expectError(sweepFile(d, "heatmap: {x: teleop.delay}\n"));
  has(m, "heatmap.x"), has(m, "teleop.delay");
  m = expectError(sweepFile(d, "seeds: [1]\nrepetitons: 2\n"));
  has(m, "repetitons");
  m = expectError(sweepFile(d, "  - {key: seed, values: [1, 2]}\n"));
  has(m, "grid[2].key"), has(m, "seed");
  m = expectError(write(d / "nobase.yaml", "grid: []\n"));
  has(m, "nobase.yaml"), has(m, "base");
}

// /usr/bin/python3 -c "import scipy.stats as s; print(repr(s.t.ppf(0.975, df)))" for df 1, 2, 4 and
// t.ppf(0.95, 4). SciPy's t.ppf (cdflib) is accurate to ~1e-9 relative (tests/study/scipy_ref.py), so
// the interval half-widths below are compared to 1e-8 relative.
constexpr double kT975[] = {0, 12.706204736432095, 4.302652729911275, 0, 2.7764451051977987};
constexpr double kT95df4 = 2.13184678133629;

TEST(TuneStats, MeanAndStudentTIntervalMatchAHandComputation) {
  const MeanCi a = meanCi({1.0, 2.0, 3.0, 4.0, 5.0});
  EXPECT_EQ(a.n, 5);
  EXPECT_DOUBLE_EQ(a.mean, 3.0);
  EXPECT_NEAR(a.sd, std::sqrt(2.5), 1e-15);  // sum of squares 10 / 4
  const double h = kT975[4] * std::sqrt(2.5) / std::sqrt(5.0);
  EXPECT_NEAR(a.lo, 3.0 - h, 1e-8 * h);
  EXPECT_NEAR(a.hi, 3.0 + h, 1e-8 * h);
  const MeanCi b = meanCi({1.0, 2.0, 3.0, 4.0, 5.0}, 0.90);
  const double hb = kT95df4 * std::sqrt(2.5) / std::sqrt(5.0);
  EXPECT_NEAR(b.hi - b.mean, hb, 1e-8 * hb);
  // two values (df 1) with a NaN (a missing metric) dropped
  const MeanCi c = meanCi({0.010, std::nan(""), 0.014});
  EXPECT_EQ(c.n, 2);
  EXPECT_NEAR(c.mean, 0.012, 1e-15);
  const double hc = kT975[1] * (0.004 / std::sqrt(2.0)) / std::sqrt(2.0);  // sd of {0.010, 0.014}
  EXPECT_NEAR(c.hi - c.mean, hc, 1e-8 * hc);
  const MeanCi d = meanCi({0.5, 0.5, 0.5});
  EXPECT_DOUBLE_EQ(d.lo, 0.5);
  EXPECT_DOUBLE_EQ(d.hi, 0.5);
  const MeanCi e = meanCi({2.0});
  EXPECT_EQ(e.n, 1);
  EXPECT_DOUBLE_EQ(e.mean, 2.0);
  EXPECT_TRUE(std::isnan(e.sd) && std::isnan(e.lo) && std::isnan(e.hi));
  EXPECT_TRUE(std::isnan(meanCi({}).mean));
}

TEST(TunePareto, NonDominatedPointsOfAHandMadeSet) {
  const double nan = std::nan("");
  // (1,5) (2,3) (3,4) (4,1) (2,3) again (5,5) (nan,0) (3,1)
  const std::vector<std::pair<double, double>> pts{{1, 5}, {2, 3}, {3, 4}, {4, 1}, {2, 3}, {5, 5}, {nan, 0}, {3, 1}};
  const auto f = paretoFront(pts);
  const std::vector<bool> want{true, true, false, false, true, false, false, true};  // (4,1) loses to (3,1)
  EXPECT_EQ(f, want);
  // maximise y: (1,5) dominates (5,5)? no: x worse. (5,5) is beaten by (1,5) in x, ties in y
  const auto g = paretoFront(pts, true, false);
  const std::vector<bool> want_g{true, false, false, false, false, false, false, false};
  EXPECT_EQ(g, want_g);
}

namespace {
void fakeResult(const fs::path& out, const Case& c, const std::string& status, int code, const std::string& summary) {
  write(out / "results" / (c.id + ".json"),
        "{\"id\": \"" + c.id + "\", \"status\": \"" + status + "\", \"exit_code\": " + std::to_string(code) +
            ", \"error\": \"\", \"summary\": " + summary + "}\n");
}
}  // namespace

TEST(TuneTable, AggregatesCaseResultsPerPointWithCountsCiAndPareto) {
  const fs::path d = freshDir("vhmmt_tune_table");
  write(d / "base.yaml", kTeleopBase);
  const std::string sweep = write(d / "sweep.yaml",
                                  "base: base.yaml\ngrid:\n  - {key: teleop.delay_s, values: [0.1, 0.5]}\n"
                                  "seeds: [1, 2, 3]\n"
                                  "metrics:\n  - {name: rms, path: command_tracking_rms_m}\n"
                                  "  - {name: force, path: max_contact_force_n}\n");
  const Tune t = expandTune(loadTune(sweep));
  ASSERT_EQ(t.study.cases.size(), 6u);
  const fs::path out = d / "out";
  const auto& c = t.study.cases;
  fakeResult(out, c[0], "ok", 0, "{\"command_tracking_rms_m\": 0.010, \"max_contact_force_n\": 4.0, \"name\": \"tt_x\"}");
  fakeResult(out, c[1], "ok", 0, "{\"command_tracking_rms_m\": 0.012, \"max_contact_force_n\": 5.0}");
  fakeResult(out, c[2], "failed", 3, "{\"command_tracking_rms_m\": 0.020, \"max_contact_force_n\": 9.0}");  // reflex
  fakeResult(out, c[3], "ok", 0, "{\"command_tracking_rms_m\": 0.030, \"max_contact_force_n\": 2.0}");
  fakeResult(out, c[4], "failed", 2, "null");  // bad input: not data
  // c[5]: missing
  const auto j = aggregateTune(t, out.string());
  const auto& p0 = j["points"][0];
  const auto& p1 = j["points"][1];
  EXPECT_EQ(p0["ok"], 2);
  EXPECT_EQ(p0["reflex"], 1);
  EXPECT_EQ(p1["ok"], 1);
  EXPECT_EQ(p1["failed"], 1);
  EXPECT_EQ(p1["missing"], 1);
  const MeanCi want = meanCi({0.010, 0.012, 0.020});
  EXPECT_EQ(p0["metrics"]["rms"]["n"], 3);
  EXPECT_NEAR(p0["metrics"]["rms"]["mean"].get<double>(), 0.014, 1e-15);
  const double sd = std::sqrt((0.004 * 0.004 + 0.002 * 0.002 + 0.006 * 0.006) / 2.0);
  const double h0 = kT975[2] * sd / std::sqrt(3.0);
  EXPECT_NEAR(p0["metrics"]["rms"]["ci_hi"].get<double>(), 0.014 + h0, 1e-8 * h0);
  EXPECT_NEAR(p0["metrics"]["rms"]["ci_lo"].get<double>(), want.lo, 1e-15);
  EXPECT_NEAR(p0["metrics"]["force"]["mean"].get<double>(), 6.0, 1e-12);
  EXPECT_EQ(p1["metrics"]["rms"]["n"], 1);
  EXPECT_TRUE(p1["metrics"]["rms"]["ci_lo"].is_null());
  // p0 (0.014, 6) and p1 (0.030, 2): neither dominates
  EXPECT_TRUE(p0["pareto"].get<bool>());
  EXPECT_TRUE(p1["pareto"].get<bool>());
  // files: table.csv with a header and 2 rows, results.csv with 6 cases
  std::ifstream tc(out / "table.csv"), rc(out / "results.csv");
  std::string header, line;
  std::getline(tc, header);
  EXPECT_NE(header.find("rms_mean,rms_ci_lo,rms_ci_hi,rms_sd,rms_n"), std::string::npos) << header;
  int rows = 0;
  while (std::getline(tc, line)) ++rows;
  EXPECT_EQ(rows, 2);
  rows = 0;
  while (std::getline(rc, line)) rows += line.find(",missing,") != std::string::npos;
  EXPECT_EQ(rows, 1);
  // results.json: one row per case, keyed by `case` (tools/figures.py), with the summary's numbers
  std::ifstream rj(out / "results.json");
  const auto rows_j = nlohmann::json::parse(rj);
  ASSERT_EQ(rows_j.size(), 6u);
  EXPECT_EQ(rows_j[0]["case"], c[0].label);
  EXPECT_FALSE(rows_j[0].contains("name"));
  EXPECT_DOUBLE_EQ(rows_j[0]["command_tracking_rms_m"].get<double>(), 0.010);
  EXPECT_EQ(rows_j[2]["status"], "reflex");
  EXPECT_EQ(rows_j[5]["status"], "missing");
  EXPECT_FALSE(fs::exists((out / "table.json").string() + ".tmp." + std::to_string(::getpid())));
}

// #15, #20: values 1, 1.0 and 1e0 of a grid factor are one point; an unknown key names the
// tuning README
TEST(TuneSpecErrors, NumericallyEqualGridValuesAndUnknownKeysPointToTheTuningReadme) {
  const fs::path d = freshDir("vhmmt_tune_numeq");
  std::string m = expectError(sweepFile(d, "  - {key: teleop.force_scale, values: [1, 1.0, 1e0]}\n"));
  EXPECT_NE(m.find("resolve to the same scenario"), std::string::npos) << m;
  m = expectError(sweepFile(d, "gird: []\n"));
  EXPECT_NE(m.find("key 'gird': unknown key"), std::string::npos) << m;
  EXPECT_NE(m.find("scenarios/tuning/README.md"), std::string::npos) << m;
}

// #17: a metric no case gives as a number is named in a warning (stderr and table.json)
TEST(TuneTable, AMetricThatIsNoNumberInAnyCaseIsWarnedAbout) {
  const fs::path d = freshDir("vhmmt_tune_unmeasured");
  write(d / "base.yaml", kTeleopBase);
  const std::string sweep = write(d / "sweep.yaml",
                                  "base: base.yaml\ngrid:\n  - {key: teleop.delay_s, values: [0.1, 0.5]}\n"
                                  "metrics:\n  - {name: rms, path: command_tracking_rms_m}\n  - {name: nosuch}\n"
                                  "  - {name: obj, path: safety}\n");
  const Tune t = expandTune(loadTune(sweep));
  const fs::path out = d / "out";
  for (const auto& c : t.study.cases) fakeResult(out, c, "ok", 0, "{\"command_tracking_rms_m\": 0.01, \"safety\": {\"a\": 1}}");
  const auto j = aggregateTune(t, out.string());
  ASSERT_EQ(j["warnings"].size(), 2u) << j["warnings"];
  EXPECT_NE(j["warnings"][0].get<std::string>().find("measure 'nosuch' (path 'nosuch') is not a number in any case's summary.json (absent"), std::string::npos) << j["warnings"];
  EXPECT_NE(j["warnings"][1].get<std::string>().find("(an object in the first)"), std::string::npos) << j["warnings"];
}

// Study files: strict reading (errors name file, key and value), case expansion with
// deterministic content-hash ids, Williams Latin squares, seeded shuffles, subject draws.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "comm/config.hpp"
#include "study/spec.hpp"

using namespace vhmmt::study;
namespace fs = std::filesystem;

namespace {

const std::string kBase = "name: b\nduration_s: 1.0\nseed: 1\ncontroller:\n  type: algorithm1\n  otg_limit_scale: 0.5\n";
const std::string kStudy =
    "name: t\nbase: base.yaml\nseed: 3\nset: {output.video: false}\nsubjects:\n  count: 4\n  into: robot\n  seed_key: operator.subject_seed\n"
    "  params:\n    - {key: friction_scale, dist: uniform, min: 0.8, max: 1.2}\n"
    "    - {key: extra, dist: normal, mean: 1.0, sd: 5.0, min: 0.0, max: 2.0}\n"
    "conditions:\n  - {name: a, set: {controller.otg_limit_scale: 0.3}}\n  - {name: b, set: {controller.otg_limit_scale: 0.8}}\n"
    "  - {name: c, set: {teleop.delay_s: 1.0}}\n"
    "measures:\n  - {name: m, path: tracking_rms_m}\ncomparisons:\n  - {name: ab, a: a, b: b}\n";

struct TempDir {
  fs::path p = fs::temp_directory_path() / ("vhmmt_spec_" + std::to_string(::getpid()) + "_" + std::to_string(counter()++));
  TempDir() { fs::create_directories(p); }
  ~TempDir() { fs::remove_all(p); }
  static int& counter() {
    static int c = 0;
    return c;
  }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(p / name) << text;
    return (p / name).string();
  }
};

Study expand(const std::string& study, const std::string& base = kBase) {
  TempDir d;
  d.write("base.yaml", base);
  return expandStudy(loadStudy(d.write("s.yaml", study)));
}

std::string errorOf(const std::string& study) {
  try {
    expand(study);
  } catch (const vhmmt::ConfigError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(StudySpec, ExpandsSubjectsTimesConditionsWithStableIds) {
  const auto a = expand(kStudy), b = expand(kStudy);
  ASSERT_EQ(a.cases.size(), 12u);
  std::set<std::string> ids;
  for (size_t i = 0; i < a.cases.size(); ++i) {
    EXPECT_EQ(a.cases[i].id, b.cases[i].id);
    EXPECT_EQ(a.cases[i].yaml, b.cases[i].yaml);
    ids.insert(a.cases[i].id);
  }
  EXPECT_EQ(ids.size(), 12u);
  EXPECT_EQ(a.digest, b.digest);
}

TEST(StudySpec, IdIsAHashOfTheResolvedScenarioNotOfItsKeyOrder) {
  const std::string reordered = "controller:\n  otg_limit_scale: 0.5\n  type: algorithm1\nseed: 1\nduration_s: 1.0\nname: b\n";
  const auto a = expand(kStudy), b = expand(kStudy, reordered);
  for (size_t i = 0; i < a.cases.size(); ++i) EXPECT_EQ(a.cases[i].id, b.cases[i].id);
  // a changed factor value changes exactly that condition's ids
  std::string changed = kStudy;
  changed.replace(changed.find("0.8}}"), 3, "0.9");
  const auto c = expand(changed);
  for (size_t i = 0; i < a.cases.size(); ++i) EXPECT_EQ(a.cases[i].id == c.cases[i].id, a.cases[i].condition != "b") << i;
}

TEST(StudySpec, WritesFactorsSubjectParametersAndPairedSeeds) {
  const auto st = expand(kStudy);
  std::map<std::string, std::set<std::string>> seeds_by_subject;
  for (const auto& c : st.cases) {
    const YAML::Node y = YAML::Load(c.yaml);
    const double f = y["robot"]["friction_scale"].as<double>(), e = y["robot"]["extra"].as<double>();
    EXPECT_GE(f, 0.8);
    EXPECT_LT(f, 1.2);
    EXPECT_GE(e, 0.0);
    EXPECT_LE(e, 2.0);
    EXPECT_TRUE(y["operator"]["subject_seed"].IsDefined());
    if (c.condition == "a") {
      EXPECT_DOUBLE_EQ(y["controller"]["otg_limit_scale"].as<double>(), 0.3);
    }
    if (c.condition == "c") {
      EXPECT_DOUBLE_EQ(y["teleop"]["delay_s"].as<double>(), 1.0);
    }
    EXPECT_EQ(y["controller"]["type"].as<std::string>(), "algorithm1");  // base kept
    EXPECT_FALSE(y["output"]["video"].as<bool>());                        // study-wide `set`
    seeds_by_subject[c.subject_id].insert(y["seed"].as<std::string>() + "/" + y["robot"]["friction_scale"].as<std::string>());
  }
  std::set<std::string> all;
  for (const auto& [s, set] : seeds_by_subject) {
    EXPECT_EQ(set.size(), 1u) << s << ": paired seeds and one draw per subject";
    all.insert(*set.begin());
  }
  EXPECT_EQ(all.size(), 4u);
}

TEST(StudySpec, WilliamsSquareBalancesPositionsAndCarryOver) {
  for (int n : {4, 5}) {
    const int rows = n % 2 ? 2 * n : n;
    std::map<std::pair<int, int>, int> pos, pairs;
    for (int s = 0; s < rows; ++s) {
      const auto o = conditionOrder("latin_square", n, s, 1);
      ASSERT_EQ(std::set<int>(o.begin(), o.end()).size(), static_cast<size_t>(n));
      for (int j = 0; j < n; ++j) ++pos[{o[j], j}];
      for (int j = 0; j + 1 < n; ++j) ++pairs[{o[j], o[j + 1]}];
    }
    for (const auto& [k, v] : pos) EXPECT_EQ(v, rows / n) << "n " << n;
    EXPECT_EQ(pairs.size(), static_cast<size_t>(n * (n - 1)));
    for (const auto& [k, v] : pairs) EXPECT_EQ(v, rows / n) << "n " << n;
  }
}

TEST(StudySpec, ShuffleIsASeededPermutation) {
  const auto a = conditionOrder("shuffle", 7, 2, 11), b = conditionOrder("shuffle", 7, 2, 11);
  EXPECT_EQ(a, b);
  EXPECT_EQ(std::set<int>(a.begin(), a.end()).size(), 7u);
  bool differs = false;
  for (int s = 0; s < 5; ++s) differs |= conditionOrder("shuffle", 7, s, 11) != a;
  EXPECT_TRUE(differs);
}

TEST(StudySpec, SubjectsFromAFile) {
  TempDir d;
  d.write("base.yaml", kBase);
  d.write("subjects.yaml", "subjects:\n  - {id: alice, seed: 5, params: {friction_scale: 0.9}}\n  - {id: bob, params: {friction_scale: 1.1}}\n");
  std::string s = kStudy;
  s.replace(s.find("  count: 4\n"), 11, "  file: subjects.yaml\n");
  s.erase(s.find("  params:"), s.find("conditions:") - s.find("  params:"));
  const auto st = expandStudy(loadStudy(d.write("s.yaml", s)));
  ASSERT_EQ(st.cases.size(), 6u);
  EXPECT_EQ(st.cases[0].subject_id, "alice");
  EXPECT_EQ(YAML::Load(st.cases[0].yaml)["operator"]["subject_seed"].as<int>(), 5);
  EXPECT_DOUBLE_EQ(YAML::Load(st.cases[5].yaml)["robot"]["friction_scale"].as<double>(), 1.1);
}

TEST(StudySpec, ErrorsNameFileKeyAndValue) {
  auto bad = [](std::string from, std::string to) {
    std::string s = kStudy;
    s.replace(s.find(from), from.size(), to);
    return errorOf(s);
  };
  std::string e = bad("{name: ab, a: a, b: b}", "{name: ab, a: a, b: zz}");
  EXPECT_NE(e.find("s.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("comparisons"), std::string::npos) << e;
  EXPECT_NE(e.find("zz"), std::string::npos) << e;
  e = bad("dist: uniform", "dist: gamma");
  EXPECT_NE(e.find("subjects.params"), std::string::npos) << e;
  EXPECT_NE(e.find("gamma"), std::string::npos) << e;
  e = bad("seed: 3", "sede: 3");
  EXPECT_NE(e.find("sede"), std::string::npos) << e;
  e = bad("base: base.yaml", "base: nowhere.yaml");
  EXPECT_NE(e.find("base"), std::string::npos) << e;
  EXPECT_NE(e.find("nowhere.yaml"), std::string::npos) << e;
  e = bad("controller.otg_limit_scale: 0.3", "controller..x: 0.3");
  EXPECT_NE(e.find("controller..x"), std::string::npos) << e;
  e = bad("{name: b,", "{name: a,");
  EXPECT_NE(e.find("listed twice"), std::string::npos) << e;
  e = bad("count: 4", "count: 0");
  EXPECT_NE(e.find("subjects.count"), std::string::npos) << e;
}

TEST(StudySpec, IdenticalCasesAreAnError) {
  std::string s = kStudy;
  s.replace(s.find("{teleop.delay_s: 1.0}"), 21, "{controller.otg_limit_scale: 0.3}");
  EXPECT_NE(errorOf(s).find("resolve to the same scenario"), std::string::npos);
}

TEST(StudySpec, ShippedStudyFilesLoad) {
  // scenarios/studies/*.yaml name ../task_paper.yaml (the simulated sonographer's task); a
  // stand-in base next to copies of the files checks everything else, the paper reference included
  TempDir d;
  fs::create_directories(d.p / "studies");
  fs::copy_file(VHMMT_SOURCE_DIR "/scenarios/teleop_demo.yaml", d.p / "task_paper.yaml");
  for (const auto& e : fs::directory_iterator(VHMMT_SOURCE_DIR "/scenarios/studies"))
    if (e.path().extension() == ".yaml") fs::copy_file(e.path(), d.p / "studies" / e.path().filename());
  const std::map<std::string, size_t> cases{{"paper", 75}, {"delay_curve", 112}, {"calibration_error", 56}, {"tissue_stiffness", 64}};
  for (const auto& [name, n] : cases) {
    SCOPED_TRACE(name);
    const auto st = expandStudy(loadStudy((d.p / "studies" / (name + ".yaml")).string()));
    EXPECT_EQ(st.cases.size(), n);
    const YAML::Node y = YAML::Load(st.cases[0].yaml);
    EXPECT_EQ(y["operator"]["type"].as<std::string>(), "sonographer");
    EXPECT_TRUE(y["operator"]["subject_seed"].IsDefined());
    EXPECT_TRUE(y["teleop"]["mode"].IsDefined());
  }
  const auto paper = loadStudy((d.p / "studies" / "paper.yaml").string());
  EXPECT_EQ(paper.paper["conditions"].size(), 27u);
  EXPECT_EQ(paper.paper["comparisons"].size(), 12u);
  EXPECT_EQ(paper.comparisons.size(), 3u);
}

// a study without a `tables:` key still reports numbers: every measure by condition, and by
// comparison when it compares conditions; `tables: []` asks for none
TEST(StudySpec, WithoutTablesEveryMeasureIsTabulated) {
  const auto t = expand(kStudy).spec.tables;
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].layout, "conditions");
  EXPECT_EQ(t[0].measures, std::vector<std::string>{"m"});
  EXPECT_EQ(t[1].layout, "comparisons");
  EXPECT_EQ(t[1].measures, std::vector<std::string>{"m"});
  const std::string no_comparisons = kStudy.substr(0, kStudy.find("comparisons:"));
  EXPECT_EQ(expand(no_comparisons).spec.tables.size(), 1u);
  EXPECT_TRUE(expand(kStudy + "tables: []\n").spec.tables.empty());
}

// the subject seed goes to operator.subject_seed by default only in teleoperation cases: a
// lockstep scenario has no operator section, and a study of one failed with "key 'operator':
// unknown key" unless it set subjects.seed_key: ""
TEST(StudySpec, TheDefaultSubjectSeedKeyAppliesToTeleoperationCasesOnly) {
  const std::string study =
      "name: t\nbase: base.yaml\nseed: 3\nconditions:\n  - {name: a, set: {controller.otg_limit_scale: 0.3}}\n"
      "measures:\n  - {name: m, path: tracking_rms_m}\n";
  const YAML::Node lockstep = YAML::Load(expand(study).cases.at(0).yaml);
  EXPECT_FALSE(lockstep["operator"].IsDefined());
  const YAML::Node teleop = YAML::Load(expand(study, kBase + "teleop: {mode: mmt}\n").cases.at(0).yaml);
  EXPECT_TRUE(teleop["operator"]["subject_seed"].IsDefined());
  const std::string given = study + "subjects: {seed_key: robot.subject}\n";
  EXPECT_TRUE(YAML::Load(expand(given).cases.at(0).yaml)["robot"]["subject"].IsDefined());
}

// #14: a table or comparison name listed twice is an error naming the file, key and line, like a
// condition; a comparisons-layout table needs comparisons
TEST(StudySpec, DuplicateTableAndComparisonNamesAndAnEmptyComparisonsTableAreErrors) {
  const std::string tables = "tables:\n  - {name: t, layout: conditions, measures: [m]}\n  - {name: t, layout: comparisons, measures: [m]}\n";
  std::string e = errorOf(kStudy + tables);
  EXPECT_NE(e.find("s.yaml: key 'tables[1].name'"), std::string::npos) << e;
  EXPECT_NE(e.find("table 't' is listed twice"), std::string::npos) << e;
  EXPECT_NE(e.find("(line 22)"), std::string::npos) << e;
  e = errorOf(kStudy + "  - {name: ab, a: a, b: c}\n");
  EXPECT_NE(e.find("key 'comparisons[1].name'"), std::string::npos) << e;
  EXPECT_NE(e.find("comparison 'ab' is listed twice"), std::string::npos) << e;
  std::string none = kStudy.substr(0, kStudy.find("comparisons:"));
  e = errorOf(none + "tables:\n  - {name: c, layout: comparisons, measures: [m]}\n");
  EXPECT_NE(e.find("key 'tables[0].layout'"), std::string::npos) << e;
  EXPECT_NE(e.find("this study has none"), std::string::npos) << e;
  EXPECT_EQ(errorOf(kStudy + "tables:\n  - {name: ab, layout: comparisons, measures: [m]}\n"), "");  // names per kind
}

// #15: 1, 1.0 and 1e0 are one value: two conditions that differ only in how it is written are
// the same scenario (the ids keep the written text: existing output folders resume)
TEST(StudySpec, NumericallyEqualFactorValuesAreTheSameScenario) {
  std::string s = kStudy;
  s.replace(s.find("{teleop.delay_s: 1.0}"), 21, "{controller.otg_limit_scale: 3e-1}");
  EXPECT_NE(errorOf(s).find("resolve to the same scenario"), std::string::npos) << errorOf(s);
  EXPECT_EQ(canonicalText(YAML::Load("{a: [1, 1.0]}"), true), canonicalText(YAML::Load("{a: [1e0, 1.00]}"), true));
  EXPECT_NE(canonicalText(YAML::Load("{a: 1}")), canonicalText(YAML::Load("{a: 1.0}")));
  EXPECT_NE(canonicalText(YAML::Load("{a: 1}"), true), canonicalText(YAML::Load("{a: 1.5}"), true));
}

// #17, #20: an empty measure path is an error; an unknown key names the studies README
TEST(StudySpec, EmptyMeasurePathIsAnErrorAndUnknownKeysPointToTheStudiesReadme) {
  std::string s = kStudy;
  s.replace(s.find("path: tracking_rms_m"), 20, "path: ''");
  std::string e = errorOf(s);
  EXPECT_NE(e.find("key 'measures[0].path'"), std::string::npos) << e;
  e = errorOf(kStudy + "plto: {x: seed}\n");
  EXPECT_NE(e.find("key 'plto': unknown key"), std::string::npos) << e;
  EXPECT_NE(e.find("scenarios/studies/README.md"), std::string::npos) << e;
  EXPECT_EQ(e.find("scenarios/README.md"), std::string::npos) << e;
}

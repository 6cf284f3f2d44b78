// Regression goldens: dotted-path lookup, the tolerance rule, strict reading of golden.json.
#include "regress/golden.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "comm/config.hpp"

namespace vhmmt::regress {
namespace {
namespace fs = std::filesystem;

TEST(Golden, LookupFollowsObjectsAndArrayIndices) {
  const auto j = nlohmann::json::parse(R"({"a": {"b": [1.5, 2.5, {"c": 7}]}, "f": true, "s": "x"})");
  EXPECT_EQ(lookup(j, "a.b.1"), 2.5);
  EXPECT_EQ(lookup(j, "a.b.2.c"), 7.0);
  EXPECT_EQ(lookup(j, "f"), 1.0);
  EXPECT_FALSE(lookup(j, "s"));
  EXPECT_FALSE(lookup(j, "a.b.3"));
  EXPECT_FALSE(lookup(j, "a.x"));
}

class GoldenFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("vhmmt_golden_" + std::to_string(::getpid())) / "case1";
    fs::create_directories(dir_);
    std::ofstream(dir_ / "scenario.yaml") << "name: x\n";
  }
  void TearDown() override { fs::remove_all(dir_.parent_path()); }
  void write(const std::string& g) { std::ofstream(dir_ / "golden.json") << g; }
  fs::path dir_;
};

TEST_F(GoldenFile, ToleranceIsAbsolutePlusRelativeAndBoundaryPasses) {
  write(R"({"metrics": [{"name": "f", "path": "v", "golden": 10.0, "rel_tol": 0.01, "abs_tol": 0.05}]})");
  const auto c = loadCase(dir_.string());
  EXPECT_DOUBLE_EQ(c.metrics[0].tolerance(), 0.15);
  EXPECT_TRUE(compare(c, {{"v", 10.149}})[0].pass);
  EXPECT_TRUE(compare(c, {{"v", 9.86}})[0].pass);
  EXPECT_FALSE(compare(c, {{"v", 10.16}})[0].pass);
  EXPECT_FALSE(compare(c, {{"w", 10.0}})[0].pass);  // metric missing from the summary
}

TEST_F(GoldenFile, UpdateWritesNowAndReportsChanges) {
  write(R"({"probe": "link_delay", "metrics": [{"name": "a", "golden": 1.0, "rel_tol": 0.1}, {"name": "b", "abs_tol": 1}]})");
  const auto c = loadCase(dir_.string());
  EXPECT_EQ(c.probe, "link_delay");
  EXPECT_FALSE(compare(c, {{"a", 1.0}, {"b", 3.0}})[1].pass);  // no golden yet
  const auto changed = updateGolden(c, compare(c, {{"a", 1.0}, {"b", 3.0}}));
  ASSERT_EQ(changed.size(), 1u);
  EXPECT_EQ(changed[0], "case1/b: (none) -> 3");
  const auto c2 = loadCase(dir_.string());
  EXPECT_EQ(c2.metrics[1].golden, 3.0);
  EXPECT_EQ(c2.probe, "link_delay");  // the rest of the file survives
  for (const auto& r : compare(c2, {{"a", 1.0}, {"b", 3.0}})) EXPECT_TRUE(r.pass);
}

TEST_F(GoldenFile, BadFilesNameTheKey) {
  auto expectError = [&](const std::string& g, const std::string& needle) {
    write(g);
    try {
      loadCase(dir_.string());
      ADD_FAILURE() << "no error for " << g;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expectError(R"({"metrics": []})", "key 'metrics'");
  expectError(R"({"metrics": [{"name": "a"}]})", "needs rel_tol or abs_tol");
  expectError(R"({"metrics": [{"name": "a", "rel_tol": -1}]})", "metrics[0].rel_tol");
  expectError(R"({"metrics": [{"name": "a", "rel_tol": 1, "gold": 2}]})", "metrics[0].gold");
  expectError(R"({"metrics": [{"name": "a", "rel_tol": 1}, {"name": "a", "rel_tol": 1}]})", "duplicate 'a'");
  expectError(R"({"probe": "nope", "metrics": [{"name": "a", "rel_tol": 1}]})", "unknown probe 'nope'");
  expectError("{not json", "not valid JSON");
}

TEST_F(GoldenFile, UnknownTopLevelKeyIsAnError) {
  write(R"({"descriptoin": "x", "metrics": [{"name": "a", "rel_tol": 1}]})");
  try {
    loadCase(dir_.string());
    ADD_FAILURE() << "a misspelt top-level key was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("golden.json: key 'descriptoin': unknown key"), std::string::npos) << e.what();
  }
}

TEST_F(GoldenFile, UnmeasuredMetricsAreNamedAndKeepTheirGolden) {
  write(R"({"metrics": [{"name": "a", "path": "no.such", "golden": 2.0, "rel_tol": 0.1}, {"name": "b", "abs_tol": 1}]})");
  const auto c = loadCase(dir_.string());
  const auto res = compare(c, {{"b", 3.0}});
  EXPECT_EQ(unmeasured(c, res), std::vector<std::string>{"case1/a (path 'no.such')"});
  updateGolden(c, res);
  const auto c2 = loadCase(dir_.string());
  EXPECT_EQ(c2.metrics[0].golden, 2.0);
  EXPECT_EQ(c2.metrics[1].golden, 3.0);
}

}  // namespace
}  // namespace vhmmt::regress

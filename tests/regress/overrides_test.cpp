// `vhmmt check --set`: overridden scenario copies and their validation before anything runs.
#include "regress/overrides.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "comm/config.hpp"

namespace vhmmt::regress {
namespace {
namespace fs = std::filesystem;

class Overrides : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("vhmmt_overrides_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  /// The committed gravity_hold scenario, with `extra` appended.
  std::string scenario(const std::string& extra) {
    std::ifstream in(std::string(VHMMT_SOURCE_DIR) + "/scenarios/regression/gravity_hold/scenario.yaml");
    std::stringstream ss;
    ss << in.rdbuf() << extra;
    const std::string p = (dir_ / "scenario.yaml").string();
    std::ofstream(p) << ss.str();
    return p;
  }
  static std::string errorOf(const std::string& path, const std::vector<Override>& sets) {
    try {
      validateOverridden(path, sets);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir_;
};

TEST_F(Overrides, ValidScenarioAndOverridePass) {
  EXPECT_EQ(errorOf(scenario(""), {{"controller.K_p", "[480, 480, 480, 480, 200, 120, 40]"}}), "");
}

TEST_F(Overrides, UnknownScenarioKeyNamesFileAndKey) {
  const std::string p = scenario("bogus_key: 1\n");
  EXPECT_NE(errorOf(p, {}).find(p + ": key 'bogus_key': unknown key"), std::string::npos) << errorOf(p, {});
}

TEST_F(Overrides, UnknownSetKeyNamesTheOption) {
  const std::string p = scenario(""), e = errorOf(p, {{"foo", "1"}});
  EXPECT_NE(e.find(p + " with --set foo=1: key 'foo': unknown key"), std::string::npos) << e;
}

TEST_F(Overrides, InvalidYamlIsAConfigErrorNamingTheFile) {
  const std::string p = (dir_ / "bad.yaml").string();
  std::ofstream(p) << "name: gh\nduration_s: 3.0\nfoo: [1,\n";
  EXPECT_NE(errorOf(p, {}).find(p + ": not valid YAML"), std::string::npos);
  EXPECT_THROW(writeOverridden(p, {}, (dir_ / "copy.yaml").string()), ConfigError);
}

TEST_F(Overrides, CopyHeaderNamesOverridesOnlyWhenGiven) {
  const std::string p = scenario(""), plain = (dir_ / "plain.yaml").string(), set = (dir_ / "set.yaml").string();
  writeOverridden(p, {}, plain);
  writeOverridden(p, {{"seed", "7"}}, set);
  std::string h1, h2;
  std::getline(std::ifstream(plain) >> std::ws, h1);
  std::getline(std::ifstream(set) >> std::ws, h2);
  EXPECT_EQ(h1, "# a copy of " + p + " (model paths made absolute)");
  EXPECT_EQ(h2, "# " + p + " with --set seed=7");
  EXPECT_EQ(Config::load(set).getInt("seed", 0), 7);
}

}  // namespace
}  // namespace vhmmt::regress

// Config errors name the file, the key path and the line of the offending value.
#include <gtest/gtest.h>

#include "comm/config.hpp"

using namespace vhmmt;

// errors name the line of the offending value (1-based), or of the map a missing key belongs in
TEST(Config, ErrorsNameTheLine) {
  const std::string text =
      "a: 1\n"
      "b:\n"
      "  c: [1, 2]\n"
      "  d: maybe\n"
      "  e:\n"
      "    - {t: 1}\n"
      "    - {t: oops}\n";
  auto message = [&](auto&& read) {
    try {
      read(Config::parse(text, "s.yaml"));
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message([](const Config& c) { c.getDouble("a", 0, 2, 3); }),
            "s.yaml: key 'a': value '1' is outside [2, 3] (line 1)");
  EXPECT_EQ(message([](const Config& c) { c.child("b").getVector("c", 3, {}); }),
            "s.yaml: key 'b.c': expected a list of 3 numbers, got '[1, 2]' (line 3)");
  EXPECT_EQ(message([](const Config& c) { c.child("b").getBool("d", false); }),
            "s.yaml: key 'b.d': expected true or false, got 'maybe' (line 4)");
  EXPECT_EQ(message([](const Config& c) { c.child("b").requireDouble("missing"); }),
            "s.yaml: key 'b.missing': is required (in the map at line 3)");
  EXPECT_EQ(message([](const Config& c) {
              for (const Config& w : c.child("b").child("e").elements()) w.requireDouble("t");
            }),
            "s.yaml: key 'b.e[1].t': expected a finite number, got 'oops' (line 7)");
  EXPECT_EQ(message([](const Config& c) { c.requireDouble("top"); }), "s.yaml: key 'top': is required");
  EXPECT_EQ(message([](const Config& c) {
              c.getDouble("a", 0);
              c.child("b").getVector("c", 2, {});
              c.finish();
            }).substr(0, 40),
            "s.yaml: key 'b.d': unknown key (misspelt");
}

// a tree handed over as nodes may have been edited (a study's overrides, a section copied out of
// a scenario): its positions are not the named file's, so errors carry no line
TEST(Config, ATreeGivenAsNodesNamesNoLine) {
  const YAML::Node root = YAML::Load("x: 1\ny: 2\n");
  try {
    Config::fromYaml(root, "case.yaml").getDouble("y", 0, 5, 6);
    FAIL() << "accepted 2 in [5, 6]";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), "case.yaml: key 'y': value '2' is outside [5, 6]");
  }
}

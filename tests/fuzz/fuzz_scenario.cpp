// libFuzzer target: the scenario loader proper (chain::parseScenario: the strict reader with every
// section, cross-field check and the URDF joint-limit check of robot.initial_q). The input is the
// scenario text and stays in memory. Model paths are the only keys that reach the disk: a
// `models:` section in the input is pointed at committed files only (the panda URDF, the phantom,
// a YAML file standing in as a garbage URDF, a directory), chosen by the input's own values, so
// every branch of the path handling is reached without opening arbitrary files. The paths are
// replaced in the parsed tree, which the loader then reads (one YAML parse per input). Any input
// may be rejected with vhmmt::ConfigError; nothing else may escape, crash or trip a sanitizer.
#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>

#include "chain/spec.hpp"
#include "comm/config.hpp"

using namespace vhmmt;

namespace {
/// A committed path for a fuzzed model value (relative paths resolve against the source tree).
std::string committedPath(const YAML::Node& v) {
  static const char* paths[] = {"models/panda/panda_probe.urdf", "models/phantom/branched_vessel.yaml",
                                "models/panda", "models/no_such_file.urdf"};
  const std::string s = v.IsScalar() ? v.Scalar() : "";
  for (const char* p : paths) {  // a name of a committed file (as the seeds have it) stays
    const std::string base = std::string(p).substr(std::string(p).rfind('/') + 1);
    if (s.size() >= base.size() && s.compare(s.size() - base.size(), base.size(), base) == 0) return p;
  }
  return paths[std::hash<std::string>{}(s) % 4];
}

/// The input parsed once, its top-level `models:` section (if any) pointed at committed files in
/// place. Returns false if the text is left to the loader as it is: it cannot spell a models key,
/// or it is not YAML, or not a map (the loader's own error paths).
bool pinModels(const std::string& text, YAML::Node* root) {
  // a key can only read "models" if the text spells it, or escapes it in a double-quoted scalar
  if (text.find("models") == std::string::npos && text.find('\\') == std::string::npos) return false;
  try {
    *root = YAML::Load(text);
  } catch (const std::exception&) {
    return false;
  }
  if (!root->IsMap()) return false;
  for (auto it = root->begin(); it != root->end(); ++it) {
    if (!it->first.IsScalar() || it->first.Scalar() != "models" || !it->second.IsMap()) continue;
    YAML::Node m = it->second;  // a non-map stays (the loader must reject it)
    for (auto e = m.begin(); e != m.end(); ++e) e->second = committedPath(e->second);
  }
  return true;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    // one parse: a text with a models section is checked as the tree with its paths pinned
    YAML::Node root;
    const chain::Scenario s = pinModels(text, &root) ? chain::parseScenario(root, "fuzz_scenario.yaml")
                                                     : chain::parseScenario(text, "fuzz_scenario.yaml");
    // what the loader accepted must be usable: the derived configurations are built from it
    (void)s.algorithm1Config();
    (void)s.cartesianConfig();
    (void)chain::freshness(s.teleop.link, comm::Direction::E2F);
    (void)chain::freshness(s.teleop.link, comm::Direction::F2E);
    if (!(s.rates.control_hz > 0.0) || (!s.teleop.enabled && s.waypoints.empty())) std::abort();
    if (s.teleop.enabled && (s.teleop.sweep.lines_y_m.empty() ||
                             (s.teleop.operator_type == "scripted" && s.teleop.operator_waypoints.empty())))
      std::abort();
  } catch (const ConfigError& e) {
    static const bool verbose = std::getenv("VHMMT_FUZZ_VERBOSE") != nullptr;  // seed checking
    if (verbose) std::fprintf(stderr, "rejected: %s\n", e.what());
  }
  return 0;
}

#include "regress/overrides.hpp"

#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <sstream>

#include "comm/config.hpp"
#include "chain/output.hpp"
#include "chain/spec.hpp"

namespace vhmmt::regress {
namespace fs = std::filesystem;

Override parseOverride(const std::string& text) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size())
    throw ConfigError("option --set: expected KEY=VALUE (e.g. phantom.contact_stiffness_n_per_m=6300), got '" + text + "'");
  return {text.substr(0, eq), text.substr(eq + 1)};
}

namespace {

void setDotted(YAML::Node root, const std::string& dotted, const YAML::Node& value) {
  std::vector<std::string> parts;
  std::stringstream ss(dotted);
  for (std::string p; std::getline(ss, p, '.');) parts.push_back(p);
  YAML::Node n = root;
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    if (!n[parts[i]].IsDefined() || !n[parts[i]].IsMap()) n[parts[i]] = YAML::Node(YAML::NodeType::Map);
    n.reset(n[parts[i]]);  // rebind, not assign (assignment would overwrite the parent's content)
  }
  n[parts.back()] = value;
}

}  // namespace

YAML::Node overridden(const std::string& in_path, const std::vector<Override>& sets) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(in_path);
  } catch (const YAML::Exception& e) {
    throw ConfigError(in_path + ": not valid YAML: " + e.what());
  }
  if (!root.IsMap()) throw ConfigError(in_path + ": expected a map of scenario keys at the top");
  const fs::path dir = fs::absolute(in_path).parent_path();
  for (const char* k : {"urdf", "phantom"})
    if (root["models"] && root["models"][k] && root["models"][k].IsScalar()) {
      const fs::path p(root["models"][k].as<std::string>());
      if (p.is_relative() && fs::exists(dir / p)) root["models"][k] = (dir / p).lexically_normal().string();
    }
  for (const auto& [key, text] : sets) {
    try {
      setDotted(root, key, YAML::Load(text));
    } catch (const YAML::Exception& e) {
      throw ConfigError("option --set " + key + "=" + text + ": value is not valid YAML: " + e.what());
    }
  }
  return root;
}

std::string describe(const std::string& in_path, const std::vector<Override>& sets) {
  if (sets.empty()) return in_path;
  std::string s = in_path + " with --set";
  for (const auto& [key, text] : sets) s += " " + key + "=" + text;
  return s;
}

void validateOverridden(const std::string& in_path, const std::vector<Override>& sets) {
  chain::parseScenario(overridden(in_path, sets), describe(in_path, sets));
}

void writeOverridden(const std::string& in_path, const std::vector<Override>& sets, const std::string& out_path) {
  YAML::Emitter e;
  e << overridden(in_path, sets);
  const std::string what = sets.empty() ? "a copy of " + in_path + " (model paths made absolute)" : describe(in_path, sets);
  chain::writeFileAtomic(out_path, "# " + what + "\n" + e.c_str() + "\n");
}

}  // namespace vhmmt::regress

#include "regress/overrides.hpp"

#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <sstream>

#include "comm/config.hpp"
#include "chain/output.hpp"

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

void writeOverridden(const std::string& in_path, const std::vector<Override>& sets, const std::string& out_path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(in_path);
  } catch (const YAML::Exception& e) {
    throw ConfigError(in_path + ": not valid YAML: " + e.what());
  }
  const fs::path dir = fs::absolute(in_path).parent_path();
  for (const char* k : {"urdf", "phantom"})
    if (root["models"] && root["models"][k]) {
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
  YAML::Emitter e;
  e << root;
  chain::writeFileAtomic(out_path, std::string("# ") + in_path + " with --set overrides\n" + e.c_str() + "\n");
}

}  // namespace vhmmt::regress

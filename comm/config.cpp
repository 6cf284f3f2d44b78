#include "comm/config.hpp"

#include <cmath>
#include <filesystem>
#include <sstream>

namespace vhmmt {
namespace fs = std::filesystem;

Config::Config(YAML::Node node, std::shared_ptr<State> state, std::string path)
    : node_(std::move(node)), state_(std::move(state)), path_(std::move(path)) {}

Config Config::load(const std::string& path) {
  if (!fs::exists(path)) throw ConfigError(path + ": file not found");
  YAML::Node n;
  try {
    n = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw ConfigError(path + ": not valid YAML: " + e.what());
  }
  if (!n.IsMap()) throw ConfigError(path + ": top level must be a map of keys");
  auto st = std::make_shared<State>();
  st->file = path;
  st->dir = fs::path(path).parent_path().string();
  return Config(n, st, "");
}

Config Config::parse(const std::string& text, const std::string& name) {
  YAML::Node n;
  try {
    n = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(name + ": not valid YAML: " + e.what());
  }
  if (n.IsNull()) n = YAML::Node(YAML::NodeType::Map);
  if (!n.IsMap()) throw ConfigError(name + ": top level must be a map of keys");
  auto st = std::make_shared<State>();
  st->file = name;
  st->dir = ".";
  return Config(n, st, "");
}

std::string Config::keyPath(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

void Config::fail(const std::string& key, const std::string& problem) const {
  throw ConfigError(state_->file + ": key '" + keyPath(key) + "': " + problem);
}

static std::string show(const YAML::Node& n) {
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  std::ostringstream os;
  os << YAML::Dump(n);
  std::string s = os.str();
  for (auto& c : s)
    if (c == '\n') c = ' ';
  return "'" + s + "'";
}

YAML::Node Config::at(const std::string& key) const {
  used_->keys.insert(key);
  if (!node_.IsMap()) return YAML::Node();
  return node_[key];
}

bool Config::has(const std::string& key) const { return node_.IsMap() && node_[key].IsDefined(); }

Config Config::child(const std::string& key, bool required) const {
  YAML::Node n = at(key);
  if (!n.IsDefined() || n.IsNull()) {
    if (required) fail(key, "is required");
    Config c(YAML::Node(YAML::NodeType::Map), state_, keyPath(key));
    return c;
  }
  if (!n.IsMap() && !n.IsSequence()) fail(key, "must be a map or a list, got " + show(n));
  Config c(n, state_, keyPath(key));
  used_->children.push_back(c);
  return c;
}

std::vector<Config> Config::elements() const {
  std::vector<Config> out;
  if (!node_.IsSequence()) return out;
  for (size_t i = 0; i < node_.size(); ++i) {
    Config c(node_[i], state_, path_ + "[" + std::to_string(i) + "]");
    used_->children.push_back(c);
    out.push_back(c);
  }
  return out;
}

size_t Config::size() const { return node_.IsSequence() || node_.IsMap() ? node_.size() : 0; }

static bool toDouble(const YAML::Node& n, double& v) {
  if (!n.IsScalar()) return false;
  try {
    v = n.as<double>();
  } catch (const YAML::Exception&) {
    return false;
  }
  return std::isfinite(v);
}

static std::string num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

double Config::getDouble(const std::string& key, double def, double lo, double hi) const {
  YAML::Node n = at(key);
  if (!n.IsDefined() || n.IsNull()) return def;
  double v;
  if (!toDouble(n, v)) fail(key, "expected a finite number, got " + show(n));
  if (v < lo || v > hi) fail(key, "value " + show(n) + " is outside [" + num(lo) + ", " + num(hi) + "]");
  return v;
}

double Config::requireDouble(const std::string& key, double lo, double hi) const {
  if (!has(key)) fail(key, "is required");
  return getDouble(key, 0.0, lo, hi);
}

int64_t Config::getInt(const std::string& key, int64_t def, int64_t lo, int64_t hi) const {
  YAML::Node n = at(key);
  if (!n.IsDefined() || n.IsNull()) return def;
  int64_t v;
  try {
    v = n.as<int64_t>();
  } catch (const YAML::Exception&) {
    fail(key, "expected an integer, got " + show(n));
  }
  if (v < lo || v > hi)
    fail(key, "value " + show(n) + " is outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return v;
}

bool Config::getBool(const std::string& key, bool def) const {
  YAML::Node n = at(key);
  if (!n.IsDefined() || n.IsNull()) return def;
  try {
    return n.as<bool>();
  } catch (const YAML::Exception&) {
    fail(key, "expected true or false, got " + show(n));
  }
}

std::string Config::getString(const std::string& key, const std::string& def) const {
  YAML::Node n = at(key);
  if (!n.IsDefined() || n.IsNull()) return def;
  if (!n.IsScalar()) fail(key, "expected a string, got " + show(n));
  return n.Scalar();
}

std::string Config::requireString(const std::string& key) const {
  if (!has(key)) fail(key, "is required");
  return getString(key, "");
}

std::string Config::getEnum(const std::string& key, const std::string& def,
                            const std::vector<std::string>& allowed) const {
  std::string v = getString(key, def);
  for (const auto& a : allowed)
    if (a == v) return v;
  std::string list;
  for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
  fail(key, "value '" + v + "' is not one of: " + list);
}

std::vector<double> Config::getVector(const std::string& key, size_t n,
                                      const std::vector<double>& def) const {
  YAML::Node node = at(key);
  if (!node.IsDefined() || node.IsNull()) {
    if (def.empty()) fail(key, "is required");
    return def;
  }
  if (!node.IsSequence() || node.size() != n)
    fail(key, "expected a list of " + std::to_string(n) + " numbers, got " + show(node));
  std::vector<double> v(n);
  for (size_t i = 0; i < n; ++i)
    if (!toDouble(node[i], v[i])) fail(key, "element " + std::to_string(i) + " is not a finite number: " + show(node[i]));
  return v;
}

std::string Config::getPath(const std::string& key, const std::string& def) const {
  std::string p = getString(key, def);
  if (p.empty()) return p;
  fs::path fp(p);
  if (fp.is_relative()) {
    // relative to the including file, else the working directory, else the source tree
    fs::path near = fs::path(state_->dir) / fp;
    if (fs::exists(near)) fp = near;
#ifdef VHMMT_SOURCE_DIR
    else if (!fs::exists(fp) && fs::exists(fs::path(VHMMT_SOURCE_DIR) / fp))
      fp = fs::path(VHMMT_SOURCE_DIR) / fp;
#endif
  }
  if (!fs::exists(fp)) fail(key, "file not found: '" + p + "'");
  return fp.lexically_normal().string();
}

double Config::asDouble() const {
  double v;
  if (!toDouble(node_, v)) throw ConfigError(state_->file + ": key '" + path_ + "': expected a finite number, got " + show(node_));
  return v;
}

void Config::finish() const {
  if (node_.IsMap()) {
    for (const auto& kv : node_) {
      const std::string k = kv.first.as<std::string>();
      if (!used_->keys.count(k)) fail(k, "unknown key (misspelt? see the scenario schema in scenarios/README.md)");
    }
  }
  for (const auto& c : used_->children) c.finish();
}

}  // namespace vhmmt

#include "comm/config.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace vhmmt {
namespace fs = std::filesystem;

Config::Config(YAML::Node node, std::shared_ptr<State> state, std::string path)
    : node_(std::move(node)), state_(std::move(state)), path_(std::move(path)) {}

static std::string show(const YAML::Node& n) {
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  std::ostringstream os;
  os << YAML::Dump(n);
  std::string s = os.str();
  for (auto& c : s)
    if (c == '\n') c = ' ';
  return "'" + s + "'";
}

namespace {
/// Throws ConfigError at the first map that holds a key twice (yaml-cpp silently keeps the
/// first value); recurses through maps and lists.
void rejectDuplicateKeys(const YAML::Node& n, const std::string& file, const std::string& path,
                         int depth = 0) {
  if (depth > 200) throw ConfigError(file + ": key '" + path + "': nested too deeply");
  if (n.IsMap()) {
    std::set<std::string> seen;
    for (const auto& kv : n) {
      if (!kv.first.IsScalar())  // e.g. "? [1, 2]: x" (a list or map as key): found by fuzzing
        throw ConfigError(file + ": key '" + (path.empty() ? std::string("(top level)") : path) +
                          "': a key must be a plain name, got " + show(kv.first) + " (line " +
                          std::to_string(kv.first.Mark().line + 1) + ")");
      const std::string k = kv.first.Scalar();
      const std::string kp = path.empty() ? k : path + "." + k;
      if (!seen.insert(k).second)
        throw ConfigError(file + ": key '" + kp + "': duplicate key (line " +
                          std::to_string(kv.first.Mark().line + 1) + "; value '" +
                          (kv.second.IsScalar() ? kv.second.Scalar() : YAML::Dump(kv.second)) +
                          "')");
      rejectDuplicateKeys(kv.second, file, kp, depth + 1);
    }
  } else if (n.IsSequence()) {
    for (size_t i = 0; i < n.size(); ++i)
      rejectDuplicateKeys(n[i], file, path + "[" + std::to_string(i) + "]", depth + 1);
  }
}

YAML::Node checkRoot(YAML::Node n, const std::string& name) {
  if (n.IsNull()) n = YAML::Node(YAML::NodeType::Map);
  if (!n.IsMap()) throw ConfigError(name + ": top level must be a map of keys");
  rejectDuplicateKeys(n, name, "");
  return n;
}

YAML::Node loadYaml(const std::string& text, const std::string& name) {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(name + ": not valid YAML: " + e.what());
  }
}
}  // namespace

Config Config::load(const std::string& path) {
  std::error_code ec;
  if (path.empty()) throw ConfigError("(empty path): file not found");
  if (!fs::exists(path, ec)) throw ConfigError(path + ": file not found");
  if (fs::is_directory(path, ec)) throw ConfigError(path + ": is a directory, not a YAML file");
  if (!fs::is_regular_file(path, ec)) throw ConfigError(path + ": not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot be read");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw ConfigError(path + ": read error");
  YAML::Node n = checkRoot(loadYaml(text.str(), path), path);
  auto st = std::make_shared<State>();
  st->file = path;
  st->dir = fs::path(path).parent_path().string();
  return Config(n, st, "");
}

Config Config::parse(const std::string& text, const std::string& name) {
  Config c = fromYaml(loadYaml(text, name), name);
  c.state_->lines = true;  // parsed from this text: its positions are the text's
  return c;
}

Config Config::fromYaml(YAML::Node root, const std::string& name, bool file_lines) {
  YAML::Node n = checkRoot(root, name);
  auto st = std::make_shared<State>();
  st->file = name;
  st->dir = ".";
  st->lines = file_lines;
  return Config(n, st, "");
}

std::string Config::keyPath(const std::string& key) const {
  return path_.empty() ? key : key.empty() ? path_ : path_ + "." + key;
}

void Config::fail(const std::string& key, const std::string& problem) const {
  throw ConfigError(state_->file + ": key '" + keyPath(key) + "': " + problem + lineOf(key));
}

static std::string lineOfMark(const YAML::Mark& m, const char* what) {
  return m.is_null() || m.line < 0 ? std::string() : " (" + std::string(what) + std::to_string(m.line + 1) + ")";
}

std::string Config::lineOf(const std::string& key) const {
  if (!state_->lines) return "";
  if (key.empty() || !node_.IsMap()) return lineOfMark(node_.Mark(), "line ");
  if (const YAML::Node* n = find(key)) return lineOfMark(n->Mark(), "line ");
  return path_.empty() ? std::string() : lineOfMark(node_.Mark(), "in the map at line ");  // a missing key
}


static const char* kindName(const YAML::Node& n) {
  if (n.IsSequence()) return "a list";
  if (n.IsMap()) return "a map";
  if (n.IsScalar()) return "a scalar";
  return "nothing";
}

void Config::expectMap() const {
  if (node_.IsMap()) return;
  if (path_.empty()) throw ConfigError(state_->file + ": top level must be a map of keys");
  throw ConfigError(state_->file + ": key '" + path_ + "': expected a map of keys, got " +
                    kindName(node_) + " " + show(node_) + lineOf(""));
}

const YAML::Node* Config::find(const std::string& key) const {
  expectMap();  // a list (or scalar) where a map is expected is an error, never "no keys"
  if (!used_->indexed) {
    for (const auto& kv : node_)  // keys are unique plain scalars (checked at parse)
      used_->index.emplace(kv.first.Scalar(), kv.second);
    used_->indexed = true;
  }
  const auto it = used_->index.find(key);
  return it == used_->index.end() ? nullptr : &it->second;
}

YAML::Node Config::at(const std::string& key) const {
  const YAML::Node* n = find(key);
  used_->keys.insert(key);
  if (n) return *n;
  static const YAML::Node none(YAML::NodeType::Map);
  return none[key];  // the undefined node yaml-cpp gives for an absent key
}

bool Config::has(const std::string& key) const { return find(key) != nullptr; }

Config Config::child(const std::string& key, bool required) const {
  YAML::Node n = at(key);
  if (!n.IsDefined() || n.IsNull()) {
    if (required) fail(key, "is required");
    Config c(YAML::Node(YAML::NodeType::Map), state_, keyPath(key));
    c.absent_ = true;
    return c;
  }
  if (!n.IsMap() && !n.IsSequence()) fail(key, "must be a map or a list, got " + show(n));
  // a child read twice shares one record of used keys (else finish() would call the keys the
  // other copy read unknown)
  const std::string path = keyPath(key);
  for (const Config& c : used_->children)
    if (c.path_ == path) return c;
  Config c(n, state_, path);
  used_->children.push_back(c);
  return c;
}

std::vector<Config> Config::elements() const {
  std::vector<Config> out;
  if (absent_) return out;  // a missing optional list
  if (!node_.IsSequence())
    throw ConfigError(state_->file + ": key '" + path_ + "': expected a list, got " +
                      kindName(node_) + " " + show(node_) + lineOf(""));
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
  std::error_code ec;
  if (fs::is_directory(fp, ec)) fail(key, "is a directory, not a file: '" + p + "'");
  return fp.lexically_normal().string();
}

double Config::asDouble() const {
  double v;
  if (!toDouble(node_, v)) throw ConfigError(state_->file + ": key '" + path_ + "': expected a finite number, got " + show(node_) + lineOf(""));
  return v;
}

void Config::requireWithin(const std::string& key, const std::vector<double>& v,
                           const std::vector<double>& lo, const std::vector<double>& hi,
                           const std::vector<std::string>& names) const {
  for (size_t i = 0; i < v.size() && i < lo.size() && i < hi.size(); ++i) {
    if (v[i] >= lo[i] && v[i] <= hi[i]) continue;
    const std::string who = i < names.size() ? " (" + names[i] + ")" : "";
    fail(key, "element " + std::to_string(i) + who + " value '" + num(v[i]) + "' is outside [" +
                  num(lo[i]) + ", " + num(hi[i]) + "]");
  }
}

void Config::requireNonEmpty(const std::string& key, size_t n) const {
  if (n == 0) fail(key, "must not be empty (value '[]')");
}

void Config::requireRate(const std::string& key, double rate_hz, double base_hz) const {
  if (!(rate_hz > 0) || !std::isfinite(rate_hz))
    fail(key, "value '" + num(rate_hz) + "' must be a positive rate (Hz)");
  if (!(base_hz > 0) || rate_hz > base_hz)
    fail(key, "value '" + num(rate_hz) + "' Hz is above the base rate " + num(base_hz) + " Hz");
  const double r = base_hz / rate_hz;
  if (std::abs(r - std::round(r)) > 1e-6 * r)
    fail(key, "value '" + num(rate_hz) + "' Hz does not divide the base rate " + num(base_hz) +
                  " Hz (the scheduler runs it every " + num(r) + " ticks)");
}

void Config::finish() const {
  if (node_.IsMap()) {
    for (const auto& kv : node_) {
      const std::string k = kv.first.IsScalar() ? kv.first.Scalar() : show(kv.first);
      const std::string docs = state_->docs.empty() ? "scenarios/README.md for a scenario, the commented models/phantom/branched_vessel.yaml for a phantom" : state_->docs;
      if (!used_->keys.count(k)) fail(k, "unknown key (misspelt? the keys: " + docs + ")");
    }
  }
  for (const auto& c : used_->children) c.finish();
}

}  // namespace vhmmt

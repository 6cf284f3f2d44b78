// Strict YAML reading for scenarios, phantom and model definitions.
//
// Every value is read through a Config node that knows its file and key path, so that a bad
// value gets an error naming the file, the key and the value. Unknown keys are an error too
// (checked by finish()), so a typo never silently falls back to a default.
#pragma once

#include <yaml-cpp/yaml.h>

#include <map>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace vhmmt {

/// A configuration error: message "FILE: key 'a.b': problem (value 'v') (line N)"; the line is
/// that of the value (or, for a missing key, of the map it belongs in), 1-based, and absent for a
/// tree given as YAML nodes (fromYaml: built or edited in memory, its positions are not the
/// file's).
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Config {
 public:
  /// Parses a file. @throws ConfigError if it is missing, a directory, unreadable, not valid
  /// YAML, not a map at the top, or holds a duplicate key in any map.
  static Config load(const std::string& path);
  /// Parses text (for tests); `name` stands in for the file name in errors.
  static Config parse(const std::string& text, const std::string& name);
  /// An already parsed tree (e.g. one a fuzzer edited); the same checks as parse() (a map at
  /// the top, no duplicate keys). file_lines: its nodes were parsed from `name` and not edited,
  /// so errors may name their lines (filePositions() of the Config they came from).
  static Config fromYaml(YAML::Node root, const std::string& name, bool file_lines = false);

  bool has(const std::string& key) const;
  /// Child map or sequence; a missing optional child is an empty map.
  Config child(const std::string& key, bool required = false) const;
  /// Elements of a sequence node.
  std::vector<Config> elements() const;
  size_t size() const;

  double getDouble(const std::string& key, double def, double lo = -1e300, double hi = 1e300) const;
  double requireDouble(const std::string& key, double lo = -1e300, double hi = 1e300) const;
  int64_t getInt(const std::string& key, int64_t def, int64_t lo = INT64_MIN, int64_t hi = INT64_MAX) const;
  bool getBool(const std::string& key, bool def) const;
  std::string getString(const std::string& key, const std::string& def) const;
  std::string requireString(const std::string& key) const;
  /// One of `allowed`.
  std::string getEnum(const std::string& key, const std::string& def,
                      const std::vector<std::string>& allowed) const;
  /// Fixed-length numeric list; empty `def` means required.
  std::vector<double> getVector(const std::string& key, size_t n, const std::vector<double>& def) const;
  /// A path relative to the file's folder (or absolute); checks that it exists.
  std::string getPath(const std::string& key, const std::string& def) const;

  /// The raw YAML under `key`, marked as read but not checked further (for values that are
  /// themselves partial scenarios, e.g. sweep variants). Undefined node if absent.
  YAML::Node opaque(const std::string& key) const { return at(key); }

  /// This node as a scalar (for sequence elements).
  double asDouble() const;

  /// Throws ConfigError listing keys of this map that were never read, and recurses into every
  /// child that was read. Call once on the root after reading everything.
  void finish() const;

  // ---- cross-field checks for the loaders (each throws ConfigError naming file, key, value) --
  /// Every v[i] within [lo[i], hi[i]] (e.g. initial_q within the joint limits); `names` name the
  /// elements (e.g. joint names) in the message.
  void requireWithin(const std::string& key, const std::vector<double>& v,
                     const std::vector<double>& lo, const std::vector<double>& hi,
                     const std::vector<std::string>& names = {}) const;
  /// A list read from `key` has n > 0 elements.
  void requireNonEmpty(const std::string& key, size_t n) const;
  /// A rate (Hz) the scheduler can honour: positive, at most base_hz and dividing it.
  void requireRate(const std::string& key, double rate_hz, double base_hz) const;

  /// Where the keys of this file are documented, for the unknown-key hint of finish() (default:
  /// scenarios/README.md and the commented phantom file); shared by every child of the file.
  void documentedIn(const std::string& docs) const { state_->docs = docs; }

  const std::string& file() const { return state_->file; }
  /// The nodes' positions are lines of file() (false for a tree built or edited in memory).
  bool filePositions() const { return state_->lines; }
  const std::string& path() const { return path_; }
  [[noreturn]] void fail(const std::string& key, const std::string& problem) const;

 private:
  struct State {
    std::string file, dir;
    std::string docs;  // documentedIn(); empty: a scenario or phantom
    bool lines = true;  // positions refer to `file` (false for a tree built or edited in memory)
  };
  Config(YAML::Node node, std::shared_ptr<State> state, std::string path);
  std::string keyPath(const std::string& key) const;
  std::string lineOf(const std::string& key) const;  // " (line N)" of key's value, else of this node
  void expectMap() const;  // throws unless this node is a map
  YAML::Node at(const std::string& key) const;

  YAML::Node node_;
  std::shared_ptr<State> state_;
  std::string path_;
  bool absent_ = false;  // placeholder for a missing optional child
  struct Used {
    std::set<std::string> keys;
    std::vector<Config> children;
    /// this map's entries by key, built at the first lookup: yaml-cpp's node[key] walks the map
    /// and decodes every key into a string (most lookups are of absent keys, read as defaults)
    std::map<std::string, YAML::Node> index;
    bool indexed = false;
  };
  const YAML::Node* find(const std::string& key) const;  // nullptr: absent
  std::shared_ptr<Used> used_ = std::make_shared<Used>();
};

}  // namespace vhmmt

// Scenario overrides for `vhmmt check --set KEY=VALUE`: a dotted scenario key and a YAML value
// (a number, a string or a flow list such as [600, 600, 600, 600, 250, 150, 50]).
#pragma once

#include <yaml-cpp/yaml.h>

#include <string>
#include <utility>
#include <vector>

namespace vhmmt::regress {

using Override = std::pair<std::string, std::string>;  ///< dotted key, YAML value text

/// Parses "KEY=VALUE". @throws vhmmt::ConfigError naming the option and the text.
Override parseOverride(const std::string& text);

/// Scenario `in_path` with every override applied; relative model paths are made absolute so
/// that a copy can live anywhere. @throws vhmmt::ConfigError naming the file (not valid YAML,
/// not a map) or the option (a value that is not valid YAML).
YAML::Node overridden(const std::string& in_path, const std::vector<Override>& sets);

/// "IN_PATH" or "IN_PATH with --set K=V ...": the name the scenario's errors give.
std::string describe(const std::string& in_path, const std::vector<Override>& sets);

/// Reads overridden(in_path, sets) with the scenario loader (every key checked, as `vhmmt run`
/// does) without running anything. @throws vhmmt::ConfigError naming describe() and the key.
void validateOverridden(const std::string& in_path, const std::vector<Override>& sets);

/// Writes overridden(in_path, sets) to `out_path` (atomically), under a comment naming the
/// source and the overrides. @throws vhmmt::ConfigError as overridden().
void writeOverridden(const std::string& in_path, const std::vector<Override>& sets, const std::string& out_path);

}  // namespace vhmmt::regress

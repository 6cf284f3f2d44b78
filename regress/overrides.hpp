// Scenario overrides for `vhmmt check --set KEY=VALUE`: a dotted scenario key and a YAML value
// (a number, a string or a flow list such as [600, 600, 600, 600, 250, 150, 50]).
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace vhmmt::regress {

using Override = std::pair<std::string, std::string>;  ///< dotted key, YAML value text

/// Parses "KEY=VALUE". @throws vhmmt::ConfigError naming the option and the text.
Override parseOverride(const std::string& text);

/// Writes scenario `in_path` with every override applied to `out_path` (atomically); relative
/// model paths are made absolute so that the copy can live anywhere. The result is validated
/// by the scenario loader when it runs. @throws vhmmt::ConfigError naming the file.
void writeOverridden(const std::string& in_path, const std::vector<Override>& sets, const std::string& out_path);

}  // namespace vhmmt::regress

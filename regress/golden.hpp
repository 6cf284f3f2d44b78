// Regression cases and their golden metrics (format: scenarios/regression/README.md).
// A case is a folder with scenario.yaml (a complete scenario) and golden.json: an optional
// built-in probe name (else the scenario is run with `vhmmt run`), and named metrics read by a
// dotted path from the run's summary.json, each with its golden value and tolerance.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace vhmmt::regress {

struct Metric {
  std::string name;   ///< unique within the case
  std::string path;   ///< dotted path into summary.json; array elements by index ("force_n.2")
  std::optional<double> golden;  ///< empty until `vhmmt check --update` fills it
  double rel_tol = 0.0;  ///< allowed |now - golden| = abs_tol + rel_tol |golden|
  double abs_tol = 0.0;
  double tolerance() const { return abs_tol + rel_tol * std::abs(golden.value_or(0.0)); }
};

struct RegressionCase {
  std::string name;            ///< the folder name
  std::string dir, scenario_path, golden_path;
  std::string probe;           ///< built-in probe (regress/probes.hpp); empty: a scenario run
  nlohmann::json golden_json;  ///< the file as read (rewritten with new values by --update)
  std::vector<Metric> metrics;
};

/// Reads one case folder. @throws vhmmt::ConfigError naming the file, key and value.
RegressionCase loadCase(const std::string& dir);
/// Every case folder under `root` (sorted by name); `only` (comma-separated names) filters.
/// @throws vhmmt::ConfigError if root has no case or a named case does not exist.
std::vector<RegressionCase> discoverCases(const std::string& root, const std::string& only = "");

/// The number at a dotted path of `j` (booleans count as 0/1), empty if absent or not a number.
std::optional<double> lookup(const nlohmann::json& j, const std::string& path);

struct MetricResult {
  Metric metric;
  std::optional<double> now;
  bool pass = false;
};

/// Compares `summary` with the case's goldens. A metric passes if now exists, the golden exists
/// and |now - golden| <= tolerance.
std::vector<MetricResult> compare(const RegressionCase& c, const nlohmann::json& summary);

/// The metrics of `results` without a measured value ("CASE/name (path 'p')"): their path is
/// not a number in summary.json, so `--update` cannot set their golden.
std::vector<std::string> unmeasured(const RegressionCase& c, const std::vector<MetricResult>& results);

/// Rewrites the case's golden.json (atomically) with the `now` values of `results` (an
/// unmeasured metric keeps its golden); returns a line per changed metric ("name: old -> new").
std::vector<std::string> updateGolden(const RegressionCase& c, const std::vector<MetricResult>& results);

}  // namespace vhmmt::regress

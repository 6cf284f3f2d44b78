// The study file (scenarios/studies/README.md): a base scenario, conditions (dotted-key
// overrides of the scenario), subjects, repetitions, condition order and seeds, and the
// analysis (measures read from summary.json, comparisons, the paper's published values).
// expandStudy() resolves it into cases: complete scenarios, each with a deterministic id (a hash
// of its canonical resolved YAML).
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

namespace vhmmt::study {

/// A subject parameter's distribution (drawn from the subject's seed).
struct Distribution {
  std::string kind = "fixed";  ///< fixed | normal | uniform | lognormal | choice
  double mean = 0.0, sd = 0.0;  ///< normal; lognormal: of log(x)
  double min = -1e300, max = 1e300;  ///< uniform range; normal/lognormal: clipped to it
  YAML::Node value;                  ///< fixed
  std::vector<YAML::Node> choices;   ///< choice (equal probability)
};

struct SubjectsSpec {
  int count = 1;                                  ///< subjects drawn (ignored with `file`)
  std::string file;                               ///< YAML list of {id, seed?, params}
  std::string into = "operator.subject";          ///< dotted key receiving the parameters
  std::string seed_key = "operator.subject_seed";  ///< dotted key receiving the subject seed ("": none)
  /// seed_key was given in the study file; else it applies to teleoperation cases only (the
  /// operator sits at a console: a scenario without `teleop:` has no `operator:` section)
  bool seed_key_given = false;
  std::vector<std::pair<std::string, Distribution>> params;
};

struct Condition {
  std::string name;
  YAML::Node set;  ///< map: dotted scenario key -> value
};

struct Measure {
  std::string name;   ///< column name
  std::string path;   ///< JSON path in summary.json, e.g. "task.time_total_s"
  std::string label;  ///< for tables and plots
};

/// One paired comparison: condition a (reference) against condition b.
struct Comparison {
  std::string name, a, b;
};

/// A table of the report. layout "conditions": rows = conditions, columns = measures (mean +- SD),
/// then one p-value row per comparison (the paper's Table I). layout "comparisons": one row per
/// measure x comparison with both means, the difference and the p-values (Tables III, IV).
struct TableSpec {
  std::string name, title, layout = "conditions";
  std::vector<std::string> measures;
};

struct StudySpec {
  std::string kind = "study";  ///< study | tune (a sweep's cases, study/tune.hpp); in study.json
  std::string source;  ///< the study file
  std::string name = "study";
  std::string base;  ///< base scenario path (resolved)
  YAML::Node set;    ///< map: dotted scenario key -> value, applied to every case before its condition
  std::vector<Condition> conditions;
  SubjectsSpec subjects;
  int repetitions = 1;
  std::string order = "latin_square";  ///< latin_square | shuffle | fixed
  std::string order_key;               ///< dotted key receiving the case's position (""; none)
  uint64_t seed = 1;                   ///< master seed
  std::string seed_mode = "paired";    ///< paired: scenario seed per (subject, repetition); per_case
  std::vector<Measure> measures;
  std::vector<Comparison> comparisons;
  std::vector<TableSpec> tables;
  std::string plot_x = "teleop.delay_s", plot_series = "teleop.mode";  ///< measures-vs-x plots
  nlohmann::json paper;  ///< published values (scenarios/studies/paper_reference.yaml), or null
};

/// One run: a resolved scenario.
struct Case {
  int index = 0;  ///< position in the study's canonical order (subject, repetition, order position)
  std::string id;  ///< 16 hex digits: FNV-1a 64 of the canonical resolved scenario (without `name`)
  std::string label;  ///< e.g. s03_r1_mmt_500
  int subject = 0, repetition = 0, position = 0;
  std::string subject_id, condition;
  std::string yaml;  ///< the scenario as YAML (keys sorted)
  nlohmann::json x_values;  ///< plot_x / plot_series values of the resolved scenario
};

struct Study {
  StudySpec spec;
  std::vector<Case> cases;
  std::string digest;  ///< hash over every case id (identifies the study in an output folder)
};

/// Reads a study file strictly. @throws vhmmt::ConfigError naming file, key and value.
StudySpec loadStudy(const std::string& path);
/// Expands a study into cases. @throws vhmmt::ConfigError (bad base scenario, duplicate cases).
Study expandStudy(const StudySpec& spec);

/// Condition order for subject `s` (0-based) of `n` conditions: a Williams Latin square
/// (balanced for first-order carry-over; for odd n the mirrored square follows), a seeded shuffle
/// or the listed order.
std::vector<int> conditionOrder(const std::string& method, int n, int s, uint64_t seed);

// helpers shared with the tests
uint64_t fnv1a64(const std::string& text);
std::string hex16(uint64_t v);
/// Canonical text of a YAML node: maps with sorted keys, flow style; equal trees give equal text.
/// numeric: a scalar that reads as a number is written as its value, so 1, 1.0 and 1e0 give one
/// text (finding cases that resolve to the same scenario; the ids keep the written text).
std::string canonicalText(const YAML::Node& n, bool numeric = false);
/// Sets `dotted` (a.b.c) in `root` to a copy of `value`, creating maps on the way.
void setDotted(YAML::Node& root, const std::string& dotted, const YAML::Node& value);
/// The node at `dotted`, or an undefined node.
YAML::Node getDotted(const YAML::Node& root, const std::string& dotted);
/// Deterministic random numbers (SplitMix64; the same on every platform).
struct Rng {
  uint64_t s;
  explicit Rng(uint64_t seed) : s(seed) {}
  uint64_t next();
  double uniform();  ///< [0, 1)
  double normal();   ///< standard normal (Box-Muller)
};
uint64_t mixSeed(uint64_t a, uint64_t b);

/// The base scenario file named by key 'base' of `source`, as YAML.
/// @throws ConfigError naming the source, the key and the file when it is not a YAML map.
YAML::Node loadBaseScenario(const std::string& source, const std::string& base_path);
/// A copy of `n` with every map's keys in sorted order (canonical case files).
YAML::Node sortedClone(const YAML::Node& n);

}  // namespace vhmmt::study

// Tuning sweeps (`vhmmt tune`, scenarios/tuning/README.md): a base scenario (lockstep waypoint
// or teleop), named variants, a grid of dotted-key factors and several seeds per grid point.
// expandTune() turns the sweep into study cases (complete scenarios with deterministic ids), so
// the study runner (study/runner.hpp) runs them: `vhmmt run` subprocesses, --jobs, resume,
// atomic results. aggregateTune() reduces the results to one row per point and metric: mean,
// Student-t confidence interval and n, with the Pareto front of two metrics.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "study/spec.hpp"

namespace vhmmt::study {

/// A number read from each case's summary.json.
struct TuneMetric {
  std::string name;   ///< column name
  std::string path;   ///< dotted JSON path in summary.json (default: name)
  std::string label;  ///< for plots (default: name)
  bool minimize = true;  ///< goal for the Pareto front ("goal: min" | "goal: max")
};

/// A grid factor: a dotted scenario key and its values (crossed with every other factor).
struct TuneFactor {
  std::string key;
  std::vector<YAML::Node> values;
};

/// A named partial scenario merged over the base (maps recursively, everything else replaced).
struct TuneVariant {
  std::string name;
  YAML::Node set;
};

struct TuneSpec {
  std::string source;       ///< the sweep file
  std::string name = "tune";  ///< loadTune's default: the sweep file's stem
  std::string base;         ///< base scenario path (resolved relative to the sweep file)
  YAML::Node set;           ///< dotted or nested overrides applied to every case before its variant
  std::vector<TuneVariant> variants;  ///< empty: one variant "base"
  std::vector<TuneFactor> grid;
  std::vector<int64_t> seeds;    ///< empty: the base scenario's own seed, one run per point
  std::string seed_key = "seed";  ///< dotted key receiving each case's seed
  std::vector<TuneMetric> metrics;  ///< empty: the defaults for the base (teleop or lockstep)
  double confidence = 0.95;       ///< of the mean's interval
  std::string heat_x, heat_y;     ///< grid keys of the heat maps (default: the first two)
  std::string pareto_x, pareto_y;  ///< metric names of the Pareto plot
};

/// One grid point: a variant and one value per factor.
struct TunePoint {
  int index = 0;
  std::string label;  ///< variant[__key=value...] (the last part of each key), file-name safe
  std::string variant;
  std::vector<std::pair<std::string, nlohmann::json>> params;  ///< factor key -> value
};

struct Tune {
  TuneSpec spec;
  std::vector<TunePoint> points;
  Study study;                   ///< the cases, in point-major then seed order
  std::vector<int> case_point;   ///< point index of each case
  std::vector<int64_t> case_seed;  ///< seed of each case
};

/// Reads a sweep file strictly. @throws vhmmt::ConfigError naming file, key and value.
TuneSpec loadTune(const std::string& path);
/// Expands a sweep into points and cases. @throws vhmmt::ConfigError (bad base, duplicate cases).
Tune expandTune(const TuneSpec& spec);

/// Mean and Student-t confidence interval of the finite values of `v`.
struct MeanCi {
  int n = 0;        ///< finite values
  double mean = 0;  ///< NaN when n = 0
  double sd = 0;    ///< sample SD (ddof 1); NaN when n < 2
  double lo = 0, hi = 0;  ///< mean -+ t_{(1+conf)/2, n-1} sd / sqrt(n); NaN when n < 2
};
MeanCi meanCi(const std::vector<double>& v, double conf = 0.95);

/// Non-dominated flags of points (x, y): i is dominated when some j is at least as good in both
/// and strictly better in one. `min_x`/`min_y`: smaller is better. NaN points are never on the front.
std::vector<bool> paretoFront(const std::vector<std::pair<double, double>>& pts, bool min_x = true, bool min_y = true);

/// Reads DIR/results/ID.json of every case and writes, atomically, DIR/results.csv and
/// DIR/results.json (one row per case) and DIR/table.csv and DIR/table.json (one row per point:
/// counts, per metric mean, CI low/high, SD, n; the Pareto flag). Cases that stopped by a reflex
/// (exit code 3, summary written) count as data; failed and missing cases do not. A metric that
/// is no number in any case is warned about (stderr, and table.json "warnings").
/// @return table.json's content.
nlohmann::json aggregateTune(const Tune& t, const std::string& out_dir);

}  // namespace vhmmt::study

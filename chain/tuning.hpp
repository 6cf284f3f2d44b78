// Parameter sweeps over scenarios (controller tuning, the drift experiment): a base scenario,
// named variants (each a partial scenario merged over the base) and an optional grid (dotted
// keys with value lists, crossed with every variant). Each combination becomes a complete
// scenario file, validated strictly like any other, and runs in lockstep.
#pragma once

#include <string>
#include <vector>

#include "chain/lockstep.hpp"

namespace vhmmt::chain {

struct SweepCase {
  std::string name;           ///< variant name + grid values
  std::string scenario_path;  ///< the merged scenario written under out_dir/cases/
  std::string out_dir;        ///< the case's run outputs
  std::vector<std::pair<std::string, std::string>> params;  ///< grid key -> value
};

/// Expands a sweep file into cases (merged scenarios written to out_dir/cases/NAME.yaml).
/// @throws vhmmt::ConfigError naming the file and key.
std::vector<SweepCase> expandSweep(const std::string& sweep_path, const std::string& out_dir);

struct SweepResult {
  SweepCase c;
  Scenario s;
  RunSummary r;
};

/// Runs every case (`jobs` at a time; results do not depend on `jobs`), writes
/// out_dir/results.csv and out_dir/results.json atomically, and returns the results in case order.
std::vector<SweepResult> runSweep(const std::vector<SweepCase>& cases, const std::string& out_dir,
                                  int jobs, bool quiet);

}  // namespace vhmmt::chain

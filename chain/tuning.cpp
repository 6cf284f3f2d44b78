#include "chain/tuning.hpp"

#include <filesystem>
#include <set>

#include "chain/spec.hpp"
#include "comm/config.hpp"

namespace vhmmt::chain {
namespace fs = std::filesystem;

void validateTune(const study::Tune& t, const std::string& out_dir) {
  std::set<std::string> seen;
  fs::create_directories(fs::path(out_dir) / "cases");
  for (const auto& c : t.study.cases) {
    if (!seen.insert(c.condition).second) continue;  // the seeds of a point differ only in the seed
    const std::string path = (fs::path(out_dir) / "cases" / (c.id + ".yaml")).string();
    study::writeAtomic(path, c.yaml);
    try {
      loadScenario(path);
    } catch (const ConfigError& e) {
      throw ConfigError(t.spec.source + ": point '" + c.condition + "' is not a valid scenario: " + e.what());
    }
  }
}

TuneRun runTune(const study::Tune& t, const study::RunOptions& o, bool validate) {
  if (validate) validateTune(t, o.out_dir);
  TuneRun r;
  r.stats = study::runStudy(t.study, o);
  if (!r.stats.interrupted) r.table = study::aggregateTune(t, o.out_dir);
  return r;
}

}  // namespace vhmmt::chain

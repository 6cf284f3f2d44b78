#include "chain/tuning.hpp"

#include <filesystem>
#include <set>

#include "chain/spec.hpp"
#include "comm/config.hpp"

namespace vhmmt::chain {
namespace fs = std::filesystem;

void validateCases(const study::Study& st, const std::string& out_dir) {
  const std::string unit = st.spec.kind == "tune" ? "point" : "condition";
  std::set<std::string> seen;
  fs::create_directories(fs::path(out_dir) / "cases");
  for (const auto& c : st.cases) {
    if (!seen.insert(c.condition).second) continue;  // the cases of a condition differ in seeds and subjects
    const std::string path = (fs::path(out_dir) / "cases" / (c.id + ".yaml")).string();
    study::writeAtomic(path, c.yaml);
    try {
      loadScenario(path);
    } catch (const ConfigError& e) {
      throw ConfigError(st.spec.source + ": " + unit + " '" + c.condition + "' (case " + c.label +
                        ") is not a valid scenario: " + e.what());
    }
  }
}

void validateTune(const study::Tune& t, const std::string& out_dir) { validateCases(t.study, out_dir); }

TuneRun runTune(const study::Tune& t, const study::RunOptions& opt, bool validate) {
  study::RunOptions o = opt;
  if (validate) o.validate = validateCases;
  TuneRun r;
  r.stats = study::runStudy(t.study, o);
  if (!r.stats.interrupted) r.table = study::aggregateTune(t, o.out_dir);
  return r;
}

}  // namespace vhmmt::chain

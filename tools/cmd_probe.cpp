// vhmmt probe NAME SCENARIO --out DIR: one built-in regression probe (regress/probes.hpp).
#include <filesystem>
#include <iostream>

#include "regress/probes.hpp"
#include "tools/command.hpp"
#include "chain/output.hpp"
#include "comm/out_folder.hpp"

namespace {

struct ProbeOptions {
  std::string name, scenario, out = "out/probe";
};

std::function<int()> setupProbe(CLI::App& app) {
  auto o = std::make_shared<ProbeOptions>();
  app.add_option("name", o->name, "probe: stiffness_curve, eccentricity_force or link_delay")->required();
  app.add_option("scenario", o->scenario, "scenario YAML giving models, gains, phantom stiffness, link settings")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--out,-o", o->out, "output folder (created)")->capture_default_str();
  app.footer(
      "Measures physics with the libraries directly and writes DIR/summary.json (the probe's named "
      "metrics). stiffness_curve: force from joint torques and indentation at 5 goal depths, fitted "
      "stiffness. eccentricity_force: vessel eccentricity at 0/5/15/25 N. link_delay: delay and "
      "loss over 10,000 messages through the link model. Used by `vhmmt check`.");
  return [o]() {
    vhmmt::comm::checkOutFolder(o->out);
    const auto s = vhmmt::chain::loadScenario(o->scenario);
    nlohmann::json j = vhmmt::regress::runProbe(o->name, s);
    j["probe"] = o->name;
    j["scenario"] = s.source;
    std::filesystem::create_directories(o->out);
    vhmmt::chain::writeFileAtomic((std::filesystem::path(o->out) / "summary.json").string(), j.dump(2) + "\n");
    std::cerr << "vhmmt probe " << o->name << ": " << o->out << "/summary.json\n";
    return 0;
  };
}

}  // namespace

VHMMT_COMMAND(probe, "run one built-in physics probe (stiffness curve, eccentricity, link) into summary.json",
              setupProbe);

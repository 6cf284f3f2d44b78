// vhmmt: the testbed's command line. `vhmmt --help` lists the commands; `vhmmt CMD --help`
// documents each.
#include <algorithm>
#include <exception>
#include <iostream>
#include <memory>

#include "comm/config.hpp"
#include "tools/command.hpp"

namespace vhmmt::tools {
std::vector<CommandEntry>& commandRegistry() {
  static std::vector<CommandEntry> r;
  return r;
}
}  // namespace vhmmt::tools

int vhmmt::tools::runCli(int argc, const char* const* argv) {
  CLI::App app{"vhmmt: simulation testbed for visual-haptic model-mediated teleoperation of "
               "robotic ultrasound"};
  app.require_subcommand(1);
  auto& reg = commandRegistry();
  std::sort(reg.begin(), reg.end(), [](auto& a, auto& b) { return a.name < b.name; });
  std::function<int()> action;
  for (auto& e : reg) {
    CLI::App* sub = app.add_subcommand(e.name, e.help);
    auto run = std::make_shared<std::function<int()>>(e.setup(*sub));
    sub->callback([run, &action] { action = *run; });
  }
  if (argc > 1 && argv[1][0] != '-' &&
      std::none_of(reg.begin(), reg.end(), [&](const CommandEntry& e) { return e.name == argv[1]; })) {
    std::cerr << "vhmmt: unknown command '" << argv[1] << "' (vhmmt --help lists the commands)\n";
    return 2;
  }
  try {
    app.parse(argc, const_cast<char**>(argv));
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);  // prints the message (or the help)
    return rc == 0 ? 0 : 2;      // a usage error is bad input, like a bad scenario
  }
  try {
    return action ? action() : 1;
  } catch (const vhmmt::ConfigError& e) {
    std::cerr << "vhmmt: configuration error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "vhmmt: error: " << e.what() << "\n";
    return 1;
  }
}

int main(int argc, char** argv) { return vhmmt::tools::runCli(argc, argv); }

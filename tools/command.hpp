// Subcommand registry of the vhmmt CLI. Each tools/cmd_*.cpp registers itself with
// VHMMT_COMMAND; vhmmt_main.cpp builds the CLI11 app from the registry, so adding a command is
// adding a file.
#pragma once

#include <CLI/CLI.hpp>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace vhmmt::tools {

/// Adds options to `sub` and returns the function that runs the command (exit code).
using CommandSetup = std::function<std::function<int()>(CLI::App& sub)>;

struct CommandEntry {
  std::string name, help;
  CommandSetup setup;
};

std::vector<CommandEntry>& commandRegistry();

/// The whole command line (vhmmt_main.cpp): parses argv, runs the command, maps errors to exit
/// codes (2 configuration error, 1 other error).
int runCli(int argc, const char* const* argv);

/// `vhmmt run CASE --out DIR --quiet` in this process (for the study runner's forked children).
inline int runCaseInProcess(const std::string& case_yaml, const std::string& out_dir) {
  const char* argv[] = {"vhmmt", "run", case_yaml.c_str(), "--out", out_dir.c_str(), "--quiet"};
  return runCli(6, argv);
}

/// This program's path, for commands that run other commands as subprocesses (vhmmt check,
/// vhmmt video). If the binary was rebuilt while running, the kernel marks the link
/// " (deleted)": the rebuilt file at the same path is used.
inline std::string selfExecutable() {
  std::string p = std::filesystem::read_symlink("/proc/self/exe").string();
  const std::string del = " (deleted)";
  if (p.size() > del.size() && p.compare(p.size() - del.size(), del.size(), del) == 0) p.resize(p.size() - del.size());
  return p;
}

struct CommandRegistrar {
  CommandRegistrar(const char* name, const char* help, CommandSetup setup) {
    commandRegistry().push_back({name, help, std::move(setup)});
  }
};

}  // namespace vhmmt::tools

#define VHMMT_COMMAND(name, help, setup) \
  static ::vhmmt::tools::CommandRegistrar vhmmt_cmd_registrar_##name(#name, help, setup)

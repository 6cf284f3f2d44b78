// vhmmt report DIR: (re)writes the tables, statistics, plots and HTML page of a study folder.
#include <iostream>

#include "study/report.hpp"
#include "tools/command.hpp"

namespace {

struct ReportOptions {
  std::string dir;
  bool no_plot = false, quiet = false;
};

std::function<int()> setupReport(CLI::App& app) {
  auto o = std::make_shared<ReportOptions>();
  app.add_option("dir", o->dir, "a `vhmmt study` output folder")->required()->check(CLI::ExistingDirectory);
  app.add_flag("--no-plot", o->no_plot, "no PNG plots (python3-matplotlib)");
  app.add_flag("--quiet,-q", o->quiet, "no summary line");
  app.footer("Writes DIR/results.csv, DIR/stats.json, DIR/report/*.{csv,md,png}, DIR/report.html and DIR/report.md "
             "from DIR/study.json and DIR/results/ (no case is run). Exit codes: 0 every case ok; 1 some case failed "
             "or has no result; 2 bad input (no such folder, no or an unreadable study.json, a `vhmmt tune` folder).");
  return [o]() {
    const std::string script = o->no_plot ? "" : std::string(VHMMT_SOURCE_DIR) + "/tools/plot_study.py";
    const auto t = vhmmt::study::writeReport(o->dir, script, o->quiet);
    if (!o->quiet)
      std::cerr << "vhmmt report: " << o->dir << "/report.html (" << t.failed << " failed, " << t.missing
                << " missing cases)\n";
    return t.missing > 0 || t.failed > 0 ? 1 : 0;
  };
}

}  // namespace

VHMMT_COMMAND(report, "write the tables, statistics and plots of a study folder", setupReport);

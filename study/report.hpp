// The study's results and report, from an output folder alone (DIR/study.json + DIR/results/):
//   DIR/results.csv, DIR/results.json   one row per case (deterministic: no wall times)
//   DIR/stats.json                      descriptives per condition, paired tests per comparison
//   DIR/report/TABLE.{csv,md}           the tables (the paper's Tables I, III, IV layouts)
//   DIR/report/paper_side_by_side.{csv,md}
//   DIR/report/*.png                    plots (tools/plot_study.py, python3-matplotlib)
//   DIR/report.html, DIR/report.md      everything on one page (PNGs embedded as base64)
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace vhmmt::study {

struct CaseRow {
  nlohmann::json meta;          ///< the manifest's case entry
  std::string status;           ///< ok | failed | missing
  std::string error;
  std::vector<double> values;   ///< one per measure (NaN: missing)
};

struct Collected {
  nlohmann::json manifest;
  std::vector<CaseRow> rows;  ///< in case order
  int missing = 0, failed = 0;
  std::vector<std::string> warnings;  ///< e.g. a measure that is no number in any ok case
};

/// DIR/study.json of a study (readManifest). @throws vhmmt::ConfigError when it is missing,
/// unreadable or a sweep's (`vhmmt tune`: its tables are table.csv).
nlohmann::json readStudyManifest(const std::string& dir);

/// Reads DIR/study.json and DIR/results/*.json. @throws vhmmt::ConfigError (readStudyManifest).
Collected collect(const std::string& dir);

/// Descriptives and paired comparisons (Holm over each measure's comparisons, per test).
nlohmann::json computeStats(const Collected& c);

struct ReportTiming {
  double collect_s = 0, stats_s = 0, tables_s = 0, plots_s = 0, html_s = 0;
  int missing = 0, failed = 0;
  bool plots_ok = false;
};

/// Writes results, stats, tables, plots and the HTML page. `plot_script` = tools/plot_study.py
/// ("" = no plots). Warnings (Collected::warnings) go to stderr.
ReportTiming writeReport(const std::string& dir, const std::string& plot_script, bool quiet);

/// Base64 of bytes (RFC 4648), for embedding PNGs.
std::string base64(const std::string& bytes);

}  // namespace vhmmt::study

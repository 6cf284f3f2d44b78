#include "study/report.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <stdexcept>

#include "comm/config.hpp"
#include "study/runner.hpp"
#include "study/stats.hpp"

namespace vhmmt::study {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

double secondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::string csvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string o = "\"";
  for (char c : s) o += c == '"' ? std::string("\"\"") : std::string(1, c == '\n' ? ' ' : c);
  return o + "\"";
}

std::string g(double v, const char* f = "%.6g") {
  if (!std::isfinite(v)) return "";
  char b[48];
  std::snprintf(b, sizeof(b), f, v);
  return b;
}

}  // namespace

std::string base64(const std::string& in) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const uint32_t v = (uint8_t(in[i]) << 16) | (uint8_t(in[i + 1]) << 8) | uint8_t(in[i + 2]);
    for (int s : {18, 12, 6, 0}) out += k[(v >> s) & 63];
  }
  if (i < in.size()) {
    uint32_t v = uint8_t(in[i]) << 16;
    if (i + 1 < in.size()) v |= uint8_t(in[i + 1]) << 8;
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += i + 1 < in.size() ? k[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

nlohmann::json readStudyManifest(const std::string& dir) {
  auto m = readManifest(dir);
  if (m["kind"] != "study")
    throw ConfigError(dir + ": is the output folder of " + m["kind"].get<std::string>() + " '" + m["name"].get<std::string>() +
                      "', not of a `vhmmt study` (its tables are table.csv)");
  return m;
}

namespace {

/// A warning for every measure that no ok case gives as a number.
void warnUnmeasured(Collected& c, const std::vector<nlohmann::json>& ok_summaries) {
  for (const auto& me : c.manifest["measures"]) {
    const std::string w = unmeasuredWarning(me["name"], me["path"], ok_summaries);
    if (!w.empty()) c.warnings.push_back(w);
  }
}

}  // namespace

Collected collect(const std::string& dir) {
  Collected c;
  c.manifest = readStudyManifest(dir);
  const auto& measures = c.manifest["measures"];
  std::vector<nlohmann::json> ok_summaries;
  for (const auto& m : c.manifest["cases"]) {
    CaseRow row;
    row.meta = m;
    const auto r = readResult((fs::path(dir) / "results" / (m["id"].get<std::string>() + ".json")).string());
    row.status = r.is_object() ? r["status"].get<std::string>() : "missing";
    row.error = r.is_object() ? r.value("error", "") : "";
    const nlohmann::json summary = r.is_object() && r.contains("summary") ? r["summary"] : nlohmann::json(nullptr);
    if (row.status == "ok") ok_summaries.push_back(summary);
    for (const auto& me : measures)
      row.values.push_back(row.status == "ok" ? jsonPathNumber(summary, me["path"].get<std::string>()) : std::nan(""));
    c.missing += row.status == "missing";
    c.failed += row.status == "failed";
    c.rows.push_back(std::move(row));
  }
  warnUnmeasured(c, ok_summaries);
  return c;
}

namespace {

/// (subject, repetition) -> value of measure k in condition `cond`.
std::map<std::pair<std::string, int>, double> byPair(const Collected& c, const std::string& cond, size_t k) {
  std::map<std::pair<std::string, int>, double> out;
  for (const auto& r : c.rows)
    if (r.meta["condition"] == cond) out[{r.meta["subject"].get<std::string>(), r.meta["repetition"].get<int>()}] = r.values[k];
  return out;
}

nlohmann::json describe(const std::vector<double>& v) {
  std::vector<double> ok;
  for (double x : v)
    if (std::isfinite(x)) ok.push_back(x);
  return {{"n", ok.size()}, {"missing", v.size() - ok.size()}, {"mean", num(mean(ok))}, {"sd", num(sampleSd(ok))}};
}

nlohmann::json comparisonJson(const PairedComparison& p) {
  return {{"n", p.n},
          {"mean_a", num(p.mean_a)}, {"sd_a", num(p.sd_a)}, {"mean_b", num(p.mean_b)}, {"sd_b", num(p.sd_b)},
          {"mean_diff", num(p.mean_diff)}, {"diff_ci", {num(p.diff_ci.lo), num(p.diff_ci.hi)}},
          {"d_z", num(p.d_z)}, {"d_z_ci", {num(p.d_z_ci.lo), num(p.d_z_ci.hi)}}, {"r_rb", num(p.r_rb)},
          {"t", num(p.t.t)}, {"df", num(p.t.df)}, {"p_t", num(p.t.p)},
          {"w", num(p.w.statistic)}, {"p_w", num(p.w.p)}, {"w_mode", p.w.mode}};
}

}  // namespace

nlohmann::json computeStats(const Collected& c) {
  nlohmann::json s;
  const auto& ms = c.manifest["measures"];
  s["cases"] = c.rows.size();
  s["failed"] = c.failed;
  s["missing"] = c.missing;
  for (size_t k = 0; k < ms.size(); ++k) {
    const std::string mname = ms[k]["name"];
    for (const auto& cond : c.manifest["conditions"]) {
      std::vector<double> v;
      for (const auto& r : c.rows)
        if (r.meta["condition"] == cond) v.push_back(r.values[k]);
      s["conditions"][cond.get<std::string>()][mname] = describe(v);
    }
    std::vector<double> pt, pw;
    nlohmann::json comps = nlohmann::json::array();
    for (const auto& cmp : c.manifest["comparisons"]) {
      const auto a = byPair(c, cmp["a"], k), b = byPair(c, cmp["b"], k);
      std::vector<double> va, vb;
      for (const auto& [key, x] : a)
        if (b.count(key)) va.push_back(x), vb.push_back(b.at(key));
      const auto p = comparePaired(va, vb);
      auto j = comparisonJson(p);
      j["comparison"] = cmp["name"];
      j["a"] = cmp["a"];
      j["b"] = cmp["b"];
      pt.push_back(p.t.p);
      pw.push_back(p.w.p);
      comps.push_back(j);
    }
    const auto ht = holm(pt), hw = holm(pw);
    for (size_t i = 0; i < comps.size(); ++i) comps[i]["p_t_holm"] = num(ht[i]), comps[i]["p_w_holm"] = num(hw[i]);
    s["comparisons"][mname] = comps;
  }
  return s;
}

namespace {

struct Table {
  std::string name, title;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};

std::string toCsv(const Table& t) {
  std::string o;
  auto line = [&](const std::vector<std::string>& r) {
    for (size_t i = 0; i < r.size(); ++i) o += (i ? "," : "") + csvField(r[i]);
    o += "\n";
  };
  line(t.header);
  for (const auto& r : t.rows) line(r);
  return o;
}

/// A Markdown table cell: `|` escaped, line breaks as spaces.
std::string mdCell(const std::string& s) {
  std::string o;
  for (char c : s) o += c == '|' ? std::string("\\|") : std::string(1, c == '\n' ? ' ' : c);
  return o;
}

std::string toMd(const Table& t) {
  std::string o = "**" + t.title + "**\n\n|";
  for (const auto& h : t.header) o += " " + mdCell(h) + " |";
  o += "\n|";
  for (size_t i = 0; i < t.header.size(); ++i) o += "---|";
  o += "\n";
  for (const auto& r : t.rows) {
    o += "|";
    for (const auto& x : r) o += " " + mdCell(x) + " |";
    o += "\n";
  }
  return o + "\n";
}

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) o += c == '<' ? "&lt;" : c == '>' ? "&gt;" : c == '&' ? "&amp;" : std::string(1, c);
  return o;
}

std::string toHtml(const Table& t) {
  std::string o = "<h2>" + esc(t.title) + "</h2>\n<table>\n<tr>";
  for (const auto& h : t.header) o += "<th>" + esc(h) + "</th>";
  o += "</tr>\n";
  for (const auto& r : t.rows) {
    o += "<tr>";
    for (const auto& x : r) o += "<td>" + esc(x) + "</td>";
    o += "</tr>\n";
  }
  return o + "</table>\n";
}

std::string pText(const nlohmann::json& p) {
  if (!p.is_number()) return "n/a";
  const double v = p.get<double>();
  return v < 0.001 ? "<0.001" : g(v, "%.3f");
}

std::string meanSd(const nlohmann::json& d) {
  if (!d.is_object() || !d["mean"].is_number()) return "n/a";
  return g(d["mean"].get<double>(), "%.3g") + " ± " + (d["sd"].is_number() ? g(d["sd"].get<double>(), "%.2g") : "n/a");
}

std::string ci(const nlohmann::json& v, const nlohmann::json& c) {
  if (!v.is_number()) return "n/a";
  auto f = [](const nlohmann::json& x) { return x.is_number() ? g(x.get<double>(), "%.3g") : std::string("n/a"); };
  return f(v) + " [" + f(c[0]) + ", " + f(c[1]) + "]";
}

std::string labelOf(const nlohmann::json& man, const std::string& m) {
  for (const auto& x : man["measures"])
    if (x["name"] == m) return x["label"];
  return m;
}

/// The paper's Table I layout: conditions x measures, then p-value rows per comparison.
Table tableConditions(const nlohmann::json& ts, const nlohmann::json& man, const nlohmann::json& st) {
  Table t{ts["name"], ts["title"], {"Condition"}, {}};
  for (const auto& m : ts["measures"]) t.header.push_back(labelOf(man, m));
  for (const auto& cond : man["conditions"]) {
    std::vector<std::string> r{cond};
    for (const auto& m : ts["measures"]) r.push_back(meanSd(st["conditions"][cond.get<std::string>()][m.get<std::string>()]));
    t.rows.push_back(r);
  }
  for (size_t i = 0; i < man["comparisons"].size(); ++i)
    for (const char* key : {"p_t_holm", "p_w_holm"}) {
      const auto& cmp = man["comparisons"][i];
      std::vector<std::string> r{std::string(key[2] == 't' ? "p (paired t, Holm) " : "p (Wilcoxon, Holm) ") +
                                 cmp["name"].get<std::string>()};
      for (const auto& m : ts["measures"]) r.push_back(pText(st["comparisons"][m.get<std::string>()][i][key]));
      t.rows.push_back(r);
    }
  return t;
}

/// The paper's Tables III/IV layout: one row per measure x comparison.
Table tableComparisons(const nlohmann::json& ts, const nlohmann::json& man, const nlohmann::json& st) {
  Table t{ts["name"], ts["title"],
          {"Measure", "Comparison", "a", "a: mean ± SD", "b", "b: mean ± SD", "b - a [95% CI]", "d_z [95% CI]", "r_rb",
           "p (t)", "p (W)", "p (t, Holm)", "p (W, Holm)", "n"},
          {}};
  for (const auto& m : ts["measures"])
    for (const auto& c : st["comparisons"][m.get<std::string>()]) {
      nlohmann::json da{{"mean", c["mean_a"]}, {"sd", c["sd_a"]}}, db{{"mean", c["mean_b"]}, {"sd", c["sd_b"]}};
      t.rows.push_back({labelOf(man, m), c["comparison"], c["a"], meanSd(da), c["b"], meanSd(db),
                        ci(c["mean_diff"], c["diff_ci"]), ci(c["d_z"], c["d_z_ci"]),
                        c["r_rb"].is_number() ? g(c["r_rb"].get<double>(), "%.2f") : "n/a", pText(c["p_t"]),
                        pText(c["p_w"]), pText(c["p_t_holm"]), pText(c["p_w_holm"]), std::to_string(c["n"].get<int>())});
    }
  return t;
}

int sign(double v) { return v > 0 ? 1 : v < 0 ? -1 : 0; }
const char* arrow(int s) { return s > 0 ? "b > a" : s < 0 ? "b < a" : "b = a"; }

/// Paper vs simulation: means per condition and, per comparison, the direction of the effect.
std::vector<Table> paperTables(const nlohmann::json& man, const nlohmann::json& st) {
  const auto& paper = man["paper"];
  Table a{"paper_conditions", "Paper vs simulation: mean ± SD per condition", {"Measure", "Condition", "paper", "simulated"}, {}};
  std::map<std::pair<std::string, std::string>, double> pmean;
  for (const auto& r : paper["conditions"]) {
    pmean[{r["condition"], r["measure"]}] = r["mean"];
    nlohmann::json d{{"mean", r["mean"]}, {"sd", r["sd"]}};
    a.rows.push_back({labelOf(man, r["measure"]), r["condition"], meanSd(d), meanSd(st["conditions"][r["condition"].get<std::string>()][r["measure"].get<std::string>()])});
  }
  Table b{"paper_side_by_side", "Paper vs simulation: effect direction and p-values per comparison",
          {"Measure", "Comparison", "paper a → b", "paper direction", "simulated a → b", "simulated direction", "agree", "paper p", "simulated p (W, Holm)", "simulated p (t, Holm)"}, {}};
  for (const auto& m : man["measures"]) {
    const std::string mn = m["name"];
    for (const auto& c : st["comparisons"][mn]) {
      const auto ia = pmean.find({c["a"], mn}), ib = pmean.find({c["b"], mn});
      std::string pp = "";
      for (const auto& r : paper["comparisons"])
        if (r["comparison"] == c["comparison"] && r["measure"] == mn) pp = r["p_text"].get<std::string>().empty() ? pText(r["p"]) : r["p_text"].get<std::string>();
      if ((ia == pmean.end() || ib == pmean.end()) && pp.empty()) continue;
      const bool have_paper = ia != pmean.end() && ib != pmean.end(), have_sim = c["mean_diff"].is_number();
      const int ps = have_paper ? sign(ib->second - ia->second) : 0, ss = have_sim ? sign(c["mean_diff"].get<double>()) : 0;
      b.rows.push_back({m["label"], c["comparison"], have_paper ? g(ia->second, "%.3g") + " → " + g(ib->second, "%.3g") : "n/a",
                        have_paper ? arrow(ps) : "n/a",
                        have_sim ? g(c["mean_a"].get<double>(), "%.3g") + " → " + g(c["mean_b"].get<double>(), "%.3g") : "n/a",
                        have_sim ? arrow(ss) : "n/a", have_paper && have_sim ? (ps == ss ? "yes" : "NO") : "n/a",
                        pp.empty() ? "n/a" : pp, pText(c["p_w_holm"]), pText(c["p_t_holm"])});
    }
  }
  return {a, b};
}

Table resultsTable(const Collected& c) {
  Table t{"results", "results", {"index", "id", "label", "subject", "repetition", "position", "condition", "x", "series", "status"}, {}};
  for (const auto& m : c.manifest["measures"]) t.header.push_back(m["name"]);
  t.header.push_back("error");
  auto text = [](const nlohmann::json& v) { return v.is_null() ? std::string() : v.is_string() ? v.get<std::string>() : g(v.get<double>(), "%.10g"); };
  for (const auto& r : c.rows) {
    std::vector<std::string> row{std::to_string(r.meta["index"].get<int>()), r.meta["id"], r.meta["label"], r.meta["subject"],
                                 std::to_string(r.meta["repetition"].get<int>()), std::to_string(r.meta["position"].get<int>()),
                                 r.meta["condition"], text(r.meta["x"]), text(r.meta["series"]), r.status};
    for (double v : r.values) row.push_back(g(v, "%.10g"));
    row.push_back(r.error.substr(0, 300));
    t.rows.push_back(row);
  }
  return t;
}

std::string readFile(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

/// DIR/report.html (PNGs embedded as base64) and DIR/report.md (PNGs linked).
void writePage(const fs::path& d, const std::string& name, std::string md, const std::vector<Table>& tables) {
  const fs::path rep = d / "report";
  const auto p0 = md.find("\n\n") + 2, p1 = md.find("\n\n", p0);
  std::string html = "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>vhmmt study " + esc(name) +
                     "</title>\n<style>body{font-family:sans-serif;max-width:1200px;margin:auto}table{border-collapse:"
                     "collapse;margin-bottom:1em}td,th{border:1px solid #999;padding:2px 6px;font-size:13px}"
                     "img{max-width:100%}</style></head><body>\n<h1>vhmmt study " + esc(name) + "</h1>\n<p>" +
                     esc(md.substr(p0, p1 - p0)) + "</p>\n";
  for (const auto& tb : tables) html += toHtml(tb);
  md += "\n";
  std::vector<fs::path> pngs;
  for (const auto& e : fs::directory_iterator(rep))
    if (e.path().extension() == ".png") pngs.push_back(e.path());
  std::sort(pngs.begin(), pngs.end());
  for (const auto& p : pngs) {
    html += "<h2>" + esc(p.stem().string()) + "</h2>\n<img alt=\"" + esc(p.stem().string()) + "\" src=\"data:image/png;base64," +
            base64(readFile(p)) + "\">\n";
    md += "![" + p.stem().string() + "](report/" + p.filename().string() + ")\n\n";
  }
  html += "</body></html>\n";
  writeAtomic((d / "report.html").string(), html);
  writeAtomic((d / "report.md").string(), md);
}

}  // namespace

ReportTiming writeReport(const std::string& dir, const std::string& plot_script, bool quiet) {
  ReportTiming tm;
  auto t = Clock::now();
  const Collected c = collect(dir);
  for (const auto& w : c.warnings) std::cerr << "vhmmt report: warning: " << w << "\n";
  tm.missing = c.missing;
  tm.failed = c.failed;
  tm.collect_s = secondsSince(t);
  t = Clock::now();
  const auto st = computeStats(c);
  tm.stats_s = secondsSince(t);
  t = Clock::now();
  const fs::path d(dir), rep = d / "report";
  fs::create_directories(rep);
  const Table res = resultsTable(c);
  writeAtomic((d / "results.csv").string(), toCsv(res));
  writeAtomic((d / "stats.json").string(), st.dump(1) + "\n");
  std::vector<Table> tables;
  for (const auto& ts : c.manifest["tables"])
    tables.push_back(ts["layout"] == "conditions" ? tableConditions(ts, c.manifest, st) : tableComparisons(ts, c.manifest, st));
  if (c.manifest["paper"].is_object())
    for (auto& p : paperTables(c.manifest, st)) tables.push_back(p);
  std::string md = "# Study " + c.manifest["name"].get<std::string>() + "\n\n" + std::to_string(c.rows.size()) + " cases, " +
                   std::to_string(c.failed) + " failed, " + std::to_string(c.missing) + " without a result. " +
                   "a = reference condition, b = compared condition; differences are b - a; d_z = Cohen's d of the " +
                   "paired differences (95% CI from the noncentral t); r_rb = matched-pairs rank-biserial " +
                   "correlation; Holm over each measure's comparisons.\n\n";
  for (const auto& tb : tables) {
    writeAtomic((rep / (tb.name + ".csv")).string(), toCsv(tb));
    writeAtomic((rep / (tb.name + ".md")).string(), toMd(tb));
    md += toMd(tb);
  }
  tm.tables_s = secondsSince(t);
  t = Clock::now();
  if (!plot_script.empty()) {  // a child that dies with this process
    tm.plots_ok = runChild({"/usr/bin/python3", plot_script, dir}) == 0;
    if (!tm.plots_ok && !quiet) std::cerr << "vhmmt report: plotting failed (python3-matplotlib?): python3 " << plot_script << " " << dir << "\n";
  }
  tm.plots_s = secondsSince(t);
  t = Clock::now();
  writePage(d, c.manifest["name"], md, tables);
  tm.html_s = secondsSince(t);
  return tm;
}

}  // namespace vhmmt::study

// aggregateTune(): per-case and per-point tables of a `vhmmt tune` output folder.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "study/runner.hpp"
#include "study/tune.hpp"

namespace vhmmt::study {
namespace fs = std::filesystem;

namespace {

/// One case's record (DIR/results/ID.json) as the tables see it.
struct CaseResult {
  std::string status = "missing";  ///< ok | reflex | failed | missing
  int exit_code = -1;
  std::string error;
  nlohmann::json summary;  ///< null unless the case counts as data (ok or reflex)
};

CaseResult readResult(const std::string& out_dir, const Case& c) {
  CaseResult r;
  std::ifstream f(fs::path(out_dir) / "results" / (c.id + ".json"));
  if (!f) return r;
  const auto j = nlohmann::json::parse(f, nullptr, false);
  if (!j.is_object()) return r;
  r.exit_code = j.value("exit_code", -1);
  r.error = j.value("error", "");
  const bool has_summary = j.contains("summary") && j["summary"].is_object();
  // `vhmmt run` exits 3 when the robot stopped (reflex) after writing its summary: a data point
  if (j.value("status", "") == "ok") r.status = "ok";
  else r.status = has_summary && r.exit_code == 3 ? "reflex" : "failed";
  if (r.status != "failed" && has_summary) r.summary = j["summary"];
  return r;
}

std::string num(double v) {
  if (!std::isfinite(v)) return "";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

nlohmann::json jnum(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

std::string csvText(const nlohmann::json& v) {
  if (v.is_number()) return num(v.get<double>());
  std::string s = v.is_string() ? v.get<std::string>() : v.dump();
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char ch : s) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return q + "\"";
}

void writeCaseTables(const Tune& t, const std::vector<CaseResult>& res, const std::string& out_dir) {
  std::ostringstream csv;
  csv << "case,id,point,seed,status,exit_code";
  for (const auto& m : t.spec.metrics) csv << "," << m.name;
  for (const auto& f : t.spec.grid) csv << "," << f.key;
  csv << "\n";
  nlohmann::json js = nlohmann::json::array();
  for (size_t i = 0; i < res.size(); ++i) {
    const Case& c = t.study.cases[i];
    const TunePoint& p = t.points[t.case_point[i]];
    csv << c.label << "," << c.id << "," << p.label << "," << t.case_seed[i] << "," << res[i].status << "," << res[i].exit_code;
    nlohmann::json row{{"case", c.label}, {"id", c.id}, {"point", p.label}, {"variant", p.variant},
                       {"seed", t.case_seed[i]}, {"status", res[i].status}, {"exit_code", res[i].exit_code},
                       {"run_dir", (fs::path(out_dir) / "runs" / c.id).string()}};
    if (res[i].status == "failed") row["error"] = res[i].error;
    if (res[i].summary.is_object())  // the summary's own top-level numbers and strings (not its name: `case` is)
      for (const auto& kv : res[i].summary.items())
        if (kv.value().is_primitive() && !row.contains(kv.key()) && kv.key() != "name") row[kv.key()] = kv.value();
    for (const auto& m : t.spec.metrics) {
      const double v = res[i].summary.is_object() ? jsonPathNumber(res[i].summary, m.path) : std::nan("");
      csv << "," << num(v);
      row["metrics"][m.name] = jnum(v);
    }
    for (const auto& [k, v] : p.params) {
      csv << "," << csvText(v);
      row["params"][k] = v;
    }
    csv << "\n";
    js.push_back(row);
  }
  writeAtomic((fs::path(out_dir) / "results.csv").string(), csv.str());
  writeAtomic((fs::path(out_dir) / "results.json").string(), js.dump(2) + "\n");
}

/// One point's row of table.json: counts and, per metric, mean / CI / SD / n over its cases.
nlohmann::json pointRow(const Tune& t, const TunePoint& p, const std::vector<CaseResult>& res) {
  nlohmann::json row{{"point", p.label}, {"index", p.index}, {"variant", p.variant}, {"params", nlohmann::json::object()}};
  for (const auto& [k, v] : p.params) row["params"][k] = v;
  int cases = 0, ok = 0, reflex = 0, failed = 0, missing = 0;
  nlohmann::json seeds = nlohmann::json::array();
  for (size_t i = 0; i < res.size(); ++i) {
    if (t.case_point[i] != p.index) continue;
    ++cases;
    seeds.push_back(t.case_seed[i]);
    const std::string& st = res[i].status;
    (st == "ok" ? ok : st == "reflex" ? reflex : st == "failed" ? failed : missing)++;
  }
  row["seeds"] = seeds;
  row["cases"] = cases, row["ok"] = ok, row["reflex"] = reflex, row["failed"] = failed, row["missing"] = missing;
  for (const auto& m : t.spec.metrics) {
    std::vector<double> v;
    for (size_t i = 0; i < res.size(); ++i)
      if (t.case_point[i] == p.index && res[i].summary.is_object()) v.push_back(jsonPathNumber(res[i].summary, m.path));
    const MeanCi s = meanCi(v, t.spec.confidence);
    row["metrics"][m.name] = {{"mean", jnum(s.mean)}, {"ci_lo", jnum(s.lo)}, {"ci_hi", jnum(s.hi)}, {"sd", jnum(s.sd)}, {"n", s.n}};
  }
  return row;
}

double metricMean(const nlohmann::json& row, const std::string& m) {
  const auto& v = row["metrics"][m]["mean"];
  return v.is_number() ? v.get<double>() : std::nan("");
}

const TuneMetric* findMetric(const TuneSpec& s, const std::string& name) {
  for (const auto& m : s.metrics)
    if (m.name == name) return &m;
  return nullptr;
}

void markPareto(const TuneSpec& s, nlohmann::json& rows) {
  const TuneMetric *mx = findMetric(s, s.pareto_x), *my = findMetric(s, s.pareto_y);
  if (!mx || !my) return;
  std::vector<std::pair<double, double>> pts;
  for (const auto& r : rows) pts.emplace_back(metricMean(r, mx->name), metricMean(r, my->name));
  const auto front = paretoFront(pts, mx->minimize, my->minimize);
  for (size_t i = 0; i < rows.size(); ++i) rows[i]["pareto"] = static_cast<bool>(front[i]);
}

std::string tableCsv(const TuneSpec& s, const nlohmann::json& rows) {
  std::ostringstream csv;
  csv << "point,variant";
  for (const auto& f : s.grid) csv << "," << f.key;
  csv << ",cases,ok,reflex,failed,missing";
  for (const auto& m : s.metrics)
    for (const char* k : {"mean", "ci_lo", "ci_hi", "sd", "n"}) csv << "," << m.name << "_" << k;
  csv << ",pareto\n";
  for (const auto& r : rows) {
    csv << r["point"].get<std::string>() << "," << r["variant"].get<std::string>();
    for (const auto& f : s.grid) csv << "," << csvText(r["params"][f.key]);
    for (const char* k : {"cases", "ok", "reflex", "failed", "missing"}) csv << "," << r[k].get<int>();
    for (const auto& m : s.metrics)
      for (const char* k : {"mean", "ci_lo", "ci_hi", "sd", "n"}) {
        const auto& v = r["metrics"][m.name][k];
        csv << "," << (v.is_number() ? num(v.get<double>()) : "");
      }
    csv << "," << (r.value("pareto", false) ? 1 : 0) << "\n";
  }
  return csv.str();
}

/// A warning (on stderr, and in table.json) for every metric no case gives as a number.
nlohmann::json unmeasuredMetrics(const Tune& t, const std::vector<CaseResult>& res) {
  std::vector<nlohmann::json> summaries;
  for (const auto& r : res)
    if (r.summary.is_object()) summaries.push_back(r.summary);
  nlohmann::json out = nlohmann::json::array();
  for (const auto& m : t.spec.metrics) {
    const std::string w = unmeasuredWarning(m.name, m.path, summaries);
    if (w.empty()) continue;
    std::cerr << "vhmmt tune: warning: " << w << "\n";
    out.push_back(w);
  }
  return out;
}

}  // namespace

nlohmann::json aggregateTune(const Tune& t, const std::string& out_dir) {
  std::vector<CaseResult> res;
  for (const auto& c : t.study.cases) res.push_back(readResult(out_dir, c));
  writeCaseTables(t, res, out_dir);
  const TuneSpec& s = t.spec;
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& p : t.points) rows.push_back(pointRow(t, p, res));
  markPareto(s, rows);
  nlohmann::json j{{"format", "vhmmt-tune-1"}, {"name", s.name}, {"source", s.source}, {"base", s.base},
                   {"confidence", s.confidence}, {"seeds", s.seeds}, {"digest", t.study.digest}};
  for (const auto& f : s.grid) {
    nlohmann::json vals = nlohmann::json::array();
    for (const auto& p : t.points)
      for (const auto& [k, v] : p.params)
        if (k == f.key && std::find(vals.begin(), vals.end(), v) == vals.end()) vals.push_back(v);
    j["grid"].push_back({{"key", f.key}, {"values", vals}});
  }
  if (!j.contains("grid")) j["grid"] = nlohmann::json::array();
  for (const auto& m : s.metrics)
    j["metrics"].push_back({{"name", m.name}, {"path", m.path}, {"label", m.label}, {"goal", m.minimize ? "min" : "max"}});
  j["heatmap"] = {{"x", s.heat_x}, {"y", s.heat_y}};
  j["pareto"] = {{"x", s.pareto_x}, {"y", s.pareto_y}};
  j["points"] = rows;
  j["warnings"] = unmeasuredMetrics(t, res);
  writeAtomic((fs::path(out_dir) / "table.csv").string(), tableCsv(s, rows));
  writeAtomic((fs::path(out_dir) / "table.json").string(), j.dump(2) + "\n");
  return j;
}

}  // namespace vhmmt::study

#include "regress/golden.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "comm/config.hpp"
#include "regress/probes.hpp"
#include "chain/output.hpp"

namespace vhmmt::regress {
namespace fs = std::filesystem;

namespace {

[[noreturn]] void bad(const std::string& file, const std::string& key, const std::string& what) {
  throw ConfigError(file + ": key '" + key + "': " + what);
}

double number(const nlohmann::json& m, const char* key, double def, const std::string& file, const std::string& at) {
  if (!m.contains(key)) return def;
  const auto& v = m[key];
  if (!v.is_number() || !std::isfinite(v.get<double>()) || v.get<double>() < 0)
    bad(file, at + "." + key, "expected a finite number >= 0, got " + v.dump());
  return v.get<double>();
}

Metric parseMetric(const nlohmann::json& m, const std::string& file, size_t i) {
  const std::string at = "metrics[" + std::to_string(i) + "]";
  if (!m.is_object()) bad(file, at, "expected an object, got " + m.dump());
  for (auto it = m.begin(); it != m.end(); ++it)
    if (it.key() != "name" && it.key() != "path" && it.key() != "golden" && it.key() != "rel_tol" &&
        it.key() != "abs_tol" && it.key() != "note")
      bad(file, at + "." + it.key(), "unknown key (known: name, path, golden, rel_tol, abs_tol, note)");
  Metric r;
  if (!m.contains("name") || !m["name"].is_string() || m["name"].get<std::string>().empty())
    bad(file, at + ".name", "is required (a non-empty string)");
  r.name = m["name"];
  r.path = m.value("path", r.name);
  if (m.contains("golden") && !m["golden"].is_null()) {
    if (!m["golden"].is_number()) bad(file, at + ".golden", "expected a number or null, got " + m["golden"].dump());
    r.golden = m["golden"].get<double>();
  }
  r.rel_tol = number(m, "rel_tol", 0.0, file, at);
  r.abs_tol = number(m, "abs_tol", 0.0, file, at);
  if (r.rel_tol == 0 && r.abs_tol == 0) bad(file, at, "needs rel_tol or abs_tol > 0 (metric '" + r.name + "')");
  return r;
}

nlohmann::json readJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot be read");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw ConfigError(path + ": not valid JSON: " + e.what());
  }
}

}  // namespace

RegressionCase loadCase(const std::string& dir) {
  RegressionCase c;
  c.dir = dir;
  c.name = fs::path(dir).filename().string();
  c.scenario_path = (fs::path(dir) / "scenario.yaml").string();
  c.golden_path = (fs::path(dir) / "golden.json").string();
  if (!fs::exists(c.scenario_path)) throw ConfigError(c.scenario_path + ": missing (every case needs scenario.yaml)");
  c.golden_json = readJson(c.golden_path);
  const auto& g = c.golden_json;
  if (!g.is_object()) bad(c.golden_path, "", "expected a JSON object");
  for (auto it = g.begin(); it != g.end(); ++it)
    if (it.key() != "description" && it.key() != "probe" && it.key() != "metrics")
      bad(c.golden_path, it.key(), "unknown key (known: description, probe, metrics)");
  if (g.contains("probe")) {
    if (!g["probe"].is_string()) bad(c.golden_path, "probe", "expected a string, got " + g["probe"].dump());
    c.probe = g["probe"];
    const auto names = probeNames();
    if (std::find(names.begin(), names.end(), c.probe) == names.end())
      bad(c.golden_path, "probe", "unknown probe '" + c.probe + "'");
  }
  if (!g.contains("metrics") || !g["metrics"].is_array() || g["metrics"].empty())
    bad(c.golden_path, "metrics", "is required (a non-empty list)");
  for (size_t i = 0; i < g["metrics"].size(); ++i) {
    c.metrics.push_back(parseMetric(g["metrics"][i], c.golden_path, i));
    for (size_t k = 0; k + 1 < c.metrics.size(); ++k)
      if (c.metrics[k].name == c.metrics.back().name)
        bad(c.golden_path, "metrics[" + std::to_string(i) + "].name", "duplicate '" + c.metrics.back().name + "'");
  }
  return c;
}

std::vector<RegressionCase> discoverCases(const std::string& root, const std::string& only) {
  if (!fs::is_directory(root)) throw ConfigError(root + ": not a folder of regression cases");
  std::vector<std::string> dirs;
  for (const auto& e : fs::directory_iterator(root))
    if (e.is_directory() && fs::exists(e.path() / "golden.json")) dirs.push_back(e.path().string());
  std::sort(dirs.begin(), dirs.end());
  std::vector<std::string> wanted;
  std::stringstream ss(only);
  for (std::string w; std::getline(ss, w, ',');)
    if (!w.empty()) wanted.push_back(w);
  std::vector<RegressionCase> out;
  for (const auto& d : dirs) {
    const std::string name = fs::path(d).filename().string();
    if (wanted.empty() || std::find(wanted.begin(), wanted.end(), name) != wanted.end()) out.push_back(loadCase(d));
  }
  for (const auto& w : wanted)
    if (std::none_of(out.begin(), out.end(), [&](const RegressionCase& c) { return c.name == w; }))
      throw ConfigError(root + ": no regression case '" + w + "' (option --only)");
  if (out.empty()) throw ConfigError(root + ": no regression case (folders with golden.json)");
  return out;
}

std::optional<double> lookup(const nlohmann::json& j, const std::string& path) {
  const nlohmann::json* n = &j;
  std::stringstream ss(path);
  for (std::string part; std::getline(ss, part, '.');) {
    if (n->is_object() && n->contains(part)) {
      n = &(*n)[part];
    } else if (n->is_array() && !part.empty() && std::all_of(part.begin(), part.end(), ::isdigit) &&
               std::stoul(part) < n->size()) {
      n = &(*n)[std::stoul(part)];
    } else {
      return std::nullopt;
    }
  }
  if (n->is_boolean()) return n->get<bool>() ? 1.0 : 0.0;
  if (n->is_number()) return n->get<double>();
  return std::nullopt;
}

std::vector<MetricResult> compare(const RegressionCase& c, const nlohmann::json& summary) {
  std::vector<MetricResult> out;
  for (const auto& m : c.metrics) {
    MetricResult r{m, lookup(summary, m.path), false};
    r.pass = r.now && m.golden && std::abs(*r.now - *m.golden) <= m.tolerance();
    out.push_back(r);
  }
  return out;
}

std::vector<std::string> unmeasured(const RegressionCase& c, const std::vector<MetricResult>& results) {
  std::vector<std::string> out;
  for (const auto& r : results)
    if (!r.now) out.push_back(c.name + "/" + r.metric.name + " (path '" + r.metric.path + "')");
  return out;
}

std::vector<std::string> updateGolden(const RegressionCase& c, const std::vector<MetricResult>& results) {
  nlohmann::json g = c.golden_json;
  std::vector<std::string> changed;
  for (size_t i = 0; i < results.size(); ++i) {
    const auto& r = results[i];
    if (!r.now) continue;
    const bool same = r.metric.golden && *r.metric.golden == *r.now;
    if (!same) {
      std::ostringstream os;
      os.precision(8);
      os << c.name << "/" << r.metric.name << ": ";
      if (r.metric.golden) os << *r.metric.golden; else os << "(none)";
      os << " -> " << *r.now;
      changed.push_back(os.str());
    }
    g["metrics"][i]["golden"] = *r.now;
  }
  chain::writeFileAtomic(c.golden_path, g.dump(2) + "\n");
  return changed;
}

}  // namespace vhmmt::regress

#include "study/tune.hpp"

#include <algorithm>
#include <boost/math/distributions/students_t.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "comm/config.hpp"
#include "study/runner.hpp"
#include "study/stats.hpp"

namespace vhmmt::study {
namespace fs = std::filesystem;

// ---------------------------------------------------------------- loading

namespace {

bool dottedKeyOk(const std::string& k) {
  if (k.empty() || k.front() == '.' || k.back() == '.' || k.find("..") != std::string::npos) return false;
  return std::all_of(k.begin(), k.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.'; });
}

bool nameOk(const std::string& k) { return dottedKeyOk(k) && k.find('.') == std::string::npos; }

std::string dottedKey(const Config& c, const std::string& key) {
  const std::string v = c.requireString(key);
  if (!dottedKeyOk(v)) c.fail(key, "'" + v + "' is not a dotted scenario key (letters, digits, _ and .)");
  return v;
}

/// `set`: a map of scenario keys (dotted, or nested maps as in a scenario) to values.
YAML::Node readSet(const Config& e) {
  if (!e.has("set")) return YAML::Node(YAML::NodeType::Map);
  const YAML::Node set = e.opaque("set");
  if (set.IsNull()) return YAML::Node(YAML::NodeType::Map);
  if (!set.IsMap()) e.fail("set", "must be a map of scenario keys to values");
  for (const auto& kv : set) {
    const std::string key = kv.first.as<std::string>();
    if (!dottedKeyOk(key)) e.fail("set", "'" + key + "' is not a scenario key");
    if (!kv.second.IsDefined() || kv.second.IsNull()) e.fail("set." + key, "needs a value");
  }
  return YAML::Clone(set);
}

void readVariants(const Config& c, TuneSpec& s) {
  std::set<std::string> names;
  for (const Config& v : c.child("variants").elements()) {
    TuneVariant x;
    x.name = v.requireString("name");
    if (!nameOk(x.name)) v.fail("name", "'" + x.name + "': use letters, digits and _");
    if (!names.insert(x.name).second) v.fail("name", "variant '" + x.name + "' is listed twice");
    x.set = readSet(v);
    v.finish();
    s.variants.push_back(x);
  }
}

void readGrid(const Config& c, TuneSpec& s) {
  std::set<std::string> keys;
  for (const Config& g : c.child("grid").elements()) {
    TuneFactor f;
    f.key = dottedKey(g, "key");
    if (!keys.insert(f.key).second) g.fail("key", "'" + f.key + "' is a factor twice");
    if (f.key == s.seed_key) g.fail("key", "'" + f.key + "' is the seed key: use `seeds` or `repetitions`");
    const YAML::Node values = g.has("values") ? g.opaque("values") : YAML::Node();
    if (!values.IsSequence() || values.size() == 0) g.fail("values", "needs a non-empty list of values");
    for (const auto& x : values) f.values.push_back(YAML::Clone(x));
    g.finish();
    s.grid.push_back(f);
  }
}

void readSeeds(const Config& c, TuneSpec& s) {
  if (c.has("seeds") && c.has("repetitions")) c.fail("repetitions", "give either seeds or repetitions, not both");
  if (c.has("repetitions")) {
    const int64_t n = c.getInt("repetitions", 1, 1, 1000);
    for (int64_t i = 1; i <= n; ++i) s.seeds.push_back(i);
  }
  if (!c.has("seeds")) return;
  const YAML::Node seeds = c.opaque("seeds");
  if (!seeds.IsSequence() || seeds.size() == 0) c.fail("seeds", "needs a non-empty list of integer seeds");
  std::set<int64_t> seen;
  for (const auto& x : seeds) {
    int64_t v = -1;
    if (!x.IsScalar() || !YAML::convert<int64_t>::decode(x, v) || v < 0)
      c.fail("seeds", "'" + (x.IsScalar() ? x.Scalar() : std::string("?")) + "' is not an integer >= 0");
    if (!seen.insert(v).second) c.fail("seeds", "seed " + std::to_string(v) + " is listed twice");
    s.seeds.push_back(v);
  }
}

void readMetrics(const Config& c, TuneSpec& s) {
  std::set<std::string> names;
  for (const Config& m : c.child("metrics").elements()) {
    TuneMetric x;
    x.name = m.requireString("name");
    if (!nameOk(x.name)) m.fail("name", "'" + x.name + "': use letters, digits and _");
    if (!names.insert(x.name).second) m.fail("name", "metric '" + x.name + "' is listed twice");
    x.path = m.getString("path", x.name);
    if (!dottedKeyOk(x.path)) m.fail("path", "'" + x.path + "' is not a dotted summary.json path");
    x.label = m.getString("label", x.name);
    x.minimize = m.getEnum("goal", x.minimize ? "min" : "max", {"min", "max"}) == "min";
    m.finish();
    s.metrics.push_back(x);
  }
}

/// The metrics when the sweep file lists none: the follower's tracking and forces.
std::vector<TuneMetric> defaultMetrics(bool teleop) {
  if (teleop)
    return {{"command_tracking_rms_m", "command_tracking_rms_m", "follower tracking of the commanded pose, RMS (m)", true},
            {"max_contact_force_n", "max_contact_force_n", "peak contact force (N)", true},
            {"haptic_force_max_n", "haptic_force_max_n", "peak haptic force at the expert (N)", true},
            {"goals_rejected", "goals_rejected", "goals rejected by the follower", true}};
  return {{"tracking_rms_m", "tracking_rms_m", "probe tracking RMS (m)", true},
          {"tracking_rms_tangential_m", "tracking_rms_tangential_m", "tangential tracking RMS in contact (m)", true},
          {"final_drift_m", "final_drift_m", "final tangential drift (m)", true},
          {"max_contact_force_n", "max_contact_force_n", "peak contact force (N)", true}};
}

bool hasMetric(const TuneSpec& s, const std::string& n) {
  return std::any_of(s.metrics.begin(), s.metrics.end(), [&](const TuneMetric& m) { return m.name == n; });
}

void readPlots(const Config& c, TuneSpec& s) {
  const Config h = c.child("heatmap");
  s.heat_x = h.getString("x", s.grid.empty() ? "" : s.grid[0].key);
  s.heat_y = h.getString("y", s.grid.size() < 2 ? "" : s.grid[1].key);
  for (const char* k : {"x", "y"}) {
    const std::string v = std::string(k) == "x" ? s.heat_x : s.heat_y;
    const bool ok = v.empty() || std::any_of(s.grid.begin(), s.grid.end(), [&](const TuneFactor& f) { return f.key == v; });
    if (!ok) h.fail(k, "'" + v + "' is not a grid key");
  }
  if (!s.heat_x.empty() && s.heat_x == s.heat_y) h.fail("y", "'" + s.heat_y + "' is the x factor too");
  h.finish();
  const Config p = c.child("pareto");
  const std::string def_y = hasMetric(s, "max_contact_force_n") && s.metrics[0].name != "max_contact_force_n"
                                ? "max_contact_force_n" : (s.metrics.size() > 1 ? s.metrics[1].name : "");
  s.pareto_x = p.getString("x", s.metrics[0].name);
  s.pareto_y = p.getString("y", def_y);
  if (!hasMetric(s, s.pareto_x)) p.fail("x", "'" + s.pareto_x + "' is not a metric name");
  if (!s.pareto_y.empty() && !hasMetric(s, s.pareto_y)) p.fail("y", "'" + s.pareto_y + "' is not a metric name");
  if (s.pareto_x == s.pareto_y) p.fail("y", "'" + s.pareto_y + "' is the x metric too");
  p.finish();
}

}  // namespace

TuneSpec loadTune(const std::string& path) {
  const Config c = Config::load(path);
  c.documentedIn("scenarios/tuning/README.md");
  TuneSpec s;
  s.source = path;
  s.name = c.getString("name", fs::path(path).stem().string());
  if (!nameOk(s.name)) c.fail("name", "'" + s.name + "': use letters, digits and _");
  s.base = c.getPath("base", "");
  if (s.base.empty()) c.fail("base", "is required (the scenario every case starts from)");
  s.set = readSet(c);
  if (c.has("seed_key")) s.seed_key = dottedKey(c, "seed_key");
  readVariants(c, s);
  readGrid(c, s);
  readSeeds(c, s);
  readMetrics(c, s);
  if (s.metrics.empty()) s.metrics = defaultMetrics(loadBaseScenario(s.source, s.base)["teleop"].IsDefined());
  s.confidence = c.getDouble("confidence", s.confidence, 0.5, 0.999);
  readPlots(c, s);
  c.finish();
  return s;
}

// ---------------------------------------------------------------- expansion

namespace {

/// Applies `set` (dotted keys, or nested maps merged key by key) to `root`.
void applySet(YAML::Node& root, const std::string& prefix, const YAML::Node& set) {
  for (const auto& kv : set) {
    const std::string key = prefix.empty() ? kv.first.as<std::string>() : prefix + "." + kv.first.as<std::string>();
    if (kv.second.IsMap() && kv.second.size() > 0) applySet(root, key, kv.second);
    else setDotted(root, key, kv.second);
  }
}

/// Model paths in the base are relative to the base's folder: absolute, so that cases can live anywhere.
void absoluteModelPaths(YAML::Node& sc, const std::string& base_path) {
  if (!sc["models"].IsMap()) return;
  const fs::path dir = fs::absolute(fs::path(base_path)).parent_path();
  for (const char* key : {"urdf", "phantom"}) {
    if (!sc["models"][key].IsDefined() || !sc["models"][key].IsScalar()) continue;
    const fs::path p(sc["models"][key].as<std::string>());
    if (p.is_relative() && fs::exists(dir / p)) sc["models"][key] = (dir / p).lexically_normal().string();
  }
}

std::string valueText(const YAML::Node& n) {
  if (n.IsScalar()) return n.Scalar();
  YAML::Emitter e;
  e << YAML::Flow << n;
  return e.c_str();
}

nlohmann::json valueJson(const YAML::Node& n) {
  double d;
  if (n.IsScalar() && YAML::convert<double>::decode(n, d)) return d;
  return valueText(n);
}

std::string safeName(std::string s) {
  for (char& ch : s)
    if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '-' && ch != '_' && ch != '.') ch = '_';
  return s;
}

/// Every combination of the grid (first factor fastest), as value indices.
std::vector<std::vector<size_t>> gridCombinations(const std::vector<TuneFactor>& grid) {
  std::vector<std::vector<size_t>> out;
  std::vector<size_t> idx(grid.size(), 0);
  while (true) {
    out.push_back(idx);
    size_t k = 0;
    while (k < grid.size() && ++idx[k] == grid[k].values.size()) idx[k++] = 0;
    if (k == grid.size()) return out;
  }
}

/// The study-side description of a sweep: one "condition" per point, the metrics as measures.
StudySpec studySpecOf(const TuneSpec& s, const std::vector<TunePoint>& points) {
  StudySpec st;
  st.kind = "tune";
  st.source = s.source;
  st.name = s.name;
  st.base = s.base;
  for (const auto& p : points) st.conditions.push_back({p.label, YAML::Node()});
  for (const auto& m : s.metrics) st.measures.push_back({m.name, m.path, m.label});
  st.plot_x = s.heat_x;
  st.plot_series = s.heat_y;
  return st;
}

}  // namespace

namespace {

/// Adds the cases of one point (one per seed) to `t`.
void addCases(Tune& t, const TunePoint& p, const YAML::Node& scenario, std::map<std::string, std::string>& seen) {
  const TuneSpec& s = t.spec;
  const size_t n = std::max<size_t>(1, s.seeds.size());
  for (size_t k = 0; k < n; ++k) {
    YAML::Node sc = YAML::Clone(scenario);
    int64_t seed = sc["seed"].IsScalar() ? sc["seed"].as<int64_t>(1) : 1;
    if (!s.seeds.empty()) {
      seed = s.seeds[k];
      setDotted(sc, s.seed_key, YAML::Node(std::to_string(seed)));
    }
    Case c;
    c.index = static_cast<int>(t.study.cases.size());
    c.repetition = static_cast<int>(k);
    c.condition = p.label;
    c.label = s.seeds.empty() ? p.label : p.label + "_s" + std::to_string(seed);
    sc.remove("name");
    c.id = hex16(fnv1a64(canonicalText(sc)));  // the label (`name`) is not part of the id
    auto [it, fresh] = seen.emplace(canonicalText(sc, true), c.label);
    if (!fresh) throw ConfigError(s.source + ": cases '" + it->second + "' and '" + c.label + "' resolve to the same scenario");
    sc["name"] = s.name + "_" + c.label;
    YAML::Emitter e;
    e << sortedClone(sc);
    c.yaml = "# vhmmt tune " + s.name + ", case " + c.label + " (id " + c.id + ")\n" + e.c_str() + "\n";
    c.x_values = {{"x", nullptr}, {"series", nullptr}};  // the manifest reads both
    for (const auto& [key, v] : p.params) {
      if (key == s.heat_x) c.x_values["x"] = v;
      if (key == s.heat_y) c.x_values["series"] = v;
    }
    t.study.cases.push_back(std::move(c));
    t.case_point.push_back(p.index);
    t.case_seed.push_back(seed);
  }
}

}  // namespace

Tune expandTune(const TuneSpec& spec) {
  Tune t;
  t.spec = spec;
  YAML::Node base = loadBaseScenario(spec.source, spec.base);
  absoluteModelPaths(base, spec.base);
  applySet(base, "", spec.set);
  std::vector<TuneVariant> variants = spec.variants;
  if (variants.empty()) variants.push_back({"base", YAML::Node(YAML::NodeType::Map)});
  std::map<std::string, std::string> seen;
  for (const auto& v : variants)
    for (const auto& idx : gridCombinations(spec.grid)) {
      TunePoint p;
      p.index = static_cast<int>(t.points.size());
      p.variant = v.name;
      p.label = v.name;
      YAML::Node sc = YAML::Clone(base);
      applySet(sc, "", v.set);
      for (size_t k = 0; k < spec.grid.size(); ++k) {
        const TuneFactor& f = spec.grid[k];
        setDotted(sc, f.key, f.values[idx[k]]);
        p.params.emplace_back(f.key, valueJson(f.values[idx[k]]));
        p.label += "__" + f.key.substr(f.key.rfind('.') + 1) + "=" + valueText(f.values[idx[k]]);
      }
      p.label = safeName(p.label);
      addCases(t, p, sc, seen);
      t.points.push_back(p);
    }
  t.study.spec = studySpecOf(spec, t.points);
  std::string all;
  for (const auto& c : t.study.cases) all += c.id;
  t.study.digest = hex16(fnv1a64(all));
  return t;
}

// ---------------------------------------------------------------- statistics

MeanCi meanCi(const std::vector<double>& v, double conf) {
  std::vector<double> x;
  for (double e : v)
    if (std::isfinite(e)) x.push_back(e);
  MeanCi r;
  r.n = static_cast<int>(x.size());
  r.mean = x.empty() ? std::nan("") : mean(x);
  r.sd = r.lo = r.hi = std::nan("");
  if (r.n < 2) return r;
  r.sd = sampleSd(x);
  const double q = boost::math::quantile(boost::math::students_t(r.n - 1.0), 0.5 + conf / 2.0);
  const double h = q * r.sd / std::sqrt(static_cast<double>(r.n));
  r.lo = r.mean - h;
  r.hi = r.mean + h;
  return r;
}

std::vector<bool> paretoFront(const std::vector<std::pair<double, double>>& pts, bool min_x, bool min_y) {
  const double sx = min_x ? 1.0 : -1.0, sy = min_y ? 1.0 : -1.0;
  std::vector<bool> front(pts.size(), false);
  for (size_t i = 0; i < pts.size(); ++i) {
    const double xi = sx * pts[i].first, yi = sy * pts[i].second;
    if (!std::isfinite(xi) || !std::isfinite(yi)) continue;
    bool dominated = false;
    for (size_t j = 0; j < pts.size() && !dominated; ++j) {
      const double xj = sx * pts[j].first, yj = sy * pts[j].second;
      if (j == i || !std::isfinite(xj) || !std::isfinite(yj)) continue;
      dominated = xj <= xi && yj <= yi && (xj < xi || yj < yi);
    }
    front[i] = !dominated;
  }
  return front;
}

}  // namespace vhmmt::study

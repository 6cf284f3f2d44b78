#include "study/spec.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include "comm/config.hpp"

namespace vhmmt::study {
namespace fs = std::filesystem;

namespace {
const char* const kStudyDocs = "scenarios/studies/README.md";  // the unknown-key hint of study files
}  // namespace

// ---------------------------------------------------------------- small helpers

uint64_t fnv1a64(const std::string& text) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

std::string hex16(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

uint64_t Rng::next() {
  uint64_t z = (s += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

double Rng::uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

double Rng::normal() {
  const double u1 = 1.0 - uniform(), u2 = uniform();  // u1 in (0, 1]
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

uint64_t mixSeed(uint64_t a, uint64_t b) {
  Rng r(a ^ (b * 0xd6e8feb86659fd93ull));
  r.next();
  return r.next();
}

std::string canonicalText(const YAML::Node& n, bool numeric) {
  if (!n.IsDefined() || n.IsNull()) return "~";
  double v = 0;
  if (numeric && n.IsScalar() && YAML::convert<double>::decode(n, v)) {
    char buf[40];
    std::snprintf(buf, sizeof(buf), "%.17g", v == 0 ? 0.0 : v);  // -0 = 0
    return buf;
  }
  if (n.IsScalar()) {
    std::string out = "\"";
    for (char c : n.Scalar()) {
      if (c == '"' || c == '\\') out += '\\';
      out += c;
    }
    return out + "\"";
  }
  std::string out;
  if (n.IsSequence()) {
    out = "[";
    for (size_t i = 0; i < n.size(); ++i) out += (i ? "," : "") + canonicalText(n[i], numeric);
    return out + "]";
  }
  std::map<std::string, YAML::Node> sorted;
  for (const auto& kv : n) sorted[kv.first.as<std::string>()] = kv.second;
  out = "{";
  bool first = true;
  for (const auto& [k, v] : sorted) {
    out += (first ? "" : ",") + canonicalText(YAML::Node(k)) + ":" + canonicalText(v, numeric);
    first = false;
  }
  return out + "}";
}

static std::vector<std::string> splitDots(const std::string& dotted) {
  std::vector<std::string> parts;
  std::stringstream ss(dotted);
  std::string p;
  while (std::getline(ss, p, '.')) parts.push_back(p);
  return parts;
}

void setDotted(YAML::Node& root, const std::string& dotted, const YAML::Node& value) {
  const auto parts = splitDots(dotted);
  YAML::Node n = root;
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    if (!n[parts[i]].IsDefined() || !n[parts[i]].IsMap()) n[parts[i]] = YAML::Node(YAML::NodeType::Map);
    n.reset(n[parts[i]]);  // rebind, do not assign (assignment would overwrite the parent's content)
  }
  n[parts.back()] = YAML::Clone(value);
}

YAML::Node getDotted(const YAML::Node& root, const std::string& dotted) {
  YAML::Node n = YAML::Clone(root);
  for (const auto& p : splitDots(dotted)) {
    if (!n.IsMap() || !n[p].IsDefined()) return YAML::Node(YAML::NodeType::Undefined);
    n.reset(n[p]);
  }
  return n;
}

YAML::Node sortedClone(const YAML::Node& n) {
  if (n.IsSequence()) {
    YAML::Node out(YAML::NodeType::Sequence);
    for (const auto& e : n) out.push_back(sortedClone(e));
    return out;
  }
  if (!n.IsMap()) return YAML::Clone(n);
  std::map<std::string, YAML::Node> sorted;
  for (const auto& kv : n) sorted[kv.first.as<std::string>()] = kv.second;
  YAML::Node out(YAML::NodeType::Map);
  for (const auto& [k, v] : sorted) out[k] = sortedClone(v);
  return out;
}

// ---------------------------------------------------------------- order

std::vector<int> conditionOrder(const std::string& method, int n, int s, uint64_t seed) {
  std::vector<int> order(n);
  for (int i = 0; i < n; ++i) order[i] = i;
  if (method == "fixed" || n <= 1) return order;
  if (method == "shuffle") {
    Rng r(mixSeed(seed ^ 0x0de7ull, static_cast<uint64_t>(s) + 1));
    for (int i = n - 1; i > 0; --i) std::swap(order[i], order[r.next() % static_cast<uint64_t>(i + 1)]);
    return order;
  }
  // Williams: first row 0, 1, n-1, 2, n-2, ...; row r adds r (mod n); odd n: mirrored rows follow
  std::vector<int> first{0};
  for (int k = 1, lo = 1, hi = n - 1; k < n; ++k) first.push_back(k % 2 ? lo++ : hi--);
  const int rows = n % 2 ? 2 * n : n;
  const int row = s % rows;
  for (int j = 0; j < n; ++j) order[j] = (first[j] + row % n) % n;
  if (row >= n) std::reverse(order.begin(), order.end());
  return order;
}

// ---------------------------------------------------------------- loading

namespace {

// without a `tables:` key: every measure by condition, and every measure by comparison if the
// study compares conditions (an explicit empty list asks for none)
std::vector<TableSpec> defaultTables(const StudySpec& s) {
  TableSpec by_condition{"measures", "Measures by condition", "conditions", {}};
  for (const Measure& m : s.measures) by_condition.measures.push_back(m.name);
  std::vector<TableSpec> t;
  if (by_condition.measures.empty()) return t;
  t.push_back(by_condition);
  if (!s.comparisons.empty()) t.push_back({"comparisons", "Comparisons", "comparisons", by_condition.measures});
  return t;
}

bool validDotted(const std::string& k) {
  if (k.empty() || k.front() == '.' || k.back() == '.' || k.find("..") != std::string::npos) return false;
  return std::all_of(k.begin(), k.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.'; });
}

std::string checkedKey(const Config& c, const std::string& key, bool allow_empty) {
  const std::string v = c.getString(key, "");
  if (v.empty() && allow_empty) return v;
  if (!validDotted(v)) c.fail(key, "'" + v + "' is not a dotted scenario key (letters, digits, _ and .)");
  return v;
}

Distribution readDistribution(const Config& p) {
  Distribution d;
  d.kind = p.getEnum("dist", "fixed", {"fixed", "normal", "uniform", "lognormal", "choice"});
  if (d.kind == "fixed") {
    d.value = p.has("value") ? p.opaque("value") : YAML::Node();
    if (!d.value.IsDefined() || d.value.IsNull()) p.fail("value", "dist 'fixed' needs a value");
  } else if (d.kind == "choice") {
    const YAML::Node v = p.has("values") ? p.opaque("values") : YAML::Node();
    if (!v.IsSequence() || v.size() == 0) p.fail("values", "dist 'choice' needs a non-empty list");
    for (const auto& e : v) d.choices.push_back(e);
  } else if (d.kind == "uniform") {
    d.min = p.requireDouble("min");
    d.max = p.requireDouble("max");
    if (!(d.max > d.min)) p.fail("max", "must exceed min (" + std::to_string(d.min) + ")");
  } else {
    d.mean = p.requireDouble("mean");
    d.sd = p.requireDouble("sd", 0.0);
    d.min = p.getDouble("min", -1e300);
    d.max = p.getDouble("max", 1e300);
    if (!(d.max > d.min)) p.fail("max", "must exceed min (" + std::to_string(d.min) + ")");
  }
  return d;
}

SubjectsSpec readSubjects(const Config& c) {
  SubjectsSpec s;
  s.count = static_cast<int>(c.getInt("count", s.count, 1, 10000));
  s.file = c.has("file") ? c.getPath("file", "") : "";
  s.into = c.has("into") ? checkedKey(c, "into", true) : s.into;
  s.seed_key_given = c.has("seed_key");
  s.seed_key = s.seed_key_given ? checkedKey(c, "seed_key", true) : s.seed_key;
  for (const Config& p : c.child("params").elements()) {
    const std::string key = checkedKey(p, "key", false);
    if (s.into.empty()) p.fail("key", "subject parameters need subjects.into (the section that receives them)");
    s.params.emplace_back(key, readDistribution(p));
  }
  if (!s.file.empty() && !s.params.empty()) c.fail("file", "give either a subjects file or params, not both");
  return s;
}

/// `set`: a map of dotted scenario keys to values (checked when the case scenario is loaded).
YAML::Node readSet(const Config& e) {
  if (!e.has("set")) return YAML::Node(YAML::NodeType::Undefined);
  const YAML::Node set = e.opaque("set");
  if (set.IsDefined() && !set.IsNull() && !set.IsMap()) e.fail("set", "must be a map of dotted scenario keys to values");
  if (set.IsMap())
    for (const auto& kv : set) {
      const std::string key = kv.first.as<std::string>();
      if (!validDotted(key)) e.fail("set", "'" + key + "' is not a dotted scenario key");
      if (!kv.second.IsDefined() || kv.second.IsNull()) e.fail("set." + key, "needs a value");
    }
  return set;
}

void readConditions(const Config& c, StudySpec& s) {
  std::set<std::string> names;
  for (const Config& e : c.child("conditions", true).elements()) {
    Condition k;
    k.name = e.requireString("name");
    if (!validDotted(k.name) || k.name.find('.') != std::string::npos) e.fail("name", "'" + k.name + "': use letters, digits and _");
    if (!names.insert(k.name).second) e.fail("name", "condition '" + k.name + "' is listed twice");
    k.set = readSet(e);
    s.conditions.push_back(k);
  }
  if (s.conditions.empty()) c.fail("conditions", "needs at least one condition");
}

bool hasCondition(const StudySpec& s, const std::string& n) {
  return std::any_of(s.conditions.begin(), s.conditions.end(), [&](const Condition& c) { return c.name == n; });
}
bool hasMeasure(const StudySpec& s, const std::string& n) {
  return std::any_of(s.measures.begin(), s.measures.end(), [&](const Measure& m) { return m.name == n; });
}

void readAnalysis(const Config& c, StudySpec& s) {
  std::set<std::string> names;  // "comparison NAME", "table NAME"
  for (const Config& e : c.child("measures", true).elements()) {
    Measure m{e.requireString("name"), e.requireString("path"), ""};
    if (!validDotted(m.path)) e.fail("path", "'" + m.path + "' is not a dotted summary.json path (letters, digits, _ and .)");
    m.label = e.getString("label", m.name);
    if (hasMeasure(s, m.name)) e.fail("name", "measure '" + m.name + "' is listed twice");
    s.measures.push_back(m);
  }
  if (s.measures.empty()) c.fail("measures", "needs at least one measure");
  for (const Config& e : c.child("comparisons").elements()) {
    Comparison k{e.requireString("name"), e.requireString("a"), e.requireString("b")};
    for (const char* key : {"a", "b"}) {
      const std::string v = key[0] == 'a' ? k.a : k.b;
      if (!hasCondition(s, v)) e.fail(key, "'" + v + "' is not a condition of this study");
    }
    if (k.a == k.b) e.fail("b", "a comparison needs two different conditions");
    if (!names.insert("comparison " + k.name).second) e.fail("name", "comparison '" + k.name + "' is listed twice");
    s.comparisons.push_back(k);
  }
  for (const Config& e : c.child("tables").elements()) {
    TableSpec t;
    t.name = e.requireString("name");
    t.title = e.getString("title", t.name);
    if (!names.insert("table " + t.name).second) e.fail("name", "table '" + t.name + "' is listed twice");
    t.layout = e.getEnum("layout", t.layout, {"conditions", "comparisons"});
    if (t.layout == "comparisons" && s.comparisons.empty())
      e.fail("layout", "'comparisons' needs comparisons, and this study has none");
    const YAML::Node ms = e.has("measures") ? e.opaque("measures") : YAML::Node();
    if (!ms.IsSequence() || ms.size() == 0) e.fail("measures", "needs a list of measure names");
    for (const auto& m : ms) {
      if (!m.IsScalar() || !hasMeasure(s, m.Scalar())) e.fail("measures", "'" + (m.IsScalar() ? m.Scalar() : std::string("?")) + "' is not a measure of this study");
      t.measures.push_back(m.Scalar());
    }
    s.tables.push_back(t);
  }
  if (!c.has("tables")) s.tables = defaultTables(s);
  const Config p = c.child("plot");
  s.plot_x = p.has("x") ? checkedKey(p, "x", false) : s.plot_x;
  s.plot_series = p.has("series") ? checkedKey(p, "series", true) : s.plot_series;
}

nlohmann::json yamlToJson(const YAML::Node& n) {
  if (n.IsSequence()) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& e : n) a.push_back(yamlToJson(e));
    return a;
  }
  if (n.IsMap()) {
    nlohmann::json o = nlohmann::json::object();
    for (const auto& kv : n) o[kv.first.as<std::string>()] = yamlToJson(kv.second);
    return o;
  }
  if (!n.IsDefined() || n.IsNull()) return nullptr;
  double d;
  if (YAML::convert<double>::decode(n, d)) return d;
  return n.Scalar();
}

/// The paper's published values: lists of {condition, measure, mean, sd} and
/// {comparison, measure, p, p_text}, checked against the study's names.
nlohmann::json readPaper(const std::string& path, const StudySpec& s) {
  const Config c = Config::load(path);
  c.documentedIn("scenarios/studies/paper_reference.yaml");
  nlohmann::json j;
  j["source"] = c.getString("source", "");
  j["note"] = c.getString("note", "");
  j["conditions"] = nlohmann::json::array();
  for (const Config& e : c.child("conditions").elements()) {
    const std::string cond = e.requireString("condition"), m = e.requireString("measure");
    if (!hasCondition(s, cond)) e.fail("condition", "'" + cond + "' is not a condition of " + s.source);
    if (!hasMeasure(s, m)) e.fail("measure", "'" + m + "' is not a measure of " + s.source);
    nlohmann::json r{{"condition", cond}, {"measure", m}, {"mean", e.requireDouble("mean")}};
    r["sd"] = e.has("sd") ? nlohmann::json(e.requireDouble("sd", 0.0)) : nlohmann::json(nullptr);
    j["conditions"].push_back(r);
  }
  j["comparisons"] = nlohmann::json::array();
  for (const Config& e : c.child("comparisons").elements()) {
    const std::string k = e.requireString("comparison"), m = e.requireString("measure");
    const bool known = std::any_of(s.comparisons.begin(), s.comparisons.end(), [&](const Comparison& x) { return x.name == k; });
    if (!known) e.fail("comparison", "'" + k + "' is not a comparison of " + s.source);
    if (!hasMeasure(s, m)) e.fail("measure", "'" + m + "' is not a measure of " + s.source);
    const double p = e.requireDouble("p", 0.0, 1.0);
    j["comparisons"].push_back({{"comparison", k}, {"measure", m}, {"p", p}, {"p_text", e.getString("p_text", "")}});
  }
  c.finish();
  return j;
}

}  // namespace

StudySpec loadStudy(const std::string& path) {
  const Config c = Config::load(path);
  c.documentedIn(kStudyDocs);
  StudySpec s;
  s.source = path;
  s.name = c.getString("name", s.name);
  if (!validDotted(s.name) || s.name.find('.') != std::string::npos) c.fail("name", "'" + s.name + "': use letters, digits and _");
  s.base = c.getPath("base", "");
  if (s.base.empty()) c.fail("base", "required: the base scenario");
  s.set = readSet(c);
  s.repetitions = static_cast<int>(c.getInt("repetitions", s.repetitions, 1, 1000));
  s.order = c.getEnum("order", s.order, {"latin_square", "shuffle", "fixed"});
  s.order_key = c.has("order_key") ? checkedKey(c, "order_key", true) : s.order_key;
  s.seed = static_cast<uint64_t>(c.getInt("seed", static_cast<int64_t>(s.seed), 0, INT64_MAX));
  s.seed_mode = c.getEnum("seed_mode", s.seed_mode, {"paired", "per_case"});
  s.subjects = readSubjects(c.child("subjects"));
  readConditions(c, s);
  readAnalysis(c, s);
  if (c.has("paper")) s.paper = readPaper(c.getPath("paper", ""), s);
  c.finish();
  return s;
}

// ---------------------------------------------------------------- expansion

namespace {

struct Subject {
  std::string id;
  uint64_t seed = 0;
  YAML::Node params{YAML::NodeType::Map};
};

YAML::Node numberNode(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.10g", v);
  return YAML::Node(std::string(buf));
}

YAML::Node draw(const Distribution& d, Rng& r) {
  if (d.kind == "fixed") return YAML::Clone(d.value);
  if (d.kind == "choice") return YAML::Clone(d.choices[r.next() % d.choices.size()]);
  if (d.kind == "uniform") return numberNode(d.min + (d.max - d.min) * r.uniform());
  double v = d.mean + d.sd * r.normal();
  if (d.kind == "lognormal") v = std::exp(v);
  return numberNode(std::clamp(v, d.min, d.max));
}

std::vector<Subject> makeSubjects(const StudySpec& s) {
  std::vector<Subject> out;
  if (!s.subjects.file.empty()) {
    const Config f = Config::load(s.subjects.file);
    f.documentedIn(kStudyDocs);
    std::set<std::string> ids;
    for (const Config& e : f.child("subjects", true).elements()) {
      Subject sub;
      sub.id = e.requireString("id");
      if (!ids.insert(sub.id).second) e.fail("id", "subject '" + sub.id + "' is listed twice");
      sub.seed = static_cast<uint64_t>(e.getInt("seed", static_cast<int64_t>(mixSeed(s.seed, out.size() + 1) & 0x7fffffff), 0, INT64_MAX));
      const YAML::Node p = e.has("params") ? e.opaque("params") : YAML::Node();
      if (p.IsDefined() && !p.IsNull() && !p.IsMap()) e.fail("params", "must be a map of parameter -> value");
      if (p.IsMap() && s.subjects.into.empty()) e.fail("params", "subject parameters need subjects.into in " + s.source);
      if (p.IsMap()) sub.params = YAML::Clone(p);
      out.push_back(sub);
    }
    f.finish();
    if (out.empty()) throw ConfigError(s.subjects.file + ": key 'subjects': needs at least one subject");
    return out;
  }
  for (int i = 0; i < s.subjects.count; ++i) {
    Subject sub;
    char id[16];
    std::snprintf(id, sizeof(id), "s%02d", i + 1);
    sub.id = id;
    sub.seed = mixSeed(s.seed, static_cast<uint64_t>(i) + 1) & 0x7fffffff;
    Rng r(sub.seed);
    for (const auto& [key, d] : s.subjects.params) sub.params[key] = draw(d, r);
    out.push_back(sub);
  }
  return out;
}

nlohmann::json scalarJson(const YAML::Node& n) {
  if (!n.IsDefined() || n.IsNull()) return nullptr;
  if (!n.IsScalar()) return canonicalText(n);
  double d;
  if (YAML::convert<double>::decode(n, d)) return d;
  return n.Scalar();
}

}  // namespace

YAML::Node loadBaseScenario(const std::string& source, const std::string& base_path) {
  YAML::Node base;
  try {
    base = YAML::LoadFile(base_path);
  } catch (const YAML::Exception& e) {
    throw ConfigError(source + ": key 'base': '" + base_path + "' is not valid YAML: " + e.what());
  }
  if (!base.IsMap()) throw ConfigError(source + ": key 'base': '" + base_path + "' is not a map of scenario keys");
  return base;
}

Study expandStudy(const StudySpec& spec) {
  Study st;
  st.spec = spec;
  const YAML::Node base = loadBaseScenario(spec.source, spec.base);
  const auto subjects = makeSubjects(spec);
  const int nc = static_cast<int>(spec.conditions.size());
  std::map<std::string, std::string> seen;  // numeric canonical text -> label
  for (size_t si = 0; si < subjects.size(); ++si) {
    const Subject& sub = subjects[si];
    const auto order = conditionOrder(spec.order, nc, static_cast<int>(si), spec.seed);
    for (int rep = 0; rep < spec.repetitions; ++rep)
      for (int pos = 0; pos < nc; ++pos) {
        const Condition& cond = spec.conditions[order[pos]];
        Case c;
        c.index = static_cast<int>(st.cases.size());
        c.subject = static_cast<int>(si);
        c.subject_id = sub.id;
        c.repetition = rep;
        c.position = pos;
        c.condition = cond.name;
        c.label = sub.id + "_r" + std::to_string(rep + 1) + "_" + cond.name;
        YAML::Node sc = YAML::Clone(base);
        if (spec.set.IsMap())
          for (const auto& kv : spec.set) setDotted(sc, kv.first.as<std::string>(), kv.second);
        if (cond.set.IsMap())
          for (const auto& kv : cond.set) setDotted(sc, kv.first.as<std::string>(), kv.second);
        uint64_t seed = mixSeed(mixSeed(spec.seed, si + 1), static_cast<uint64_t>(rep) + 1);
        if (spec.seed_mode == "per_case") seed = mixSeed(seed, static_cast<uint64_t>(order[pos]) + 1);
        sc["seed"] = std::to_string(seed & 0x7fffffff);
        const bool seeds = !spec.subjects.seed_key.empty() && (spec.subjects.seed_key_given || sc["teleop"]);
        if (seeds) setDotted(sc, spec.subjects.seed_key, YAML::Node(std::to_string(sub.seed)));
        if (!spec.subjects.into.empty())
          for (const auto& kv : sub.params) setDotted(sc, spec.subjects.into + "." + kv.first.as<std::string>(), kv.second);
        if (!spec.order_key.empty()) setDotted(sc, spec.order_key, YAML::Node(std::to_string(pos)));
        c.id = hex16(fnv1a64(canonicalText(sc)));  // the label (`name`) is not part of the id
        auto [it, fresh] = seen.emplace(canonicalText(sc, true), c.label);
        sc["name"] = spec.name + "_" + c.label;
        if (!fresh) throw ConfigError(spec.source + ": cases '" + it->second + "' and '" + c.label + "' resolve to the same scenario");
        YAML::Emitter e;
        e << sortedClone(sc);
        c.yaml = std::string("# vhmmt study ") + spec.name + ", case " + c.label + " (id " + c.id + ")\n" + e.c_str() + "\n";
        c.x_values = {{"x", scalarJson(getDotted(sc, spec.plot_x))},
                      {"series", spec.plot_series.empty() ? nlohmann::json(nullptr) : scalarJson(getDotted(sc, spec.plot_series))}};
        st.cases.push_back(std::move(c));
      }
  }
  std::string all;
  for (const auto& c : st.cases) all += c.id;
  st.digest = hex16(fnv1a64(all));
  return st;
}

}  // namespace vhmmt::study

#include "operator/loader.hpp"

#include "comm/config.hpp"

namespace vhmmt::op {

OperatorSpec parseOperatorSection(const YAML::Node& node, const std::string& source, bool file_lines) {
  YAML::Node root;
  root["operator"] = node ? node : YAML::Node(YAML::NodeType::Map);
  const Config top = Config::fromYaml(root, source, file_lines && node);
  const Config c = top.child("operator");
  OperatorSpec spec;
  spec.type = c.getEnum("type", spec.type, {"scripted", "sonographer"});
  SonographerConfig& s = spec.sonographer;
  s.seed = std::uint64_t(c.getInt("subject_seed", std::int64_t(s.seed), 0));
  s.subject = drawSubject(s.seed);
  const Config sub = c.child("subject");
  for (const std::string& name : subjectParamNames())
    if (sub.has(name)) {
      double* v = subjectParam(s.subject, name);
      *v = sub.getDouble(name, *v, 0.0);
    }
  const Config task = c.child("task");
  s.task.step_timeout_s = task.getDouble("step_timeout_s", s.task.step_timeout_s, 1.0);
  s.task.hold_s = task.getDouble("hold_s", s.task.hold_s, 0.0, 10.0);
  s.task.branch_view_x_m = task.getDouble("branch_view_x_m", s.task.branch_view_x_m, -1.0, 1.0);
  s.task.large_vessel = task.getString("large_vessel", s.task.large_vessel);
  s.task.branch_vessel = task.getString("branch_vessel", s.task.branch_vessel);
  if (s.task.large_vessel == s.task.branch_vessel)
    task.fail("branch_vessel", "the branch must be another vessel than the large one ('" + s.task.large_vessel + "')");
  top.finish();
  return spec;
}

void requireTaskVessels(const PhantomLayout& layout, const TaskConfig& task, const std::string& source) {
  std::string names;
  for (const auto& v : layout.vessels) names += (names.empty() ? "" : ", ") + v.name;
  for (const auto& [key, name] : {std::pair<const char*, std::string>{"large_vessel", task.large_vessel},
                                  {"branch_vessel", task.branch_vessel}}) {
    if (!layout.find(name))
      throw ConfigError(source + ": key 'operator.task." + key + "': the paper's task scans a vessel named '" + name +
                        "', and " + layout.source + " has none (its vessels: " + names +
                        "); name one of them here");
  }
}

chain::OperatorPtr makeOperator(const YAML::Node& node, const std::string& phantom_path,
                                const std::string& source, bool file_lines) {
  const OperatorSpec spec = parseOperatorSection(node, source, file_lines);
  if (spec.type != "sonographer") return nullptr;
  PhantomLayout layout = PhantomLayout::load(phantom_path);
  requireTaskVessels(layout, spec.sonographer.task, source);
  return std::make_unique<Sonographer>(std::move(layout), spec.sonographer);
}

}  // namespace vhmmt::op

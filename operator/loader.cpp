#include "operator/loader.hpp"

#include "comm/config.hpp"

namespace vhmmt::op {

OperatorSpec parseOperatorSection(const YAML::Node& node, const std::string& source) {
  YAML::Node root;
  root["operator"] = node ? node : YAML::Node(YAML::NodeType::Map);
  const Config top = Config::parse(YAML::Dump(root), source);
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
  top.finish();
  return spec;
}

chain::OperatorPtr makeOperator(const YAML::Node& node, const std::string& phantom_path,
                                const std::string& source) {
  const OperatorSpec spec = parseOperatorSection(node, source);
  if (spec.type != "sonographer") return nullptr;
  return std::make_unique<Sonographer>(PhantomLayout::load(phantom_path), spec.sonographer);
}

}  // namespace vhmmt::op

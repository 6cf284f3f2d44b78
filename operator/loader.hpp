// The scenario's `operator:` section (briefs/task_schema.md), parsed strictly: unknown keys are
// errors naming the key. Keys (defaults = the field initialisers of the structs named):
//   type: scripted | sonographer        (scripted = the chain's own waypoint script)
//   subject_seed: 7                     draws the subject (drawSubject) and seeds its noise
//   subject: {fitts_a_s: ..., ...}      explicit SubjectParams values (override the draw)
//   task: {step_timeout_s: .., hold_s: .., branch_view_x_m: ..}   TaskConfig
#pragma once

#include <string>

#include <yaml-cpp/yaml.h>

#include "chain/operator.hpp"
#include "operator/sonographer.hpp"

namespace vhmmt::op {

struct OperatorSpec {
  std::string type = "scripted";
  SonographerConfig sonographer;
};

/// @throws vhmmt::ConfigError naming `source`, the key and the value (and its line in `source`
/// when file_lines: the section's nodes were parsed from that file, chain::TeleopSpec::operator_lines).
OperatorSpec parseOperatorSection(const YAML::Node& operator_section, const std::string& source,
                                  bool file_lines = false);

/// The task's vessels (`operator.task.large_vessel`, `branch_vessel`) are in `layout`.
/// @throws vhmmt::ConfigError naming `source`'s key and the vessels `layout` has.
void requireTaskVessels(const PhantomLayout& layout, const TaskConfig& task, const std::string& source);

/// The operator for the scenario's `operator:` section; the layout is read from the scenario's
/// phantom file (its published layout). Returns nullptr for type scripted (the chain keeps its
/// waypoint operator). @throws vhmmt::ConfigError, also when the phantom lacks the task's
/// vessels (requireTaskVessels).
chain::OperatorPtr makeOperator(const YAML::Node& operator_section, const std::string& phantom_path,
                                const std::string& source = "scenario operator section", bool file_lines = false);

}  // namespace vhmmt::op

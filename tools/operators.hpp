// The operators the CLI can build for a teleoperation scenario (`operator.type`): the chain's
// scripted operator, or the operator room's simulated sonographer, which performs the paper's
// alignment first (chain::AligningOperator) and then the task.
#pragma once

#include "chain/scripted_operator.hpp"
#include "chain/teleop.hpp"
#include "operator/loader.hpp"

namespace vhmmt::tools {

inline chain::OperatorFactory operatorFactory() {
  return [](const chain::Scenario& s, const chain::OperatorContext& ctx) -> chain::OperatorPtr {
    if (s.teleop.operator_type == "scripted") return chain::makeScriptedOperator(s, ctx);
    chain::OperatorPtr op = op::makeOperator(s.teleop.operator_node, ctx.phantom_path, s.source, s.teleop.operator_lines);
    if (!op) return chain::makeScriptedOperator(s, ctx);
    return std::make_unique<chain::AligningOperator>(std::move(op));
  };
}

}  // namespace vhmmt::tools

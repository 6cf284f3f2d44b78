// The teleoperation chain in lockstep: the phases (cached), then the FollowerStation and the
// ExpertStation joined by comm::LockstepLink on one simulated clock, the Operator at the
// console. Same scenario + seed => identical outputs.
#pragma once

#include <functional>
#include <string>

#include "chain/lockstep.hpp"
#include "chain/operator.hpp"
#include "chain/phases.hpp"
#include "chain/spec.hpp"
#include "chain/summary.hpp"

namespace vhmmt::chain {

/// What an operator may be built from (never simulator state).
struct OperatorContext {
  /// For the scripted operator only: where its script's phantom frame p sits in s (a script is
  /// told, a person perceives).
  Eigen::Isometry3d sTp_script = Eigen::Isometry3d::Identity();
  std::string phantom_path;  ///< the phantom's published layout (landmarks, vessels)
  uint64_t seed = 1;
};

/// Builds the operator named by the scenario's operator section. The chain knows "scripted";
/// the CLI adds the simulated sonographer. @throws vhmmt::ConfigError for an unknown type.
using OperatorFactory = std::function<OperatorPtr(const Scenario&, const OperatorContext&)>;
OperatorPtr makeScriptedOperator(const Scenario& s, const OperatorContext& ctx);

struct TeleopOptions {
  RunControl control;
  PhaseCache cache;                  ///< phase results shared between runs ("" = off)
  OperatorFactory make_operator;     ///< empty: makeScriptedOperator
};

/// Runs a scenario with a `teleop:` section into out_dir (summary.json, console/, sweep.nrrd,
/// cloud.ply, run.lcm as the output section asks). @throws on configuration or model errors.
RunSummary runTeleop(const Scenario& s, const std::string& out_dir, const TeleopOptions& opt = {});

}  // namespace vhmmt::chain

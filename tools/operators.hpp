// The operators the CLI can build for a teleoperation scenario (`operator.type`): the chain's
// scripted operator, and the simulated sonographer of the operator room when it is built in.
#pragma once

#include "chain/teleop.hpp"

namespace vhmmt::tools {

inline chain::OperatorFactory operatorFactory() { return chain::makeScriptedOperator; }

}  // namespace vhmmt::tools

// The same stations in real time: `vhmmt follower` runs the FollowerStation and `vhmmt expert`
// the ExpertStation, each on the wall clock over its own LCM URL (udpm with ttl=0, joined by
// `vhmmt netem` with the scenario's link). Both start from prepareChain (the same cached
// calibration and sweep), so a lockstep run and a three-process run of one scenario are
// comparable.
#pragma once

#include <string>

#include "chain/lockstep.hpp"
#include "chain/phases.hpp"
#include "chain/summary.hpp"
#include "chain/teleop.hpp"

namespace vhmmt::chain {

struct RealtimeOptions {
  std::string url;
  RunControl control;
  PhaseCache cache;
  double duration_s = 0.0;        ///< 0: until stopped (follower) / the scenario's teleop.duration_s (expert)
  std::string ready_file;         ///< written once subscribed and running
  OperatorFactory make_operator;  ///< expert: empty = makeScriptedOperator
  std::string device = "sim";     ///< expert: "sim" (Touch X + hand) or "lcm" (HAPTIC_STATE bridge)
};

/// Runs the FollowerStation at the control rate on the wall clock; writes DIR/summary.json.
RunSummary runFollowerRealtime(const Scenario& s, const std::string& out_dir, const RealtimeOptions& o);
/// Runs the ExpertStation at the haptic rate on the wall clock; writes console/ and summary.json.
RunSummary runExpertRealtime(const Scenario& s, const std::string& out_dir, const RealtimeOptions& o);

}  // namespace vhmmt::chain

// Built-in regression probes: physics measured with the libraries directly (no scenario run),
// each from a scenario (models, gains, phantom stiffness, link settings) into a JSON object of
// named metrics that a regression case's golden.json reads by path.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "chain/spec.hpp"

namespace vhmmt::regress {

/// Names of the probes runProbe() knows.
std::vector<std::string> probeNames();

/// Runs probe `name` with the settings of scenario `s` and returns its metrics.
/// - `stiffness_curve`: Algorithm 1's joint impedance (s's K_p, K_d) presses the probe flat onto
///   the gel at goal depths 4..20 mm; per depth the contact force from the joint torques
///   (F = pinv(J^T)(g - tau)), the simulator's normal force and the indentation; the fitted
///   stiffness (least squares through the origin, N/m).
/// - `eccentricity_force`: B-mode transverse views of the large vessel under full-face contact
///   at 0/5/15/25 N (indentation = F / stiffness); eccentricity of the fitted lumen ellipse.
/// - `link_delay`: 10,000 goal-sized messages at 200 Hz through comm::DelayLine with s's
///   teleop delay, jitter and loss; mean/min/max delay (ms), loss fraction, reordering.
/// @throws vhmmt::ConfigError for an unknown name, std::runtime_error if a measurement fails.
nlohmann::json runProbe(const std::string& name, const chain::Scenario& s);

}  // namespace vhmmt::regress

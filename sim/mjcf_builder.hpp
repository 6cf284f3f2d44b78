// Builds the MuJoCo scene (MJCF text) from the robot URDF — the one kinematic truth — and the
// phantom definition. MuJoCo's own URDF import creates no actuators and no scene, so the robot's
// bodies, joints, inertials and collision shapes are translated here, one to one, from urdfdom.
#pragma once

#include <string>

#include "sim/phantom.hpp"
#include "sim/world.hpp"

namespace vhmmt::sim {

/// The phantom's mocap body in the scene (at wTp), for readers of a written scene.
inline constexpr const char* kPhantomBody = "phantom";

/// Scene MJCF for `cfg` and `phantom`. @throws std::runtime_error naming the URDF on failure.
std::string buildSceneMjcf(const WorldConfig& cfg, const PhantomSpec& phantom);

}  // namespace vhmmt::sim

// The reference phantom file (models/phantom/branched_vessel.yaml) with its pose_in_world
// replaced, for tests of a phantom tilted, moved or turned on the board.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace vhmmt::test {

inline std::string referencePhantomPath() { return std::string(VHMMT_SOURCE_DIR) + "/models/phantom/branched_vessel.yaml"; }

/// Writes the reference phantom with `xyz` and `rpy` (YAML lists) to a temporary file named after
/// `name` and returns its path.
inline std::string phantomWithPose(const std::string& name, const std::string& xyz, const std::string& rpy) {
  std::ifstream in(referencePhantomPath());
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  const std::string ref = "  xyz: [0.50, 0.00, 0.060]               # the block rests on the board (z = 0)\n"
                          "  rpy: [0.0, 0.0, 0.0]";
  const size_t at = text.find(ref);
  EXPECT_NE(at, std::string::npos) << "reference pose not found in the phantom file";
  if (at != std::string::npos) text.replace(at, ref.size(), "  xyz: " + xyz + "\n  rpy: " + rpy);
  const std::filesystem::path p = std::filesystem::temp_directory_path() / ("vhmmt_phantom_" + name + ".yaml");
  std::ofstream(p) << text;
  return p.string();
}

}  // namespace vhmmt::test

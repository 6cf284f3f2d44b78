// The phases every teleoperation run repeats before the expert takes over, as functions whose
// results are cached by a content hash of what they depend on (models, code, spec, seed), so
// that many runs on one phantom and seed share one calibration and one sweep, as the paper
// recorded its sweep once:
//   calibrationPhase   ArUco hand-eye calibration sTr from rendered views of the robot
//   sweepPhase         the follower's autonomous sweep; frames cross the link as SWEEP_FRAME
//   patientModelPhase  averaged depth frames -> compounded point cloud in s (through sTr)
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "chain/follower.hpp"
#include "chain/spec.hpp"
#include "expert/sweep_volume.hpp"

namespace vhmmt::chain {

/// A folder of phase results, each under "<phase>-<hash>.bin", written atomically. An empty
/// folder name disables the cache.
class PhaseCache {
 public:
  PhaseCache() = default;
  explicit PhaseCache(std::string dir) : dir_(std::move(dir)) {}
  bool enabled() const { return !dir_.empty(); }
  std::optional<std::string> get(const std::string& key) const;
  void put(const std::string& key, const std::string& bytes) const;
  const std::string& dir() const { return dir_; }

 private:
  std::string dir_;
};

/// Key "<phase>-<16 hex digits>" of the FNV-1a hash of `inputs` plus the run's models and the
/// executable's identity (size and modification time: any rebuild invalidates the cache).
std::string phaseKey(const std::string& phase, const Scenario& s, const std::string& inputs);

struct CalibrationResult {
  Eigen::Isometry3d sTr_estimate = Eigen::Isometry3d::Identity();
  int markers_used = 0;
  bool cached = false;
};
/// @throws std::runtime_error if the markers were detected fewer than spec.min_detections times.
CalibrationResult calibrationPhase(const Scenario& s, const Models& m, const std::string& out_dir,
                                   const PhaseCache& cache);

struct SweepResult {
  std::vector<expert::PosedImage> frames;  ///< as the expert received them (validated)
  std::array<double, 7> q_end{};           ///< the follower's configuration after the sweep
  bool cached = false;
};
/// @throws std::runtime_error on a reflex or a sweep of fewer than 10 frames.
SweepResult sweepPhase(const Scenario& s, const Models& m, const std::string& out_dir, const PhaseCache& cache);

struct PatientModelResult {
  std::vector<Eigen::Vector3d> cloud_s;
  bool cached = false;
};
/// Renders the depth camera in `rig`'s world (robot at its start pose) and compounds the cloud
/// through the station's sTr, cropped around `scan_centre_s`.
PatientModelResult patientModelPhase(const Scenario& s, Follower& rig, const Eigen::Isometry3d& sTr,
                                     const Eigen::Vector3d& scan_centre_s, const PhaseCache& cache);

/// The rig options every teleoperation rig uses: the calibration markers on the robot (fTai).
RigOptions markerRig(const std::string& out_dir, const std::string& scene_name);

}  // namespace vhmmt::chain

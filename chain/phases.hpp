// The phases every teleoperation run repeats before the expert takes over, as functions whose
// results are cached by a content hash of what they depend on (models, code, spec, seed), so
// that many runs on one phantom and seed share one calibration and one sweep, as the paper
// recorded its sweep once:
//   calibrationPhase   ArUco hand-eye calibration sTr from rendered views of the robot
//   sweepPhase         the follower's autonomous sweep; frames cross the link as SWEEP_FRAME
//   patientModelPhase  averaged depth frames -> compounded point cloud in s (through sTr), the arm
//                      out of the camera's view of the scan area
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "chain/follower.hpp"
#include "chain/spec.hpp"
#include "expert/sweep_volume.hpp"
#include "vhmmt_msgs/sweep_frame_t.hpp"

namespace vhmmt::expert {
class PointCloudModel;
}

namespace vhmmt::chain {

/// A folder of phase results, each under "<phase>-<hash>.bin", written atomically (tmp +
/// rename). A file is a header (magic "VHMMTPC1", format version, its own key, payload size,
/// 64-bit checksum of the payload) and the raw payload. get() validates all of it: a missing,
/// truncated, corrupted or foreign file is a miss (a corrupted one is reported on stderr) and the
/// phase is run again and the entry rewritten. An empty folder name disables the cache.
class PhaseCache {
 public:
  /// A validated entry, mapped read-only; the bytes stay valid while the Entry lives.
  class Entry {
   public:
    Entry(const Entry&) = delete;
    Entry(Entry&& o) noexcept : map_(o.map_), map_size_(o.map_size_), payload_(o.payload_) { o.map_ = nullptr; }
    Entry& operator=(const Entry&) = delete;
    Entry& operator=(Entry&&) = delete;
    ~Entry();
    std::string_view bytes() const { return payload_; }

   private:
    friend class PhaseCache;
    Entry(void* map, size_t map_size, std::string_view payload) : map_(map), map_size_(map_size), payload_(payload) {}
    void* map_;
    size_t map_size_;
    std::string_view payload_;
  };

  PhaseCache() = default;
  explicit PhaseCache(std::string dir) : dir_(std::move(dir)) {}
  bool enabled() const { return !dir_.empty(); }
  /// The entry, or nullopt if there is none or it fails validation (`why`, if given, says which).
  std::optional<Entry> get(const std::string& key, std::string* why = nullptr) const;
  /// Stores `bytes` under `key`. @throws std::runtime_error naming the file on I/O errors.
  void put(const std::string& key, const std::string& bytes) const;
  /// The file that holds `key`.
  std::string path(const std::string& key) const;
  const std::string& dir() const { return dir_; }

 private:
  std::string dir_;
};

/// The checksum PhaseCache files carry (64 bit, 4 interleaved FNV-style lanes over 8-byte words).
uint64_t cacheChecksum(std::string_view bytes);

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
  uint64_t frame_count = 0;                ///< frames received (`frames` may be left empty, see below)
  bool cached = false;
};
/// @throws std::runtime_error on a reflex or a sweep of fewer than 10 frames.
SweepResult sweepPhase(const Scenario& s, const Models& m, const std::string& out_dir, const PhaseCache& cache);
/// The sweep's cache key: every input the sweep depends on (models, code, seed, sweep, link,
/// controller, safety and rate settings, initial pose).
std::string sweepKey(const Scenario& s);
/// The sweep as the expert holds it, as the SWEEP_FRAME messages of the sweep: the frames in
/// order (index i, seq i + 1, each stamped with its acquisition time; the contact force is not
/// kept: 0), then the end marker repeating the last frame, flagged last. A function of the frames
/// alone, so the same whether the sweep ran or came from the cache.
std::vector<vhmmt_msgs::sweep_frame_t> sweepFrameMessages(const std::vector<expert::PosedImage>& frames);

struct SweepVolumeResult {
  std::shared_ptr<expert::SweepVolume> volume;  ///< the compounded sweep (expert side, s)
  /// The scan area's surface: the mean probe-face position over the sweep (s, m) ...
  Eigen::Vector3d scan_centre_s = Eigen::Vector3d::Zero();
  /// ... and its outward normal, against the mean beam direction of the sweep (s, unit).
  Eigen::Vector3d scan_normal_s = Eigen::Vector3d::UnitZ();
  bool cached = false;
};
/// Key of the compounded volume: the sweep's key plus the volume's settings and the station's
/// calibration (the US model, phantom and code are in every key already); with the compression
/// model on, also what the patient model (the surface) depends on, through `expert_sTr`.
std::string sweepVolumeKey(const Scenario& s, const CalibrationResult& calib, const Eigen::Isometry3d& expert_sTr);
/// The compounded volume from the cache: on a hit the sweep is not even read (`sweep` then holds
/// q_end and frame_count only, no frames, cached = true); on a miss the volume is null and `sweep`
/// is untouched.
SweepVolumeResult cachedSweepVolume(const std::string& key, const PhaseCache& cache, SweepResult* sweep);
/// The scan area's surface point the patient model is cropped around: the mean probe-face position.
Eigen::Vector3d scanCentre(const std::vector<expert::PosedImage>& frames);
/// The scan area's outward surface normal: minus the frames' mean beam direction u z, normalised
/// (the probe is held on the surface along its normal; s z for no frames).
Eigen::Vector3d scanNormal(const std::vector<expert::PosedImage>& frames);
/// The scan area's frame sTa: origin `centre_s`, z the unit `normal_s`, x s x turned into the
/// plane normal to it (s y if the normal lies along s x). A level surface: the axes of s.
Eigen::Isometry3d scanAreaFrame(const Eigen::Vector3d& centre_s, const Eigen::Vector3d& normal_s);
/// Compounds the sweep's frames (SweepSpec's grid and slice; with the compression model on, each
/// frame by its indentation below `surface`, which must then be given) and stores the volume.
/// @throws std::runtime_error if the compression model is on and `surface` is null.
SweepVolumeResult compoundSweepVolume(const Scenario& s, const SweepResult& sweep, const expert::PointCloudModel* surface,
                                      const std::string& key, const PhaseCache& cache);

struct PatientModelResult {
  std::vector<Eigen::Vector3d> cloud_s;
  bool cached = false;
};
/// What the patient model depends on besides the sweep (which sets the crop centre and the
/// robot's pose): its spec, the camera resolution and the station's sTr. Part of its cache key.
std::string patientModelInputs(const Scenario& s, const Eigen::Isometry3d& sTr);
/// Renders the depth camera in `rig`'s world and compounds the cloud through the station's sTr,
/// cropped to the box of PatientModelSpec in scanAreaFrame(scan_centre_s, scan_normal_s). For the
/// capture the arm is set to a pose that hides none of the scan area from the camera (at sTr): its
/// current one if that hides nothing, else the probe lifted and set aside (PatientModelSpec's
/// capture_*); the rig's state is restored afterwards.
PatientModelResult patientModelPhase(const Scenario& s, Follower& rig, const Eigen::Isometry3d& sTr,
                                     const Eigen::Vector3d& scan_centre_s, const Eigen::Vector3d& scan_normal_s,
                                     const PhaseCache& cache);

/// The rig options every teleoperation rig uses: the calibration markers on the robot (fTai).
RigOptions markerRig(const std::string& out_dir, const std::string& scene_name);

}  // namespace vhmmt::chain

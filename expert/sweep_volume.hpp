// Freehand 3D ultrasound compounding: posed B-mode frames -> voxel volume (the paper's local
// visual model, Sec. II-A: "a pre-acquired US sweep ... re-sliced and rendered in real time",
// "all incoming frames are integrated into the pre-recorded sweep").
//
// Frames and conventions
//   s  follower base frame (the volume lives in s; the console and the predicted probe plane too)
//   u  ultrasound image frame: origin at the centre of the probe face, x lateral (image columns,
//      left to right), z along the beam into tissue (image rows, top to bottom), y = z cross x
//      (elevation, normal to the image plane).
//   v  voxel frame: voxel (i, j, k) has its centre at v-point (i sx, j sy, k sz), spacing()
//      = (spacing_m, spacing_m, spacing_z_m or spacing_m); sTv is rigid.
//   Pixel (col c, row r) of a W x H image has its centre at
//      u-point ( x0 + c * spacing_lateral, 0, z0 + r * spacing_axial )
//   with, by default (ImageGeometry::centred), x0 = -(W - 1)/2 * spacing_lateral and
//   z0 = spacing_axial / 2 (the first row is half a pixel below the probe face).
// Units: metres everywhere; the NRRD writer converts to millimetres at the file boundary.
//
// Memory: 13 bytes per voxel (float sum and weight interleaved, uint8 display, uint32 reslice quads), plus
// 4 more with latest-wins weighting.
// Voxel storage for display/reslicing is uint8 with 0 reserved for "empty" (not swept and not
// hole-filled); measured intensities are stored as max(1, round(mean)), i.e. grey level 0 is
// shown as 1. The accumulators (sum, weight) are float.
#pragma once

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "expert/compression.hpp"

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace vhmmt::expert {

/// Geometry of a 2D ultrasound image in the u frame (see file comment). Metres.
struct ImageGeometry {
  int width = 256;   ///< lateral pixels (columns)
  int height = 384;  ///< axial pixels (rows)
  double spacing_lateral_m = 0.038 / 256;
  double spacing_axial_m = 0.050 / 384;
  double x0_m = -(256 - 1) / 2.0 * (0.038 / 256);  ///< u.x of the centre of column 0
  double z0_m = 0.5 * (0.050 / 384);               ///< u.z of the centre of row 0

  /// W x H image centred laterally on the probe axis, first row half a pixel deep.
  static ImageGeometry centred(int width, int height, double spacing_lateral_m,
                               double spacing_axial_m);
  /// Default probe: 256 x 384 pixels over a 38 mm aperture and 50 mm depth.
  static ImageGeometry defaultProbe() { return centred(256, 384, 0.038 / 256, 0.050 / 384); }

  /// Centre of pixel (c, r) in the u frame (m).
  Eigen::Vector3d pixelToProbe(double c, double r) const {
    return {x0_m + c * spacing_lateral_m, 0.0, z0_m + r * spacing_axial_m};
  }
  /// Throws std::invalid_argument naming the bad field.
  void validate() const;
};

/// One posed 2D frame as the expert side receives it (the lead converts the simulator's frame).
struct PosedImage {
  cv::Mat1b image;                                      ///< rows = axial, cols = lateral
  Eigen::Isometry3d sTu = Eigen::Isometry3d::Identity();  ///< image frame u in base s
  double spacing_lateral_m = 0.038 / 256;
  double spacing_axial_m = 0.050 / 384;
  int64_t utime = 0;  ///< acquisition time (us)
  /// Depth of the probe face below the patient's surface along the beam when the frame was taken
  /// (m; indentationAlongBeam). Used only with SweepVolumeConfig::compression enabled.
  double indentation_m = 0.0;

  /// Centred geometry (ImageGeometry::centred) for this image's size and spacing.
  ImageGeometry geometry() const {
    return ImageGeometry::centred(image.cols, image.rows, spacing_lateral_m, spacing_axial_m);
  }
};

/// Regular voxel grid with a rigid pose in s. Voxels may be finer along v z than along v x, v y
/// (spacing_z_m): for a probe that looks down v z, the axial speckle grain (~0.19 mm FWHM) is
/// finer than the lateral one and than the frame spacing (docs/ultrasound.md, preview fidelity).
struct VolumeGrid {
  Eigen::Isometry3d sTv = Eigen::Isometry3d::Identity();  ///< voxel (0,0,0) centre at sTv.translation()
  double spacing_m = 0.0003;  ///< voxel edge along v x and v y (and v z if spacing_z_m is 0)
  double spacing_z_m = 0.0;   ///< voxel edge along v z; 0 = spacing_m (cubic voxels)
  int nx = 0, ny = 0, nz = 0;

  size_t voxelCount() const { return size_t(nx) * size_t(ny) * size_t(nz); }
  /// Voxel edges (m) along v x, y, z.
  Eigen::Vector3d spacing() const {
    return {spacing_m, spacing_m, spacing_z_m > 0 ? spacing_z_m : spacing_m};
  }
  /// Continuous voxel index of a point in s.
  Eigen::Vector3d sToIndex(const Eigen::Vector3d& p_s) const {
    return (sTv.inverse() * p_s).cwiseQuotient(spacing());
  }
  /// Point in s of a (continuous) voxel index.
  Eigen::Vector3d indexToS(const Eigen::Vector3d& ijk) const { return sTv * ijk.cwiseProduct(spacing()); }
  /// Grid whose axes are the columns of sRv, spacing `spacing_m` (`spacing_z_m` along v z, 0 =
  /// spacing_m), that contains all pixel centres of `frames` plus `margin_m` on every side.
  /// Throws std::invalid_argument on an empty sweep, a non-positive spacing, a negative
  /// spacing_z_m, or more than `max_voxels` voxels (naming the dimensions).
  static VolumeGrid fromSweep(const std::vector<PosedImage>& frames, double spacing_m,
                              double margin_m,
                              const Eigen::Matrix3d& sRv = Eigen::Matrix3d::Identity(),
                              size_t max_voxels = size_t(1) << 27, double spacing_z_m = 0.0);
};

enum class Splatting {
  kNearest,    ///< pixel nearest neighbour: each pixel adds to its nearest voxel (PLUS default)
  kTrilinear,  ///< each pixel is distributed over its 8 neighbouring voxels, trilinear weights
};

struct SweepVolumeConfig {
  Splatting splatting = Splatting::kTrilinear;
  /// Slice thickness used in compounding: each pixel is spread along its frame's elevational
  /// axis (u y) with a Gaussian of this sigma (m), sampled every spacing_m to 2.5 sigma, so that
  /// frames ~0.9 mm apart fill the voxels between them without stripes (a Gaussian summed over
  /// frames d apart ripples by exp(-pi^2 sigma^2 / d^2): 3 % at sigma = 0.6 d; the probe's slice
  /// is ~0.8 mm FWHM at its elevation focus, docs/ultrasound.md). 0 = an infinitely thin plane.
  double slice_sigma_m = 0.0005;
  /// Slice sigma for integrateLive() (m). 0 (default): live frames are integrated as thin planes
  /// (~14x cheaper: 1.5 ms instead of ~20 ms per frame here); they refresh the content around
  /// the probe, where stripes between sweep frames do not arise.
  double live_slice_sigma_m = 0.0;
  /// 0 = plain mean compounding over all frames. In (0, 1]: "latest wins" weighting — the first
  /// time a new frame touches a voxel, the voxel's accumulated sum and weight are multiplied by
  /// (1 - latest_weight); 1 replaces old content by the newest frame entirely.
  double latest_weight = 0.0;
  /// Hole filling: empty voxels with a measured voxel within this Chebyshev radius (voxels) get
  /// the tent-kernel-weighted mean of the measured voxels around them (normalised convolution).
  /// 0 disables hole filling.
  int fill_radius_vox = 2;
  /// A hole is filled only if the kernel weight of measured neighbours is at least this fraction
  /// of the weight of the full kernel (keeps the filled region from growing past sweep edges).
  double fill_min_fraction = 0.02;
  /// Hole-filling radius used by integrateLive(). 0 (default) = live frames only update voxels
  /// they measured (a live frame's pixels are denser than the voxels, so its own plane has no
  /// holes) and leave hole-filled voxels as they are: ~10x cheaper per live frame.
  int live_fill_radius_vox = 0;
  /// integrateLive() bins each live frame N x N (box mean) before compounding, N in [1, 8]; 1 =
  /// every pixel. The default 2 brings the probe's 0.148 x 0.130 mm pixels to about the voxel
  /// pitch (0.3 mm): trilinear splatting averages over a voxel anyway, and 4x fewer pixels are
  /// splatted (docs/visual_model.md). Each image axis is binned by the largest factor <= N that
  /// divides its size and keeps its pixels within the pitch of the voxel axes it runs along
  /// (coarser pixels would leave holes): voxels finer along the beam keep the axial pixels.
  int live_pixel_bin = 2;
  /// The expert station integrates a live frame only if it was acquired in contact: at least this
  /// probe force (N). The console replay (video/) applies the same rule to the logged frames.
  double live_min_contact_force_n = 0.5;
  /// The tissue's compression under the probe (compression.hpp): with it enabled, frames are
  /// compounded undeformed (each by its PosedImage::indentation_m) and reslice() compresses the
  /// preview to the indentation it is asked for. Disabled by default (the paper's system).
  TissueCompression compression;
};

/// Compounding statistics (for reports and benchmarks).
struct SweepVolumeStats {
  size_t frames = 0;
  size_t pixels_in = 0;       ///< pixels whose centre fell inside the grid
  size_t pixels_out = 0;      ///< pixels outside the grid (dropped)
  double integrate_s = 0.0;   ///< wall time spent in integrate()
  double refresh_s = 0.0;     ///< wall time spent in refresh()
};

/// One voxel's compounding accumulators: weighted intensity sum and weight (one 8-byte pair, so
/// that a splat touches one cache line per voxel, not two).
struct VoxelAccum {
  float sum = 0.0f;
  float weight = 0.0f;
};

/// Everything a SweepVolume accumulates, for saving it and restoring it bit for bit (the phase
/// cache): per-voxel sums and weights (acc), the display volume (hole filling included), latest-wins
/// stamps (empty unless latest_weight > 0), the frame counter and the statistics.
struct SweepVolumeState {
  VolumeGrid grid;
  SweepVolumeConfig config;
  std::vector<VoxelAccum> acc;
  std::vector<uint8_t> display;
  std::vector<uint32_t> stamp;
  uint32_t frame_id = 0;
  SweepVolumeStats stats;
};

class SweepVolume {
 public:
  SweepVolume(const VolumeGrid& grid, const SweepVolumeConfig& config = {});

  /// A volume restored from a saved state (quads rebuilt from the display volume); continuing
  /// to integrate frames into it gives the same voxels as into the volume it was saved from.
  /// Throws std::invalid_argument if an array's size does not match the grid.
  static SweepVolume fromState(SweepVolumeState&& st);
  /// A copy of everything fromState() needs (for tests and tools; the phase cache writes the
  /// arrays below without copying them).
  SweepVolumeState state() const {
    return SweepVolumeState{grid_, config_, acc_, display_, stamp_, frame_id_, stats_};
  }
  /// Read-only views of the accumulators, for saving (see SweepVolumeState).
  const std::vector<VoxelAccum>& accumulators() const { return acc_; }
  const std::vector<uint8_t>& display() const { return display_; }
  const std::vector<uint32_t>& stamps() const { return stamp_; }
  uint32_t frameId() const { return frame_id_; }

  /// Grid from the sweep poses (VolumeGrid::fromSweep), integrate all frames, refresh.
  /// spacing_z_m: voxel edge along v z (s z here), 0 = spacing_m.
  static SweepVolume fromSweep(const std::vector<PosedImage>& frames, double spacing_m = 0.0003,
                               double margin_m = 0.002, const SweepVolumeConfig& config = {},
                               double spacing_z_m = 0.0);

  /// Accumulates one frame (pixels outside the grid are dropped and counted). The display
  /// volume is not updated until refresh(). Throws std::invalid_argument on an empty image or
  /// non-positive spacing.
  void integrate(const PosedImage& frame) { integrate(frame, config_.slice_sigma_m); }
  /// Same with an explicit slice sigma (m; 0 = thin plane).
  void integrate(const PosedImage& frame, double slice_sigma_m);
  /// Integrate (binned live_pixel_bin, live_slice_sigma_m) + refresh of the touched voxels with
  /// live_fill_radius_vox: the call for each incoming live frame.
  void integrateLive(const PosedImage& frame);
  /// Recomputes display voxels (mean, then hole filling with fill_radius_vox) in the region
  /// touched since the last refresh, grown by the fill radius.
  void refresh() { refresh(config_.fill_radius_vox); }
  /// Same with an explicit radius; radius 0 updates measured voxels only and keeps the display
  /// value of unmeasured ones (earlier hole filling survives).
  void refresh(int fill_radius_vox);

  const VolumeGrid& grid() const { return grid_; }
  const SweepVolumeConfig& config() const { return config_; }
  /// Display volume, x fastest: index = i + nx * (j + ny * k). 0 = empty.
  const uint8_t* data() const { return display_.data(); }
  uint8_t at(int i, int j, int k) const {
    return display_[size_t(i) + size_t(grid_.nx) * (size_t(j) + size_t(grid_.ny) * size_t(k))];
  }
  /// Reslicing acceleration: for voxel (i,j,k) the 4 bytes (little endian) v(i,j,k), v(i+1,j,k),
  /// v(i,j+1,k), v(i+1,j+1,k) of the display volume, so a trilinear sample needs 2 loads.
  /// Stored in 4 x 4 (x, y) tiles of 64 bytes (one cache line) per z slice, so that planes
  /// stepping along x or y both stay local: index quadIndex(i,j,k); the quad of (i,j,k+1) is
  /// quadLayerStride() further. Kept in sync by refresh().
  const uint32_t* quads() const { return quad_.data(); }
  size_t quadIndex(int i, int j, int k) const {
    return size_t(k) * quad_layer_ + size_t(j >> 2) * quad_row_ + (size_t(i >> 2) << 4) +
           (size_t(j & 3) << 2) + size_t(i & 3);
  }
  size_t quadLayerStride() const { return quad_layer_; }
  size_t quadRowStride() const { return quad_row_; }  ///< per 4 rows (j >> 2)
  /// Accumulated weight of a voxel (0 = never measured).
  float weightAt(int i, int j, int k) const {
    return acc_[size_t(i) + size_t(grid_.nx) * (size_t(j) + size_t(grid_.ny) * size_t(k))].weight;
  }
  size_t nonEmptyVoxels() const;
  const SweepVolumeStats& stats() const { return stats_; }

  /// Writes the display volume as NRRD (uint8, raw, little endian) that 3D Slicer opens:
  /// "space: right-anterior-superior" with the s-frame axes written as the RAS axes, so
  /// Slicer's RAS coordinates (mm) equal s-frame coordinates x 1000; space origin = centre of
  /// voxel (0,0,0) in mm; space directions = columns of sRv x spacing() in mm. Atomic (temp file
  /// + rename). Throws std::runtime_error naming the path on I/O failure.
  void saveNrrd(const std::string& path) const;

 private:
  size_t idx(int i, int j, int k) const {
    return size_t(i) + size_t(grid_.nx) * (size_t(j) + size_t(grid_.ny) * size_t(k));
  }
  struct NoAlloc {};
  SweepVolume(const VolumeGrid& grid, const SweepVolumeConfig& config, NoAlloc);
  /// Marks voxel v touched since the last refresh (its bit, and its 64-voxel word in the list).
  void mark(size_t v) {
    uint64_t& word = touched_bits_[v >> 6];
    if (word == 0) touched_words_.push_back(uint32_t(v >> 6));
    const uint64_t bit = uint64_t(1) << (v & 63);
    touched_count_ += (word & bit) == 0;
    word |= bit;
  }
  /// Latest-wins weighting: the first touch of a voxel by a new frame fades what it held.
  void fade(size_t v);
  void add(size_t v, float value, float w);
  /// Adds to the x neighbours v and v + 1 (one 16-byte update of their accumulators).
  void addPair(size_t v, float value, float w0, float w1);
  /// Recomputes the quads of voxels whose 2x2 (x, y) footprint touches box [lo, hi].
  void updateQuads(const int lo[3], const int hi[3]);
  /// The quad of voxel (i,j,k) from the display volume (see quads()).
  uint32_t quadOf(int i, int j, int k) const;
  /// refresh(0) of the voxels touched since the last refresh only (their words, not the box): a
  /// live frame's dirty box is mostly voxels it never touched when the plane is oblique. Leaves
  /// the touched list empty and its bits clear.
  void refreshTouched();
  /// refresh(0) of the box lo..hi (voxels, inclusive): measured voxels show their mean, the
  /// others keep their display value.
  void refreshMeasured(const int lo[3], const int hi[3]);
  /// refresh(R > 0) of the box dlo..dhi: measured voxels show their mean, unmeasured ones the
  /// normalised convolution (tent of radius R voxels) over the apron box from alo, an voxels.
  void refreshFilled(int R, const int dlo[3], const int dhi[3], const int alo[3], const int an[3]);
  /// Writes display value d of voxel (i, j, k) into the four quads that hold it (see quads()).
  void setQuadBytes(int i, int j, int k, uint8_t d);
  /// integrate(), with refreshTouched() after every refresh_rows image rows (0: never).
  void integrateRows(const PosedImage& frame, double slice_sigma_m, int refresh_rows);
  static constexpr int kLiveRefreshRows = 16;  // a live frame's rows between two refreshes
  void clearTouched();
  /// Adds one pixel at continuous voxel position q; false if it lies outside the grid.
  bool splat(const Eigen::Vector3d& q, float value, float w);

  VolumeGrid grid_;
  SweepVolumeConfig config_;
  std::vector<VoxelAccum> acc_;
  std::vector<uint32_t> stamp_;  // last frame id that touched the voxel (latest-wins only)
  std::vector<uint8_t> display_;
  std::vector<uint32_t> quad_;
  size_t quad_row_ = 0, quad_layer_ = 0;
  uint32_t frame_id_ = 0;
  int dirty_lo_[3], dirty_hi_[3];  // inclusive voxel box touched since the last refresh
  bool dirty_ = false;
  // the voxels touched since the last refresh: one bit per voxel, the list of nonzero 64-bit
  // words (at most voxels / 64 entries) and the number of set bits
  std::vector<uint64_t> touched_bits_;
  std::vector<uint32_t> touched_words_;
  size_t touched_count_ = 0;
  SweepVolumeStats stats_;
};

/// A NRRD file read back (header fields and uint8 raw data); for tests and tools.
struct NrrdVolume {
  int sizes[3] = {0, 0, 0};
  std::string type, encoding, endian, space;
  Eigen::Vector3d space_origin_mm = Eigen::Vector3d::Zero();
  Eigen::Matrix3d space_directions_mm = Eigen::Matrix3d::Zero();  ///< column a = axis a
  std::vector<uint8_t> data;                                      ///< x fastest
  uint8_t at(int i, int j, int k) const {
    return data[size_t(i) + size_t(sizes[0]) * (size_t(j) + size_t(sizes[1]) * size_t(k))];
  }
  /// Space coordinate (mm) of voxel index (i, j, k).
  Eigen::Vector3d indexToSpaceMm(const Eigen::Vector3d& ijk) const {
    return space_origin_mm + space_directions_mm * ijk;
  }
};

/// Reads a 3D uint8 raw NRRD as written by SweepVolume::saveNrrd (attached data, "encoding:
/// raw"). Throws std::runtime_error naming the path and the offending field.
NrrdVolume readNrrd(const std::string& path);

}  // namespace vhmmt::expert

// Re-slicing the sweep volume at the predicted probe plane: the paper's delay-free preview
// ("the corresponding US plane is re-sliced from the pre-recorded sweep", Sec. II-A).
//
// For each pixel of the requested image geometry (same convention as the probe image, see
// sweep_volume.hpp) the volume is sampled with trilinear interpolation. Implementation: the
// plane is mapped once into voxel coordinates; each row is clipped analytically against the
// volume box (pixels outside are empty without being visited), and inside the row the voxel
// position advances by a constant fixed-point step (16 fractional bits, 8-bit interpolation
// weights) — no per-pixel matrix multiply. Voxels are read as packed 2x2 "quads" (2 loads per
// sample); on CPUs with AVX2 (runtime check) 8 pixels are sampled per step with dword gathers.
//
// Empty handling: a voxel value 0 means "not swept". If all 8 neighbours are non-empty the
// pixel is interpolated normally; if some are empty it is the weighted mean of the non-empty
// ones provided they carry at least half of the trilinear weight, otherwise the pixel is empty.
// Empty pixels have image value 0 and mask 0; valid pixels have mask 255.
#pragma once

#include "expert/sweep_volume.hpp"

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

namespace vhmmt::expert {

struct ResliceResult {
  cv::Mat1b image;         ///< height x width, 0 where empty
  cv::Mat1b mask;          ///< 255 = inside the swept (filled) region, 0 = empty
  double coverage = 0.0;   ///< fraction of pixels with mask 255, in [0, 1]
};

/// Re-slices `volume` at the image plane sTu (frame u in base s) with geometry `geom`.
/// `image` and `mask` are (re)allocated to geom.height x geom.width only if needed, so repeated
/// calls with the same outputs do not allocate. Returns the coverage fraction.
/// With the volume's compression model enabled (SweepVolumeConfig::compression), the slice shows
/// the tissue as compressed by a probe face `indentation_m` below the surface (each row samples
/// the undeformed volume where its tissue lies); otherwise indentation_m is ignored.
/// Throws std::invalid_argument on an invalid geometry.
double reslice(const SweepVolume& volume, const Eigen::Isometry3d& sTu, const ImageGeometry& geom,
               cv::Mat1b& image, cv::Mat1b& mask, double indentation_m = 0.0);

/// Convenience overload returning a fresh result.
ResliceResult reslice(const SweepVolume& volume, const Eigen::Isometry3d& sTu,
                      const ImageGeometry& geom = ImageGeometry::defaultProbe(), double indentation_m = 0.0);

/// True if reslice() uses the AVX2 path on this CPU (else the scalar fixed-point path; both
/// give identical results).
bool resliceUsesSimd();
/// Enables/disables the SIMD path (default enabled when available; for tests and benchmarks;
/// not thread-safe, call before slicing).
void setResliceSimd(bool enabled);

/// Reference implementation (double precision, per-pixel transform, no fixed point): for tests.
double resliceReference(const SweepVolume& volume, const Eigen::Isometry3d& sTu,
                        const ImageGeometry& geom, cv::Mat1b& image, cv::Mat1b& mask, double indentation_m = 0.0);

}  // namespace vhmmt::expert

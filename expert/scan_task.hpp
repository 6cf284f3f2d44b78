// The paper's evaluation metrics for the scanning task (Sec. II-C): the vessel is segmented in
// each B-mode frame as an ellipse; its centroid's lateral offset from the image centre (how well
// the operator kept the vessel centred, Table III, pixels) and its eccentricity
// e = sqrt(1 - a^2 / b^2), a minor and b major semi-axis (a proxy for the applied force,
// Table IV) are recorded per frame.
#pragma once

#include <opencv2/core.hpp>

#include <vector>

namespace vhmmt::expert {

struct VesselSegmentationConfig {
  double blur_sigma_px = 2.0;       ///< Gaussian pre-filter against speckle
  /// Lumen threshold = dark_fraction x median of the filtered image (auto, gain independent);
  /// if fixed_threshold >= 0 it is used instead (grey level).
  double dark_fraction = 0.6;
  int fixed_threshold = -1;
  int morph_radius_px = 2;          ///< opening then closing of the dark mask
  double min_area_px = 60.0;        ///< smaller dark blobs are speckle
  /// Candidates whose centroid is farther than this fraction of the image width from the image
  /// centre are ignored; among the rest the largest wins.
  double max_centre_distance_frac = 0.45;
  bool reject_border_blobs = true;  ///< dark regions touching the image edge (lost coupling)
};

struct VesselEllipse {
  bool found = false;
  cv::RotatedRect ellipse;       ///< cv::fitEllipse result (full axes) in pixels (isotropic fit)
  cv::Point2d centroid_px;       ///< ellipse centre (col, row)
  double semi_minor_px = 0.0;    ///< a
  double semi_major_px = 0.0;    ///< b
  double semi_minor_m = 0.0;     ///< a in metres (fit in metric coordinates; 0 without spacing)
  double semi_major_m = 0.0;     ///< b in metres
  /// sqrt(1 - a^2/b^2), 0 = circle. With both pixel spacings given, from the metric fit
  /// (pixels are not square in general: 38/256 mm x 50/384 mm by default); else in pixels.
  double eccentricity = 0.0;
  double lateral_offset_px = 0.0;  ///< centroid col - image centre col ((cols - 1) / 2), + = right
  double lateral_offset_m = 0.0;   ///< lateral_offset_px x lateral pixel spacing
  double area_px = 0.0;          ///< contour area
};

/// Segments the vessel lumen in one B-mode image (CV_8UC1, rows axial, cols lateral).
/// Pixel spacings (m) convert to metres; with both > 0 the ellipse is also fitted in metric
/// coordinates and the eccentricity comes from that fit. 0 = unknown (pixel-only results).
/// Throws std::invalid_argument for an empty or non-8-bit single-channel image.
VesselEllipse segmentVessel(const cv::Mat& bmode, double spacing_lateral_m = 0.0,
                            double spacing_axial_m = 0.0,
                            const VesselSegmentationConfig& config = {});

/// Sweep summary like the paper's Tables III/IV, over the frames where a vessel was found.
struct ScanTaskMetrics {
  int frames = 0, found = 0;
  double lateral_rmse_px = 0.0, lateral_rmse_m = 0.0;
  double eccentricity_mean = 0.0, eccentricity_std = 0.0;
};
ScanTaskMetrics summarizeScan(const std::vector<VesselEllipse>& per_frame);

}  // namespace vhmmt::expert

// What the simulated sonographer reads off one ultrasound panel (preview or delayed live image):
// up to two vessel lumens segmented as ellipses (expert::segmentVessel), whether the view is
// longitudinal (an elongated band across the image) and whether the bifurcation is in view (two
// lumens, or one merged lumen much wider than the large vessel). Image axes: lateral = u x
// (+ = right), axial = depth. Units m. The observation is exact; the operator adds its own
// perception noise and latency (see Sonographer).
#pragma once

#include <cstdint>

#include "expert/scan_task.hpp"
#include "chain/operator.hpp"

namespace vhmmt::op {

struct Lumen {
  expert::VesselEllipse ellipse;  ///< segmentVessel result (px and m)
  double lateral_m = 0.0;         ///< centroid offset from the image centre line, + = right
  double depth_m = 0.0;           ///< centroid depth below the probe face
  double half_width_m = 0.0;      ///< half of the ellipse's lateral extent
  double half_height_m = 0.0;     ///< half of the ellipse's axial extent
};

struct PerceptionConfig {
  expert::VesselSegmentationConfig seg = [] {
    expert::VesselSegmentationConfig c;
    c.reject_border_blobs = false;  // a longitudinal band crosses the whole image
    return c;
  }();
  /// A panel whose median grey is below this shows no coupled tissue (probe in the air).
  int min_median_grey = 8;
  /// Longitudinal band: lateral extent >= this fraction of the image width ...
  double band_min_width_frac = 0.6;
  /// ... and its major axis within this angle of the lateral axis (rad).
  double band_max_angle_rad = 0.35;
  /// Merged bifurcation lumen: half width >= this x the large vessel's radius.
  double merged_width_factor = 1.3;
  /// Blobs larger than this fraction of the image are shadow / lost coupling, not a lumen.
  double max_area_frac = 0.25;
  /// Dark blobs thinner than this (semi-minor axis, m) are speckle, not a lumen.
  double min_lumen_semi_minor_m = 0.0009;
};

struct ImageObservation {
  bool shown = false;      ///< the panel shows an image
  bool coupled = false;    ///< tissue visible (not a black, uncoupled image)
  int n_lumens = 0;        ///< 0..2, lumen[0] the larger
  Lumen lumen[2];
  bool longitudinal = false;  ///< lumen[0] is a band across the image
  bool bifurcation = false;   ///< two lumens, or one merged lumen wider than the large vessel
  double width_m = 0.0;       ///< image width (m)
  double capture_time_s = 0.0;  ///< when the content was acquired (shown time - age)
  std::int64_t seq = 0;
};

/// Reads one panel. `large_radius_m` is the large vessel's radius from the layout.
ImageObservation observeImage(const chain::ShownImage& img, double shown_time_s,
                              double large_radius_m, const PerceptionConfig& cfg = {});

/// Lateral gap between two lumens (m): centre distance minus both half widths (< 0 overlap).
double lumenGap(const ImageObservation& o);

}  // namespace vhmmt::op

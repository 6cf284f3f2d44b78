// Fast, physically grounded B-mode ultrasound simulator for a linear probe over the phantom.
//
// Model (details, assumptions and measured numbers in docs/ultrasound.md):
//  - Probe: BK 14L3-class linear array (assumed: 128 elements at 0.3 mm pitch, 64-element active
//    sub-aperture, centre frequency 10 MHz, 60 % pulse-echo fractional bandwidth, one transmit
//    focus at 25 mm, dynamic receive focusing at F# >= 1.5). Image: 38 mm wide, 50 mm deep,
//    256 lateral x 384 axial pixels.
//  - Image plane = the x-z plane of the ultrasound frame u (origin at the probe-face centre, x
//    lateral, y elevational, z along the beam into tissue). Pixel (row i, col j) is centred at
//    u = (-width/2 + (j + 0.5) dx, 0, (i + 0.5) dz): row 0 touches the probe face, column 0 is at
//    u's -x side.
//  - Echo: tissue-fixed point scatterers (one per cell of a lattice fixed in the phantom frame p,
//    position jittered over the cell and complex Gaussian amplitude from a hash of the cell, so
//    the same tissue looks the same from any view, with no lattice artefacts), scaled by the
//    local reflectivity (gel background, bright vessel walls with a specular angle term,
//    anechoic lumen), weighted by the two-way elevational beam of the lens (slice thickness) and
//    splatted at their continuous positions onto an axially oversampled grid, then filtered by
//    a separable Gaussian PSF: the baseband envelope of a Gaussian-modulated pulse axially and a
//    depth-dependent two-way (transmit x receive) Gaussian beam laterally.
//  - Focal-zone brightness, partial TGC with sliders, electronic noise floor, lens reverberation
//    and ring-down when uncoupled, refraction shadows below vessel edges: config switches.
//  - Frequency-dependent attenuation along each scan line (gel and blood rates: posterior
//    enhancement below lumens), time-gain compensation of the gel rate, additive electronic
//    noise amplified by the TGC, log compression over a dynamic range through a lookup table.
//  - Coupling: per lateral column from ContactState::lateral_coupling; a column that leaves the
//    gel (air gap, block edge) goes black below that point.
//  - Compression: the probe's indentation is spread into a depth-decaying axial displacement
//    field that vanishes at the block's base (1-D elastic layer on a rigid base), and vessels
//    flatten along the beam by pressure: p(d) = F / ((L + d)(B + d)) (2:1 load spread of the
//    probe-face force), minor-axis factor f = 1 - c p / (p + P_c) (P_c =
//    tissue.vessel_compliance_pa, c = vessel compliance), perimeter kept: b = r sqrt(2 - f^2).
//
// One simulator per thread (it owns scratch buffers). Independent of mjData: inputs are plain
// poses and a ContactState.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "comm/time.hpp"
#include "sim/phantom.hpp"
#include "sim/ultrasound_config.hpp"
#include "sim/world.hpp"  // ContactState (plain struct)

namespace vhmmt::sim {

/// What the simulator needs each frame. Frames: world w, phantom p, ultrasound u.
struct UltrasoundInput {
  Eigen::Isometry3d wTp = Eigen::Isometry3d::Identity();  ///< phantom in world
  Eigen::Isometry3d wTu = Eigen::Isometry3d::Identity();  ///< probe (image plane) in world
  ContactState contact;    ///< normal_force_n, in_contact and lateral_coupling are used
  utime_t time_us = 0;     ///< copied into the frame
  uint64_t noise_seed = 0; ///< electronic-noise realisation (use the frame index for a live feed)
};

struct UltrasoundFrame {
  /// B-mode image, CV_8UC1, axial_px rows x lateral_px cols (row 0 at the probe face).
  cv::Mat image;
  /// Linear envelope amplitude after TGC, before log compression (CV_32F, same size; units: the
  /// gel background's RMS scatter amplitude is background_echo). Empty unless keep_envelope.
  cv::Mat envelope;
  Eigen::Isometry3d wTu = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d wTp = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d pTu = Eigen::Isometry3d::Identity();
  utime_t time_us = 0;
  double pixel_spacing_lateral_m = 0.0;  ///< along u x (image columns)
  double pixel_spacing_axial_m = 0.0;    ///< along u z (image rows)
  double width_m = 0.0, depth_m = 0.0;
  double normal_force_n = 0.0;
  double indentation_m = 0.0;  ///< probe-face centre below the undeformed surface, along the beam
  bool in_contact = false;
};

class UltrasoundSimulator {
 public:
  /// @throws std::invalid_argument naming the offending config field and value.
  explicit UltrasoundSimulator(const PhantomSpec& phantom, const UltrasoundConfig& cfg = {});

  /// Renders one frame into `out` (buffers reused between calls). Deterministic: identical
  /// inputs give identical images.
  void simulate(const UltrasoundInput& in, UltrasoundFrame* out);
  UltrasoundFrame simulate(const UltrasoundInput& in);

  const UltrasoundConfig& config() const { return cfg_; }
  const PhantomSpec& phantom() const { return phantom_; }
  double pixelSpacingLateral() const { return dx_; }
  double pixelSpacingAxial() const { return dz_; }
  /// Two-way lateral PSF sigma (m) at image row i and the axial PSF sigma (m), display filter
  /// excluded.
  double lateralPsfSigma(int row) const { return lat_sigma_m_[row]; }
  double axialPsfSigma() const { return ax_sigma_m_; }
  /// Two-way elevational beam sigma (m) at image row i (the slice thickness).
  double elevationPsfSigma(int row) const { return elev_sigma_m_[row]; }

  /// Contact pressure (Pa) at undeformed depth d (m) below the surface for normal force F (N):
  /// F / ((L + d)(B + d)), L x B the probe face.
  double pressureAtDepth(double force_n, double depth_m) const;
  /// Vessel minor-axis fraction f (1 = round) under pressure p for compliance c.
  double minorAxisFraction(double pressure_pa, double compliance) const;
  /// Image depth (m, along u z) at which tissue lying at undeformed depth d below the surface
  /// appears when the probe face is `indentation_m` below the undeformed surface.
  double imageDepthOf(double depth_m, double indentation_m) const;
  /// Pixel (col, row) as doubles (pixel centres at integers) of a point in the u frame's x-z
  /// plane, no deformation. Inverse: pointOfPixel.
  Eigen::Vector2d pixelOf(double x_u, double z_u) const;
  Eigen::Vector2d pointOfPixel(double col, double row) const;

 private:
  struct Segment {
    Eigen::Vector3d a_p, b_p;  // endpoints, phantom frame
    double radius, wall, compliance;
  };

  void buildLut();
  void buildKernels();
  void buildElevation();
  void buildReverb();
  void buildTgc();
  /// The tissue-fixed scatterer amplitudes and cell hashes, and the electronic noise field, from
  /// the config's speckle seed.
  void buildRandomFields();
  /// Sizes the fine-grid window and the per-frame scratch buffers (after buildKernels).
  void allocateScratch();
  double displacement(double d, double delta) const;  // axial displacement at depth d
  void mapRows(double delta_c);
  void classifyVessels(const Eigen::Isometry3d& pTu, double delta_c, double force);
  /// A vessel segment against the beam (phantom frame): its axis t, the squash direction m (the
  /// beam direction's part normal to t), n = t x m, and the semi-axis factors along m and n
  /// (flattened under the probe's pressure) at its ends a and b.
  struct SegmentShape {
    Eigen::Vector3d t_hat, m_hat, n_hat;
    double fma, fna, fmb, fnb;
  };
  /// The image pixels a segment can reach: rows [i0, i1], columns [j0, j1].
  struct PixelWindow {
    int i0, i1, j0, j1;
  };
  /// The shape of segment s with unit axis t_hat under beam direction ez (p frame), its ends at
  /// undeformed depths za, zb (m) below the surface under normal force `force` (N).
  SegmentShape segmentShape(const Segment& s, const Eigen::Vector3d& t_hat, const Eigen::Vector3d& ez,
                            double za, double zb, double force) const;
  /// The pixel window of segment s with ends a_u, b_u (u frame, m); false if it misses the image.
  bool segmentWindow(const Segment& s, const SegmentShape& sh, const Eigen::Vector3d& a_u,
                     const Eigen::Vector3d& b_u, PixelWindow* win) const;
  /// Marks lumen and wall pixels (vcls_) and wall incidence (cosang_) of segment s (axis D, p
  /// frame, m) in its pixel window.
  void rasterSegment(const Eigen::Isometry3d& pTu, const Segment& s, const Eigen::Vector3d& D,
                     const SegmentShape& sh, const PixelWindow& win);
  void reflectivityRows(const Eigen::Isometry3d& pTu);
  void buildDepthLut();
  /// A depth band of the fine grid: the cells whose centre lies at undeformed depths (u z)
  /// [z_lo, z_hi), splatted into the window that starts at fine row org (padded); blocks outside
  /// the window's fine rows [r_lo, r_hi) are dropped.
  struct Band {
    int r_lo = 0, r_hi = 0, org = 0;
    double z_lo = 0.0, z_hi = 0.0;
  };
  double depthOfFineRow(int r) const;
  double fineRowOfDepth(double z) const;
  double jitterReachZ(const Eigen::Isometry3d& pTu) const;
  void splatScatterers(const Eigen::Isometry3d& pTu, const Band& band);
  void applyReflectivity(int r_begin, int r_end, int org);
  void columnCoupling(const ContactState& contact);
  void beginImage(uint64_t noise_seed, UltrasoundFrame* out);
  void imageRow(int i, const float* top, UltrasoundFrame* out);
  void renderBands(const Eigen::Isometry3d& pTu, UltrasoundFrame* out);

  PhantomSpec phantom_;
  UltrasoundConfig cfg_;
  int W_, H_;        // image columns, rows
  int OS_, HF_;      // axial oversampling, fine rows
  int KL_, KA_;      // lateral half width (max, image px) / axial half width (fine rows)
  int PADF_;         // fine-grid padding rows
  int stride_;       // padded row stride of the fine grid (KL_ + W + KL_ + 1)
  double dx_, dz_, dzf_;
  double ax_sigma_m_;
  std::vector<double> lat_sigma_m_, elev_sigma_m_;
  std::vector<float> lat_kernel_;  // H_ x (2 KL_ + 1), unit L2 norm per row
  std::vector<int> lat_half_;      // per-row half width
  std::vector<float> ax_kernel_;   // 2 KA_ + 1 (fine rows), unit L2 norm
  std::vector<float> elev_reach_;  // per image row: elevational half-thickness of the slab (m)
  std::vector<float> slab_reach_;  // per image row i: the largest elev_reach_ over rows i +- 1
  std::vector<float> focal_amp_;   // per row amplitude factor (focal gain)
  std::vector<float> tgc_;         // per row TGC amplitude (attenuation compensation and sliders)
  std::vector<float> rev_c_, rev_u_, rev_tex_;  // reverberation: row profiles, column texture
  std::vector<float> gauss_;                // complex Gaussian table (re, im interleaved)
  std::vector<uint32_t> hash_[3];           // tabulation hash of lattice cell indices, per p axis
  std::vector<float> noise_re_, noise_im_;  // complex Gaussian noise field
  std::vector<uint8_t> lut_;                // power (float bits >> 17) -> grey
  std::vector<Segment> segments_;
  // scratch
  std::vector<float> fgrid_;                // window of the fine complex scatterer grid (padded rows),
                                            // (re, im) interleaved (renderBands)
  size_t noise_off_ = 0;                    // this frame's offset into the noise field
  std::vector<float> rowc_;                 // one axially filtered row (padded, complex interleaved)
  std::vector<float> reflx_;                // one row of reflectivity per fine-grid float
  std::vector<float> cosang_;               // wall incidence |cos| per pixel
  std::vector<uint8_t> vcls_;               // vessel class: 0 none, 1 wall, 2 lumen
  std::vector<float> cls_row_;              // one row of vcls_ as floats (reflectivityRows)
  std::vector<float> refl_;                 // reflectivity per pixel
  std::vector<float> step_;                 // per-pixel amplitude transmission (attenuation, shadow)
  std::vector<float> iq_;                   // one row of IQ, (re, im) interleaved
  std::vector<float> pw_;                   // one row of power
  std::vector<float> row_z0_;               // undeformed u-depth per row
  std::vector<float> zlut_;                 // undeformed u-depth -> fine row
  float zlut_z0_ = 0.0f, zlut_inv_ = 0.0f;
  std::vector<float> col_att_, col_cpl_;    // per-column amplitude factor / coupling
};

/// The electronic-noise realisation (UltrasoundInput::noise_seed) of frame `index` of a run
/// seeded `run_seed`: the frames of a feed differ, and so do the feeds of two run seeds.
inline uint64_t frameNoiseSeed(uint64_t run_seed, uint64_t index) { return index ^ (run_seed * 0xD6E8FEB86659FD93ull); }

/// The simulator's input from the scene's current state (World::forward or step done):
/// phantom pose, probe pose, contact and simulated time.
inline UltrasoundInput ultrasoundInputFromWorld(const World& world, uint64_t noise_seed = 0) {
  UltrasoundInput in;
  in.wTp = world.phantomPose();
  in.wTu = world.probePose();
  in.contact = world.contact();
  in.time_us = world.timeUs();
  in.noise_seed = noise_seed;
  return in;
}

/// CRC-32 (ISO 3309, as PNG chunks use it) of n bytes.
uint32_t pngCrc32(const uint8_t* data, size_t n);
/// Writes `image` as PNG with a pHYs chunk: dx_m, dy_m = pixel size (m) along columns / rows,
/// stored as pixels per metre. Not atomic. Returns false if encoding or writing fails.
bool writePngWithPixelSize(const std::string& path, const cv::Mat& image, double dx_m, double dy_m);

/// Writes the B-mode image as PNG (pHYs chunk: the true pixel size) and a JSON sidecar (same path, extension .json) with wTu, wTp,
/// pTu (4x4 row-major), time_us, pixel spacing (m), width/depth (m), force (N), indentation (m),
/// in_contact. Atomic (temp file + rename). @throws std::runtime_error naming the path.
void saveUltrasoundFrame(const std::string& path_png, const UltrasoundFrame& frame);

}  // namespace vhmmt::sim

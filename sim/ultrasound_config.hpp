// The B-mode simulator's settings (sim::UltrasoundSimulator, docs/ultrasound.md), apart from the
// simulator so that a scenario can hold them without OpenCV or MuJoCo (chain/spec.hpp).
#pragma once

#include <cstdint>
#include <vector>

namespace vhmmt::sim {

struct UltrasoundConfig {
  // image geometry
  int lateral_px = 256;         ///< image columns
  int axial_px = 384;           ///< image rows
  double width_m = 0.038;       ///< lateral field of view (= array aperture, 128 x 0.3 mm)
  double depth_m = 0.050;       ///< imaging depth below the probe face
  // transducer
  double center_frequency_hz = 10.0e6;
  double fractional_bandwidth = 0.6;  ///< pulse-echo -6 dB bandwidth / centre frequency
  double element_pitch_m = 0.0003;
  int active_elements = 64;           ///< sub-aperture used per scan line
  double transmit_focus_m = 0.025;
  double receive_f_number_min = 1.5;  ///< dynamic receive aperture grows until it is full
  /// Lateral beam widening by the apodization of the transmit and receive apertures (a Hann-like
  /// window widens the main lobe of a uniform aperture by ~1.3-1.6x).
  double apodization_widening = 1.5;
  /// Display anti-alias filter (pixels, Gaussian sigma) added in quadrature to the PSF: the
  /// scanner low-passes the envelope before decimating to display pixels.
  double display_sigma_px = 0.5;
  // elevational beam (acoustic lens): the slice has a thickness
  bool elevation_profile = true;  ///< off: the slice is one cell thick (cell centres within h/2), uniform weight
  double elevation_aperture_m = 0.0028;  ///< element height
  double elevation_focus_m = 0.020;     ///< lens focus
  double elevation_extent_sigmas = 2.0;  ///< scatterers beyond this many two-way sigmas are skipped
  /// Scatterers are splatted onto rows dz / axial_oversample apart (odd; 3 gives >= 2 samples
  /// per FWHM of the axial pulse), then filtered and decimated to the image rows.
  int axial_oversample = 3;
  /// Focal zone brightness: echo power scales with the elevational beam's concentration,
  /// sigma_y(focus) / sigma_y(z).
  bool focal_gain = true;
  // probe face (for the contact pressure and the coupling columns)
  double probe_face_lateral_m = 0.040;
  double probe_face_elevational_m = 0.010;
  // signal chain
  double dynamic_range_db = 50.0;
  double gain_db = -15.0;         ///< mean gel background power sits at gain_db (0 dB = white)
  double tgc_compensation = 0.9;  ///< fraction of the gel's round-trip attenuation the TGC undoes
  /// Extra TGC gain (dB) at equally spaced depths from 0 to depth_m (the scanner's sliders,
  /// linearly interpolated); empty = none.
  std::vector<double> tgc_slider_db;
  /// The TGC's range: compensation plus sliders give at most this much gain (dB). Below the
  /// tissue (a deep image, strong attenuation, a high frequency) the TGC would otherwise raise
  /// the electronic noise without bound into a white image; a scanner's TGC spans ~40-60 dB.
  double tgc_max_db = 60.0;
  bool electronic_noise = true;
  double noise_floor_db = -70.0;  ///< electronic noise power before TGC, re. gel background
  double blood_attenuation_db_per_cm_mhz = 0.15;
  double wall_specular_min = 0.35;  ///< wall echo at grazing incidence / at normal incidence
  // reverberation in the lens under the probe face; ring-down when uncoupled
  bool reverberation = true;
  double reverb_spacing_m = 0.0009;       ///< apparent depth of one lens round trip
  int reverb_bounces = 12;
  double reverb_coupled_amplitude = 1.0;  ///< first band, coupled column, re. gel background
  double reverb_coupled_decay_db = 6.0;   ///< per bounce
  double reverb_uncoupled_amplitude = 4.0;  ///< first band, air at the face (ring-down)
  double reverb_uncoupled_decay_db = 2.5;
  // refraction shadows below vessel edges (grazing incidence on the wall)
  bool edge_shadow = true;
  double edge_shadow_db_per_mm = 6.0;  ///< loss per mm of wall path at grazing incidence
  // tissue-fixed scatterers: one per lattice cell, jittered inside it
  double lattice_spacing_m = 2.5e-4;
  double scatterer_jitter = 1.0;  ///< 1 = uniform over the cell, 0 = at the cell centre
  uint32_t speckle_seed = 0x5eed1234u;
  // compression
  double strain_decay_m = 0.015;  ///< decay length of the axial displacement below the probe
  double min_minor_axis_fraction = 0.1;  ///< a fully collapsed vessel keeps this much lumen
  /// Gel within this distance above the undeformed surface still counts as coupled (gel layer).
  double coupling_gel_m = 0.0003;
  /// Keep the linear envelope (after TGC, before log compression) in UltrasoundFrame::envelope.
  bool keep_envelope = false;
};

}  // namespace vhmmt::sim

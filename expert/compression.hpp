// Tissue compression in the expert's visual model: the paper's proposal that "the local sweep can
// be deformed in real time to simulate the compression due to the pressure" (Sec. IV).
//
// A probe face pressed delta below the undeformed surface displaces the tissue along the beam.
// The expert's model of it is a 1-D elastic layer of thickness H on a rigid base, loaded at the
// top: tissue at undeformed depth d moves by
//      u(d, delta) = delta * sinh((H - d) / L) / sinh(H / L)      (u(0) = delta, u(H) = 0)
// towards the base, L the decay length. A pixel at image depth z of a frame taken at indentation
// delta shows the tissue of undeformed depth d with z = d - delta + u(d, delta).
//
// The sweep volume holds the tissue undeformed: each frame's rows are moved along its beam by
// -u(d(z), delta) before compounding (sweep and live frames alike, each with its own delta), and
// the preview re-sliced at the commanded indentation moves its sampling rows by the same formula
// (a row at depth z samples the undeformed tissue at z - u). delta comes from the patient model:
// the depth of the probe face below the local surface, along the beam (indentationAlongBeam).
// H and L are the expert's prior about the patient (scenario keys teleop.sweep.compression.*),
// not measured by the system; a wrong prior leaves part of the displacement uncorrected.
#pragma once

#include <Eigen/Geometry>

#include <optional>
#include <vector>

namespace vhmmt::expert {

class PointCloudModel;

struct TissueCompression {
  bool enabled = false;          ///< false: frames and previews are used as they are (the paper's system)
  double decay_length_m = 0.015; ///< L: decay length of the axial displacement below the face
  double thickness_m = 0.06;     ///< H: tissue depth above a rigid base
  /// Indentations beyond this are clamped (the 1-D model does not hold for deep presses); must
  /// be below L tanh(H/L), where the modelled layer would fold over.
  double max_indentation_m = 0.01;
  /// The surface a face rests on: the patient model's points within this radius of the face
  /// centre (half the 40 mm face). The model's depth noise sets it: a preview's raw NCC on
  /// scenarios/preview_fidelity.yaml rose from 0.740 at 8 mm to 0.765 at 20 mm
  /// (docs/visual_model.md); a strongly curved patient would want less.
  double surface_radius_m = 0.02;

  /// Throws std::invalid_argument naming the field if enabled and a value is out of range.
  void validate() const;
  /// u(d, delta) in m (0 for delta <= 0 or d >= H).
  double displacement(double depth_m, double indentation_m) const;
  /// Per image row r (centre at depth z0 + r dz): the move along the beam (m) that brings the
  /// row to where its tissue lies undeformed, -u(d(z), delta). All zero if disabled or delta <= 0.
  void rowShifts(int rows, double z0_m, double dz_m, double indentation_m, std::vector<float>& shift_m) const;
};

/// Depth (m) of the probe face centre of sTu below the patient model's surface, along the beam
/// (u z): the plane fitted to the model's points within radius_m of the face centre (at most the
/// 1024 nearest). Negative above the surface; nullopt if fewer than 8 points are there or the beam
/// is within ~80 deg of the plane.
std::optional<double> indentationAlongBeam(const PointCloudModel& model, const Eigen::Isometry3d& sTu,
                                           double radius_m);

}  // namespace vhmmt::expert

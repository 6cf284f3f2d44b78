// ArUco markers in the MuJoCo scene, for the hand-eye calibration (paper Sec. II-B: markers on
// the robot and the end effector in known poses fTai, tracked by the RGB-D camera).
//
// Each marker is a thin textured box attached to a robot body (bodies are named after the URDF
// links; "world" for the worldbody). The marker frame a follows OpenCV's ArUco convention:
// origin at the centre of the black square, x to the right and y up in the printed image, z out
// of the printed face (towards a camera that sees the marker). The texture is the ArUco image
// (cv::aruco::drawMarker) with a white quiet zone around it.
//
// How MuJoCo 2.2.2 maps it: a 2D texture on a box is projected along the box's local z onto the
// +z face (texture u along +x, v along +y, one copy over the face when texrepeat = "1 1" and
// texuniform = "false"); verified by rendering and detecting the marker in
// tests/expert/calibration_render_slow_test.cpp. A box (not a plane) is used so that the marker
// also has a thickness and a back side.
#pragma once

#include <Eigen/Geometry>
#include <map>
#include <string>
#include <vector>

#include "sim/world.hpp"

namespace vhmmt::sim {

struct MarkerPlacement {
  int id = 0;                  ///< ArUco id in the dictionary
  std::string body;            ///< MuJoCo body (= URDF link) it is glued to, or "world"
  double size_m = 0.04;        ///< edge of the black square (what solvePnP needs)
  double quiet_zone_m = 0.008; ///< white border around the square, each side
  double thickness_m = 0.001;  ///< of the backing box
  /// Marker frame a in the body frame (for the flange body this is the paper's fTai).
  Eigen::Isometry3d bodyTa = Eigen::Isometry3d::Identity();
};

struct MarkerAssets {
  std::string assets_xml;                       ///< <texture>/<material> elements
  std::map<std::string, std::string> body_xml;  ///< body name -> <geom> elements
  std::vector<std::string> png_files;           ///< written textures
};

/// Draws each marker (cv::aruco::drawMarker + quiet zone) into out_dir/aruco_<dict>_<id>.png and
/// returns the MJCF snippets. dictionary: a cv::aruco::PREDEFINED_DICTIONARY_NAME
/// (default DICT_4X4_50). @throws std::runtime_error naming the file if a PNG cannot be written,
/// std::invalid_argument for an id outside the dictionary or non-positive sizes.
MarkerAssets buildMarkerAssets(const std::vector<MarkerPlacement>& markers, const std::string& out_dir,
                               int dictionary = 0, int pixels_per_bit = 20);
/// Appends the snippets to cfg.extra_assets_xml / cfg.extra_body_xml.
void addMarkersTo(WorldConfig& cfg, const MarkerAssets& assets);

/// A default set for the Panda + probe: markers on the probe holder (flange side), on the
/// flange and on the forearm links, facing roughly sideways/up so that the RGB-D camera sees
/// several of them over a range of poses. Poses are in the given link frames.
std::vector<MarkerPlacement> defaultRobotMarkers();

}  // namespace vhmmt::sim

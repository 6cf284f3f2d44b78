#include "sim/markers.hpp"

#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <filesystem>
#include <iomanip>
#include <sstream>
#include <stdexcept>

namespace vhmmt::sim {

namespace {
std::string num(double v) {
  std::ostringstream os;
  os << std::setprecision(10) << v;
  return os.str();
}
}  // namespace

MarkerAssets buildMarkerAssets(const std::vector<MarkerPlacement>& markers, const std::string& out_dir, int dictionary,
                               int pixels_per_bit) {
  if (pixels_per_bit < 2)
    throw std::invalid_argument("buildMarkerAssets: pixels_per_bit = " + std::to_string(pixels_per_bit) + " must be >= 2");
  const auto dict = cv::aruco::getPredefinedDictionary(dictionary);
  const int bits = dict->markerSize + 2;  // data bits + the black border
  std::filesystem::create_directories(out_dir);
  MarkerAssets out;
  std::ostringstream assets;
  for (const auto& mk : markers) {
    if (mk.id < 0 || mk.id >= dict->bytesList.rows)
      throw std::invalid_argument("marker id " + std::to_string(mk.id) + " is outside dictionary " +
                                  std::to_string(dictionary) + " (" + std::to_string(dict->bytesList.rows) + " ids)");
    if (!(mk.size_m > 0.0) || !(mk.quiet_zone_m >= 0.0) || !(mk.thickness_m > 0.0))
      throw std::invalid_argument("marker " + std::to_string(mk.id) + ": size_m = " + num(mk.size_m) +
                                  ", quiet_zone_m = " + num(mk.quiet_zone_m) + ", thickness_m = " + num(mk.thickness_m) +
                                  " must be > 0, >= 0, > 0");
    // image: the marker square plus a white quiet zone of the same physical proportion
    const int side = bits * pixels_per_bit;
    const int quiet = static_cast<int>(std::lround(mk.quiet_zone_m / mk.size_m * side));
    cv::Mat square;
    cv::aruco::drawMarker(dict, mk.id, side, square, 1);
    cv::Mat img(side + 2 * quiet, side + 2 * quiet, CV_8UC1, cv::Scalar(255));
    square.copyTo(img(cv::Rect(quiet, quiet, side, side)));
    cv::Mat rgb;
    cv::cvtColor(img, rgb, cv::COLOR_GRAY2BGR);
    const std::string name = "aruco_d" + std::to_string(dictionary) + "_" + std::to_string(mk.id);
    const std::string path = (std::filesystem::path(out_dir) / (name + ".png")).string();
    if (!cv::imwrite(path, rgb)) throw std::runtime_error("buildMarkerAssets: cannot write " + path);
    out.png_files.push_back(path);
    // the full plate (square + quiet zone) spans the texture once
    const double half = 0.5 * mk.size_m * static_cast<double>(side + 2 * quiet) / side;
    assets << "    <texture name=\"tex_" << name << "\" type=\"2d\" file=\"" << std::filesystem::absolute(path).string()
           << "\"/>\n"
           << "    <material name=\"mat_" << name << "\" texture=\"tex_" << name
           << "\" texrepeat=\"1 1\" texuniform=\"false\" specular=\"0\" shininess=\"0\" reflectance=\"0\" "
              "emission=\"0.4\" rgba=\"1 1 1 1\"/>\n";
    // the box's +z face is the printed face, at the marker frame origin
    const Eigen::Vector3d c = mk.bodyTa * Eigen::Vector3d(0, 0, -0.5 * mk.thickness_m);
    const Eigen::Quaterniond q(mk.bodyTa.linear());
    std::ostringstream g;
    g << "      <geom name=\"marker_" << mk.id << "\" type=\"box\" size=\"" << num(half) << " " << num(half) << " "
      << num(0.5 * mk.thickness_m) << "\" pos=\"" << num(c.x()) << " " << num(c.y()) << " " << num(c.z())
      << "\" quat=\"" << num(q.w()) << " " << num(q.x()) << " " << num(q.y()) << " " << num(q.z()) << "\" material=\"mat_"
      << name << "\" contype=\"0\" conaffinity=\"0\" density=\"100\"/>\n";
    out.body_xml[mk.body] += g.str();
  }
  out.assets_xml = assets.str();
  return out;
}

void addMarkersTo(WorldConfig& cfg, const MarkerAssets& assets) {
  cfg.extra_assets_xml += assets.assets_xml;
  for (const auto& [body, xml] : assets.body_xml) cfg.extra_body_xml[body] += xml;
}

std::vector<MarkerPlacement> defaultRobotMarkers() {
  std::vector<MarkerPlacement> v;
  // four markers around the probe holder, glued to the flange body (panda_link8 = frame f):
  // 40 mm squares on 50 mm plates tangent to a 31 mm radius around the flange z axis, 30 mm
  // below the flange, facing outwards,
  // image "up" towards the robot (-z_f)
  for (int k = 0; k < 4; ++k) {
    const double phi = k * 0.5 * 3.14159265358979323846;
    MarkerPlacement m;
    m.id = k;
    m.body = "panda_link8";
    m.size_m = 0.04;
    m.quiet_zone_m = 0.005;
    const Eigen::Vector3d z(std::cos(phi), std::sin(phi), 0.0);
    const Eigen::Vector3d y(0, 0, -1);
    const Eigen::Vector3d x = y.cross(z);
    m.bodyTa.linear() << x, y, z;
    m.bodyTa.translation() = 0.031 * z + Eigen::Vector3d(0, 0, 0.03);
    v.push_back(m);
  }
  // two markers on wedges on the robot base plate, tilted 40 deg about y towards +x (where the
  // RGB-D camera of the default scene stands), so that they are not seen at a grazing angle
  for (int k = 0; k < 2; ++k) {
    MarkerPlacement m;
    m.id = 10 + k;
    m.body = "panda_link0";
    m.size_m = 0.08;
    m.quiet_zone_m = 0.01;
    m.bodyTa.linear() = Eigen::AngleAxisd(40.0 * 3.14159265358979323846 / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
    m.bodyTa.translation() = Eigen::Vector3d(0.20, k == 0 ? 0.18 : -0.18, 0.04);
    v.push_back(m);
  }
  return v;
}

}  // namespace vhmmt::sim

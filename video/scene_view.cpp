#include "video/scene_view.hpp"

#include <filesystem>

#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "comm/config.hpp"
#include "sim/mjcf_builder.hpp"

namespace vhmmt::video {

std::vector<std::string> cameraPresetNames() { return {"overview", "side", "front", "top", "probe", "rgbd"}; }

CameraPose cameraPreset(const std::string& name, const Eigen::Vector3d& phantom_top) {
  CameraPose c;
  if (name == "overview") return c;
  if (name == "side") return {{0.35, 0.0, 0.30}, 1.5, 90.0, -10.0, ""};
  if (name == "front") return {{0.35, 0.0, 0.30}, 1.6, 180.0, -15.0, ""};
  if (name == "top") return {{0.40, 0.0, 0.10}, 1.4, 90.0, -85.0, ""};
  if (name == "probe") return {phantom_top, 0.40, 150.0, -30.0, ""};
  if (name == "rgbd") {
    c.model_camera = "rgbd";
    return c;
  }
  throw ConfigError("camera preset '" + name + "' is unknown (known: overview, side, front, top, probe, rgbd)");
}

CameraPath CameraPath::parse(const std::string& text, const Eigen::Vector3d& phantom_top_w) {
  CameraPath p;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    const auto colon = item.find(':');
    double t = 0;
    try {
      if (colon == std::string::npos) throw std::invalid_argument("no colon");
      size_t used = 0;
      t = std::stod(item.substr(0, colon), &used);
      if (used != colon) throw std::invalid_argument("trailing text");
    } catch (const std::exception&) {
      throw ConfigError("option --camera-path: expected T:PRESET, got '" + item + "'");
    }
    CameraPose c = cameraPreset(item.substr(colon + 1), phantom_top_w);
    if (!c.model_camera.empty()) throw ConfigError("option --camera-path: '" + item + "': a model camera cannot move");
    if (!p.keys.empty() && t <= p.keys.back().first)
      throw ConfigError("option --camera-path: times must increase, got '" + item + "'");
    p.keys.emplace_back(t, c);
  }
  if (p.keys.empty()) throw ConfigError("option --camera-path: empty");
  return p;
}

CameraPose CameraPath::at(double t) const {
  if (t <= keys.front().first) return keys.front().second;
  if (t >= keys.back().first) return keys.back().second;
  size_t i = 1;
  while (keys[i].first < t) ++i;
  const auto &[ta, a] = keys[i - 1];
  const auto &[tb, b] = keys[i];
  const double u = (t - ta) / (tb - ta), s = u * u * (3.0 - 2.0 * u);  // ease in and out
  CameraPose c;
  c.lookat_w = (1 - s) * a.lookat_w + s * b.lookat_w;
  c.distance_m = (1 - s) * a.distance_m + s * b.distance_m;
  c.azimuth_deg = (1 - s) * a.azimuth_deg + s * b.azimuth_deg;
  c.elevation_deg = (1 - s) * a.elevation_deg + s * b.elevation_deg;
  return c;
}

SceneView::SceneView(const std::string& scene_xml, int width, int height) {
  char err[1000] = "";
  if (!std::filesystem::is_regular_file(scene_xml))
    throw std::runtime_error(scene_xml + ": no such scene file (a run writes scene.xml and its markers/ beside its "
                                         "run.lcm; replay the log from that folder)");
  m_ = mj_loadXML(scene_xml.c_str(), nullptr, err, sizeof(err));
  if (!m_) throw std::runtime_error(scene_xml + ": MuJoCo cannot load the scene: " + err);
  d_ = mj_makeData(m_);
  for (int j = 0; j < 7; ++j) {
    const std::string name = "panda_joint" + std::to_string(j + 1);
    const int id = mj_name2id(m_, mjOBJ_JOINT, name.c_str());
    if (id < 0) throw std::runtime_error(scene_xml + ": no joint '" + name + "'");
    qpos_adr_[j] = m_->jnt_qposadr[id];
  }
  renderer_ = std::make_unique<sim::OffscreenRenderer>(m_, width, height);
  rgb_.create(height, width, CV_8UC3);
}

std::optional<Eigen::Vector3d> SceneView::phantomTop() const {
  const int id = mj_name2id(m_, mjOBJ_BODY, sim::kPhantomBody);
  if (id < 0) return std::nullopt;
  return Eigen::Vector3d(m_->body_pos[3 * id], m_->body_pos[3 * id + 1], m_->body_pos[3 * id + 2]);
}

SceneView::~SceneView() {
  renderer_.reset();
  if (d_) mj_deleteData(d_);
  if (m_) mj_deleteModel(m_);
}

const cv::Mat& SceneView::render(const ctrl::Vec7& q, const CameraPose& cam) {
  for (int j = 0; j < 7; ++j) d_->qpos[qpos_adr_[j]] = q[j];
  mj_forward(m_, d_);
  if (!cam.model_camera.empty()) {
    const int id = mj_name2id(m_, mjOBJ_CAMERA, cam.model_camera.c_str());
    if (id < 0) throw std::runtime_error("scene has no camera '" + cam.model_camera + "'");
    renderer_->renderCamera(m_, d_, id, true);  // as sim::RgbdCamera draws it (opaque)
  } else {
    mjvCamera c;
    mjv_defaultCamera(&c);
    c.type = mjCAMERA_FREE;
    for (int i = 0; i < 3; ++i) c.lookat[i] = cam.lookat_w[i];
    c.distance = cam.distance_m;
    c.azimuth = cam.azimuth_deg;
    c.elevation = cam.elevation_deg;
    renderer_->render(m_, d_, &c);
  }
  renderer_->read(rgb_.ptr<uint8_t>(), nullptr);
  cv::cvtColor(rgb_, bgr_, cv::COLOR_RGB2BGR);
  return bgr_;
}

}  // namespace vhmmt::video

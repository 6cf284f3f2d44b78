#include "sim/mjcf_builder.hpp"

#include <urdf_parser/urdf_parser.h>

#include <cmath>
#include <iomanip>
#include <sstream>
#include <stdexcept>

namespace vhmmt::sim {
namespace {

std::string num(double v) {
  std::ostringstream os;
  os << std::setprecision(17) << v;
  return os.str();
}

std::string vec3(double x, double y, double z) { return num(x) + " " + num(y) + " " + num(z); }
std::string vec3(const Eigen::Vector3d& v) { return vec3(v.x(), v.y(), v.z()); }

std::string quat(const Eigen::Quaterniond& q) {
  return num(q.w()) + " " + num(q.x()) + " " + num(q.y()) + " " + num(q.z());
}

Eigen::Quaterniond toQuat(const urdf::Rotation& r) { return Eigen::Quaterniond(r.w, r.x, r.y, r.z); }

std::string poseAttrs(const urdf::Pose& p) {
  return "pos=\"" + vec3(p.position.x, p.position.y, p.position.z) + "\" quat=\"" +
         quat(toQuat(p.rotation)) + "\"";
}

const char* kLinkRgba[] = {"0.92 0.92 0.92 1", "0.92 0.92 0.92 1", "0.92 0.92 0.92 1",
                           "0.92 0.92 0.92 1", "0.92 0.92 0.92 1", "0.92 0.92 0.92 1",
                           "0.25 0.25 0.28 1", "0.25 0.25 0.28 1", "0.35 0.55 0.80 1"};

/// The link's <inertial>: mass (kg) and the full inertia tensor (kg m^2) rotated into the body frame.
void emitInertial(std::ostringstream& os, const urdf::Inertial& I, const std::string& ind) {
  // fullinertia cannot be combined with an orientation: rotate the tensor into the body frame
  Eigen::Matrix3d In;
  In << I.ixx, I.ixy, I.ixz, I.ixy, I.iyy, I.iyz, I.ixz, I.iyz, I.izz;
  const Eigen::Matrix3d R = toQuat(I.origin.rotation).normalized().toRotationMatrix();
  const Eigen::Matrix3d Ib = R * In * R.transpose();
  os << ind << "<inertial pos=\"" << vec3(I.origin.position.x, I.origin.position.y, I.origin.position.z)
     << "\" mass=\"" << num(I.mass) << "\" fullinertia=\"" << num(Ib(0, 0)) << " " << num(Ib(1, 1)) << " "
     << num(Ib(2, 2)) << " " << num(Ib(0, 1)) << " " << num(Ib(0, 2)) << " " << num(Ib(1, 2)) << "\"/>\n";
}

/// The link's collision shapes as visible, non-colliding geoms (sizes in m, MuJoCo half-sizes).
void emitCollisionGeoms(std::ostringstream& os, const urdf::Link& link, const std::string& ind,
                        const std::string& rgba) {
  for (const auto& c : link.collision_array) {
    if (!c || !c->geometry) continue;
    os << ind << "<geom " << poseAttrs(c->origin) << " contype=\"0\" conaffinity=\"0\" group=\"1\" rgba=\""
       << rgba << "\" ";
    switch (c->geometry->type) {
      case urdf::Geometry::CYLINDER: {
        const auto& g = static_cast<const urdf::Cylinder&>(*c->geometry);
        os << "type=\"cylinder\" size=\"" << num(g.radius) << " " << num(0.5 * g.length) << "\"";
        break;
      }
      case urdf::Geometry::BOX: {
        const auto& g = static_cast<const urdf::Box&>(*c->geometry);
        os << "type=\"box\" size=\"" << vec3(0.5 * g.dim.x, 0.5 * g.dim.y, 0.5 * g.dim.z) << "\"";
        break;
      }
      case urdf::Geometry::SPHERE: {
        const auto& g = static_cast<const urdf::Sphere&>(*c->geometry);
        os << "type=\"sphere\" size=\"" << num(g.radius) << "\"";
        break;
      }
      default:
        throw std::runtime_error("URDF link '" + link.name + "': only cylinder, box and sphere collision shapes are supported");
    }
    os << "/>\n";
  }
}

/// The <joint> of a child body: a hinge with its limits (rad); a fixed joint emits nothing.
void emitJoint(std::ostringstream& os, const urdf::Joint& j, const WorldConfig& cfg,
               const std::string& ind) {
  if (j.type == urdf::Joint::REVOLUTE) {
    if (!j.limits) throw std::runtime_error("URDF joint '" + j.name + "' has no <limit>");
    os << ind << "  <joint name=\"" << j.name << "\" type=\"hinge\" axis=\"" << vec3(j.axis.x, j.axis.y, j.axis.z)
       << "\" limited=\"true\" range=\"" << num(j.limits->lower) << " " << num(j.limits->upper)
       << "\" armature=\"" << num(cfg.armature) << "\" damping=\"" << num(cfg.joint_damping) << "\"/>\n";
  } else if (j.type != urdf::Joint::FIXED) {
    throw std::runtime_error("URDF joint '" + j.name + "': only revolute and fixed joints are supported");
  }
}

/// A link's body contents (inertial, geoms, site) and, recursively, its child bodies.
void emitLink(std::ostringstream& os, const urdf::ModelInterface& model, const urdf::Link& link,
              const WorldConfig& cfg, int depth, int& color) {
  const std::string ind(2 * depth, ' ');
  // inertial
  if (link.inertial) emitInertial(os, *link.inertial, ind);
  // collision shapes as (visible) geoms; MuJoCo contacts are off for the robot: the probe-gel
  // contact is the compliant model in World, and the arm never reaches anything else.
  const std::string rgba = kLinkRgba[std::min(color, 8)];
  emitCollisionGeoms(os, link, ind, rgba);
  // a site at every link origin (for mj_jacSite and frame checks)
  os << ind << "<site name=\"" << link.name << "_site\" size=\"0.005\" rgba=\"1 0 0 0\"/>\n";
  auto extra = cfg.extra_body_xml.find(link.name);
  if (extra != cfg.extra_body_xml.end()) os << extra->second << "\n";

  for (const auto& j : link.child_joints) {
    const auto child = model.getLink(j->child_link_name);
    os << ind << "<body name=\"" << child->name << "\" " << poseAttrs(j->parent_to_joint_origin_transform) << ">\n";
    emitJoint(os, *j, cfg, ind);
    ++color;
    emitLink(os, model, *child, cfg, depth + 1, color);
    os << ind << "</body>\n";
  }
}

/// The scene's header: compiler, physics options, visual settings, assets, light, floor, board.
void emitHeader(std::ostringstream& os, const WorldConfig& cfg, const PhantomSpec& ph) {
  os << "<mujoco model=\"vhmmt_scene\">\n"
     << "  <!-- generated by vhmmt sim/mjcf_builder from " << cfg.urdf_path << " and " << ph.source
     << " -->\n"
     << "  <compiler angle=\"radian\" autolimits=\"true\"/>\n"
     << "  <option timestep=\"" << num(cfg.timestep_s) << "\" integrator=\"Euler\" gravity=\"0 0 -9.81\"/>\n"
     << "  <size nconmax=\"50\" njmax=\"200\"/>\n"
     << "  <statistic extent=\"1.5\" center=\"0.4 0 0.3\"/>\n"
     << "  <visual>\n"
     << "    <quality offsamples=\"0\" shadowsize=\"0\"/>\n"
     << "    <global offwidth=\"1280\" offheight=\"960\"/>\n"
     << "    <map znear=\"0.01\" zfar=\"3\"/>\n"
     << "    <headlight ambient=\"0.35 0.35 0.35\" diffuse=\"0.5 0.5 0.5\"/>\n"
     << "  </visual>\n"
     << "  <asset>\n"
     << "    <texture name=\"board\" type=\"2d\" builtin=\"checker\" rgb1=\"0.55 0.55 0.58\" rgb2=\"0.5 0.5 0.53\" width=\"256\" height=\"256\"/>\n"
     << "    <material name=\"board\" texture=\"board\" texrepeat=\"8 8\"/>\n"
     << cfg.extra_assets_xml << "\n"
     << "  </asset>\n"
     << "  <worldbody>\n"
     << "    <light pos=\"0.5 -0.5 2.0\" dir=\"0 0.25 -1\" diffuse=\"0.6 0.6 0.6\" castshadow=\"false\"/>\n"
     << "    <geom name=\"floor\" type=\"plane\" pos=\"0 0 -0.75\" size=\"3 3 0.1\" rgba=\"0.3 0.3 0.3 1\" contype=\"0\" conaffinity=\"0\"/>\n"
     << "    <geom name=\"board\" type=\"box\" pos=\"0.35 0 " << num(kBoardTopZ_m - 0.01)
     << "\" size=\"0.6 0.45 0.01\" material=\"board\" contype=\"0\" conaffinity=\"0\"/>\n";
}

/// The RGB-D camera, aimed from pos_w at target_w (world frame); MuJoCo cameras look along their
/// -z with y up.
void emitCamera(std::ostringstream& os, const WorldConfig& cfg) {
  const Eigen::Vector3d f = (cfg.camera.target_w - cfg.camera.pos_w).normalized();
  Eigen::Vector3d x = f.cross(Eigen::Vector3d::UnitZ());
  if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitX();
  x.normalize();
  const Eigen::Vector3d y = x.cross(f);
  os << "    <camera name=\"" << cfg.camera.name << "\" pos=\"" << vec3(cfg.camera.pos_w) << "\" xyaxes=\""
     << vec3(x) << " " << vec3(y) << "\" fovy=\"" << num(cfg.camera.fovy_deg) << "\"/>\n";
}

/// The phantom body (world pose wTp) with its gel block and vessel capsules.
void emitPhantom(std::ostringstream& os, const WorldConfig& cfg, const PhantomSpec& ph) {
  // phantom: a mocap body so that patient motion can move it; the gel block and the vessels are
  // visual only (the probe contact is World's compliant model, the image is the US simulator's)
  const Eigen::Quaterniond q(ph.wTp.linear());
  os << "    <body name=\"" << kPhantomBody << "\" mocap=\"true\" pos=\"" << vec3(ph.wTp.translation()) << "\" quat=\""
     << quat(q) << "\">\n"
     << "      <geom name=\"phantom_gel\" type=\"box\" pos=\"0 0 " << num(-0.5 * ph.size_m.z()) << "\" size=\""
     << vec3(0.5 * ph.size_m) << "\" rgba=\"0.55 0.75 0.85 0.55\" contype=\"0\" conaffinity=\"0\"/>\n";
  for (const auto& v : ph.vessels) {
    for (size_t i = 0; i + 1 < v.centerline.size(); ++i) {
      os << "      <geom type=\"capsule\" fromto=\"" << vec3(v.centerline[i]) << " " << vec3(v.centerline[i + 1])
         << "\" size=\"" << num(v.radius_m) << "\" rgba=\"0.7 0.15 0.15 1\" group=\"2\" contype=\"0\" conaffinity=\"0\"/>\n";
    }
  }
  auto extra = cfg.extra_body_xml.find(kPhantomBody);
  if (extra != cfg.extra_body_xml.end()) os << extra->second << "\n";
  os << "    </body>\n";
}

/// The robot's body tree from the URDF root, placed at wTs, and its torque motors.
void emitRobot(std::ostringstream& os, const urdf::ModelInterface& model,
               const urdf::LinkConstSharedPtr& root, const WorldConfig& cfg) {
  const Eigen::Quaterniond qs(cfg.wTs.linear());
  os << "    <body name=\"" << root->name << "\" pos=\"" << vec3(cfg.wTs.translation()) << "\" quat=\"" << quat(qs)
     << "\">\n";
  int color = 0;
  emitLink(os, model, *root, cfg, 3, color);
  os << "    </body>\n  </worldbody>\n  <actuator>\n";
  // one torque motor per revolute joint, limited to the joint's effort limit
  for (urdf::LinkConstSharedPtr l = root; l;) {
    urdf::LinkConstSharedPtr next;
    for (const auto& j : l->child_joints) {
      if (j->type == urdf::Joint::REVOLUTE)
        os << "    <motor name=\"" << j->name << "_motor\" joint=\"" << j->name << "\" gear=\"1\" ctrllimited=\"true\" ctrlrange=\""
           << num(-j->limits->effort) << " " << num(j->limits->effort) << "\"/>\n";
      next = model.getLink(j->child_link_name);
    }
    l = next;
  }
  os << "  </actuator>\n";
}

}  // namespace

std::string buildSceneMjcf(const WorldConfig& cfg, const PhantomSpec& ph) {
  urdf::ModelInterfaceSharedPtr model = urdf::parseURDFFile(cfg.urdf_path);
  if (!model) throw std::runtime_error("URDF " + cfg.urdf_path + ": cannot be read or parsed");
  urdf::LinkConstSharedPtr root = model->getRoot();
  if (!root) throw std::runtime_error("URDF " + cfg.urdf_path + ": no root link");

  std::ostringstream os;
  emitHeader(os, cfg, ph);
  emitCamera(os, cfg);
  emitPhantom(os, cfg, ph);
  auto extra = cfg.extra_body_xml.find("world");
  if (extra != cfg.extra_body_xml.end()) os << extra->second << "\n";

  emitRobot(os, *model, root, cfg);
  os << "</mujoco>\n";
  return os.str();
}

}  // namespace vhmmt::sim

#include "regress/probes.hpp"

#include "chain/follower.hpp"

#include <opencv2/imgproc.hpp>
#include <optional>
#include <stdexcept>

#include "comm/config.hpp"
#include "comm/delay_line.hpp"
#include "controllers/ik.hpp"
#include "controllers/joint_pd.hpp"
#include "sim/robot.hpp"
#include "sim/ultrasound.hpp"

namespace vhmmt::regress {
namespace {

/// The phantom as the run loads it (one loader: the scenario's overrides applied).
sim::PhantomSpec phantomOf(const chain::Scenario& s) { return *chain::Models::load(s).phantom; }

/// pTu of a probe face flat on the top surface at (x, y), `depth` below it, beam down (-z_p);
/// transverse: lateral axis along +y_p.
Eigen::Isometry3d probeFlat(double x, double y, double depth, bool transverse) {
  const Eigen::Vector3d ez(0, 0, -1);
  const Eigen::Vector3d ex = transverse ? Eigen::Vector3d(0, 1, 0) : Eigen::Vector3d(1, 0, 0);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = ex;
  T.linear().col(1) = ez.cross(ex);
  T.linear().col(2) = ez;
  T.translation() = Eigen::Vector3d(x, y, -depth);
  return T;
}

/// Normal contact force at the probe face from the joint torques at rest: J_u^T F = g - tau.
double forceFromTorques(const ctrl::Kinematics& kin, const sim::Robot& robot, const ctrl::RobotState& st,
                        const Eigen::Vector3d& normal_s) {
  const ctrl::Jac J = kin.jacobian(st.q, kin.fTu());
  const ctrl::Vec7 tau_ext = robot.model().gravity(st) - st.tau_J_d;
  const Eigen::Matrix<double, 6, 1> W = J.transpose().completeOrthogonalDecomposition().solve(tau_ext);
  return W.head<3>().dot(normal_s);
}

nlohmann::json stiffnessCurve(const chain::Scenario& s) {
  sim::WorldConfig wc;
  wc.urdf_path = s.urdf_path;
  wc.phantom_path = s.phantom_path;
  wc.friction.scale = 0.0;  // friction biases the equilibrium; the stiffness is what is measured
  const sim::PhantomSpec ph = phantomOf(s);
  wc.override_contact = true;
  wc.contact = ph.contact;
  const auto kin = ctrl::Kinematics::fromUrdf(wc.urdf_path);
  const ctrl::InverseKinematics ik(kin);
  auto goalAtDepth = [&](double depth) {  // sTf (s = w here: the world config's wTs is identity)
    return Eigen::Isometry3d(ph.wTp * probeFlat(-0.03, -0.03, depth, false) * kin.fTu().inverse());
  };
  ctrl::Vec7 q_goal;
  for (int i = 0; i < 7; ++i) q_goal[i] = s.initial_q[i];
  const auto r0 = ik.solve(goalAtDepth(-0.002), q_goal);
  if (!r0.success) throw std::runtime_error("stiffness_curve: IK of the start pose failed: " + r0.message);
  for (int i = 0; i < 7; ++i) wc.initial_q[i] = r0.q[i];
  sim::World w(wc);
  sim::Robot robot(w, {});
  ctrl::JointImpedanceGains g;
  g.K_p = s.algorithm1.k;
  g.K_d = s.algorithm1.d;
  q_goal = r0.q;
  nlohmann::json depths = nlohmann::json::array(), f_tau = depths, f_sim = depths, ind = depths;
  double num = 0, den = 0;
  for (double depth : {0.004, 0.008, 0.012, 0.016, 0.020}) {
    const auto r = ik.solve(goalAtDepth(depth), q_goal);
    if (!r.success) throw std::runtime_error("stiffness_curve: IK failed at goal depth " + std::to_string(depth));
    q_goal = r.q;
    for (int k = 0; k < 3000; ++k)
      robot.controlOnce([&](const ctrl::RobotState& st, double) {
        ctrl::Torques t;
        t.tau = ctrl::jointImpedanceTorque(g, st, robot.model(), q_goal, ctrl::Vec7::Zero());
        return t;
      });
    const double fn = forceFromTorques(kin, robot, robot.readOnce(), ph.wTp.linear().col(2));
    const double d = w.contact().indentation_m;
    depths.push_back(depth * 1e3);
    f_tau.push_back(fn);
    f_sim.push_back(w.contact().normal_force_n);
    ind.push_back(d * 1e3);
    num += fn * d;
    den += d * d;
  }
  return {{"goal_depth_mm", depths}, {"force_from_torques_n", f_tau}, {"contact_force_n", f_sim},
          {"indentation_mm", ind}, {"stiffness_fit_n_per_m", den > 0 ? num / den : 0.0},
          {"configured_stiffness_n_per_m", ph.contact.stiffness_n_per_m}};
}

/// Ellipse fitted to the dark lumen containing (or nearest to) seed_px, in mm of the image plane.
std::optional<cv::RotatedRect> fitLumen(const cv::Mat& img, cv::Point2f seed_px, double dx_m, double dz_m) {
  cv::Mat blur, mask;
  cv::GaussianBlur(img, blur, cv::Size(0, 0), 2.0);
  cv::threshold(blur, mask, 70.0, 255, cv::THRESH_BINARY_INV);
  cv::morphologyEx(mask, mask, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {3, 3}));
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  int best = -1;
  double best_score = 1e9;
  for (size_t k = 0; k < contours.size(); ++k) {
    if (contours[k].size() < 8) continue;
    const double d = cv::pointPolygonTest(contours[k], seed_px, true);
    const double score = d >= 0 ? -cv::contourArea(contours[k]) : -d + 1e6;
    if (score < best_score) {
      best_score = score;
      best = static_cast<int>(k);
    }
  }
  if (best < 0 || best_score > 1e6 + 20) return std::nullopt;
  std::vector<cv::Point2f> mm;
  for (const auto& q : contours[best]) mm.emplace_back(float(q.x * dx_m * 1e3), float(q.y * dz_m * 1e3));
  return cv::fitEllipse(mm);
}

nlohmann::json eccentricityForce(const chain::Scenario& s) {
  const sim::PhantomSpec ph = phantomOf(s);
  sim::UltrasoundSimulator us(ph, s.ultrasound);
  const auto& large = ph.vessels.at(0);
  const double k = ph.contact.stiffness_n_per_m;
  nlohmann::json forces = nlohmann::json::array(), ecc = forces, minor = forces;
  for (double force : {0.0, 5.0, 15.0, 25.0}) {
    sim::UltrasoundInput in;
    in.contact.in_contact = true;
    in.contact.normal_force_n = force;
    in.contact.indentation_m = force / k;
    in.contact.coupled_fraction = 1.0;
    in.contact.lateral_coupling.assign(9, 1.0);
    in.wTp = ph.wTp;
    in.wTu = ph.wTp * probeFlat(-0.04, large.centerline[0].y(), in.contact.indentation_m, true);
    in.time_us = 123456;
    in.noise_seed = s.seed;
    const sim::UltrasoundFrame f = us.simulate(in);
    const double z_img = us.imageDepthOf(-large.centerline[0].z(), in.contact.indentation_m);
    const Eigen::Vector2d px = us.pixelOf(0.0, z_img);
    const auto el = fitLumen(f.image, cv::Point2f(float(px.x()), float(px.y())), f.pixel_spacing_lateral_m,
                             f.pixel_spacing_axial_m);
    if (!el) throw std::runtime_error("eccentricity_force: no lumen found at " + std::to_string(force) + " N");
    const double a = std::min(el->size.width, el->size.height), b = std::max(el->size.width, el->size.height);
    forces.push_back(force);
    ecc.push_back(std::sqrt(1.0 - (a * a) / (b * b)));
    minor.push_back(a);
  }
  return {{"force_n", forces}, {"eccentricity", ecc}, {"minor_axis_mm", minor}};
}

nlohmann::json linkDelay(const chain::Scenario& s) {
  const comm::LinkParams p = chain::linkConfig(s.teleop.link).e2f;  // the scenario's one link spec
  p.validate();
  comm::DelayLine line(p, s.seed);
  const std::vector<uint8_t> payload(94, 0);  // the size of a goal_pose_t
  const int n = 10000;
  const utime_t period = 5000;  // 200 Hz
  for (utime_t t = 0; t <= n * period + p.delay_us + 2 * p.jitter_us; t += 1000) {
    if (t % period == 0 && t / period < n) line.push("GOAL_POSE", payload.data(), payload.size(), t);
    line.release(t, [](const comm::Packet&) {});
  }
  const comm::DelayStats& st = line.stats();
  return {{"messages", n}, {"delivered", st.delivered}, {"loss_fraction", 1.0 - double(st.delivered) / n},
          {"delay_mean_ms", st.meanDelayUs() * 1e-3}, {"delay_min_ms", st.delay_min_us * 1e-3},
          {"delay_max_ms", st.delay_max_us * 1e-3}, {"reordered", st.reordered}};
}

}  // namespace

std::vector<std::string> probeNames() { return {"stiffness_curve", "eccentricity_force", "link_delay"}; }

nlohmann::json runProbe(const std::string& name, const chain::Scenario& s) {
  if (name == "stiffness_curve") return stiffnessCurve(s);
  if (name == "eccentricity_force") return eccentricityForce(s);
  if (name == "link_delay") return linkDelay(s);
  throw ConfigError("unknown probe '" + name + "' (known: stiffness_curve, eccentricity_force, link_delay)");
}

}  // namespace vhmmt::regress

#include "expert/virtual_fixture.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace vhmmt::expert {

namespace {
void require(bool ok, const std::string& field, double value, const char* rule) {
  if (!ok)
    throw std::invalid_argument("VirtualFixtureConfig." + field + " = " + std::to_string(value) + ": " + rule);
}

/// The fixture's force on the hand (N) from the proxy p and the HIP (m), HIP velocity (m/s) and the
/// contact normal n: a unilateral spring-damper along n, the spring alone tangentially, clipped to
/// max_force_n. Sets o's contact fields when the HIP is below the proxy.
void contactForce(const VirtualFixtureConfig& cfg, const Eigen::Vector3d& p, const Eigen::Vector3d& hip,
                  const Eigen::Vector3d& hip_velocity, const Eigen::Vector3d& n_contact,
                  FixtureOutput& o) {
  const double pen = (p - hip).dot(n_contact);
  if (!(pen > 0.0)) return;  // (also a NaN penetration: no force)
  o.in_contact = true;
  o.normal = n_contact;
  o.penetration_m = pen;
  const Eigen::Vector3d spring = cfg.stiffness_n_per_m * (p - hip);
  const double vn = hip_velocity.dot(n_contact);
  // unilateral: the fixture pushes, never pulls the hand into the surface
  double fn = spring.dot(n_contact) - cfg.damping_n_s_per_m * vn;
  if (fn < 0.0) fn = 0.0;
  const Eigen::Vector3d ft = spring - spring.dot(n_contact) * n_contact;
  Eigen::Vector3d f = fn * n_contact + ft;
  const double fm = f.norm();
  if (fm > cfg.max_force_n) {
    f *= cfg.max_force_n / fm;
    o.force_clipped = true;
  }
  o.force_n = f;
}
}  // namespace

VirtualFixture::VirtualFixture(std::shared_ptr<const PointCloudModel> model, const VirtualFixtureConfig& cfg)
    : cfg_(cfg) {
  require(cfg.stiffness_n_per_m >= 0.0, "stiffness_n_per_m", cfg.stiffness_n_per_m, "must be >= 0");
  require(cfg.damping_n_s_per_m >= 0.0, "damping_n_s_per_m", cfg.damping_n_s_per_m, "must be >= 0");
  require(cfg.max_force_n > 0.0, "max_force_n", cfg.max_force_n, "must be > 0");
  require(cfg.n_neighbors >= 3, "n_neighbors", cfg.n_neighbors, "must be >= 3");
  require(cfg.min_neighbors >= 3 && cfg.min_neighbors <= cfg.n_neighbors, "min_neighbors", cfg.min_neighbors,
          "must be in [3, n_neighbors]");
  require(cfg.search_radius_m > 0.0, "search_radius_m", cfg.search_radius_m, "must be > 0");
  require(cfg.max_step_m > 0.0 && cfg.max_step_m < 0.5 * cfg.search_radius_m, "max_step_m", cfg.max_step_m,
          "must be in (0, search_radius_m / 2) or the proxy can step through the surface");
  require(cfg.hole_bridge_m >= 0.0, "hole_bridge_m", cfg.hole_bridge_m, "must be >= 0");
  require(cfg.max_iterations >= 1, "max_iterations", cfg.max_iterations, "must be >= 1");
  require(cfg.surface_offset_m >= 0.0 && cfg.surface_offset_m < cfg.search_radius_m, "surface_offset_m",
          cfg.surface_offset_m, "must be in [0, search_radius_m)");
  setModel(std::move(model));
}

void VirtualFixture::setModel(std::shared_ptr<const PointCloudModel> model) {
  if (!model) throw std::invalid_argument("VirtualFixture: null PointCloudModel");
  model_ = std::move(model);
}

void VirtualFixture::reset(const Eigen::Vector3d& hip_m) {
  proxy_ = hip_m;
  initialized_ = true;
  have_normal_ = false;
  out_ = FixtureOutput{};
  out_.proxy_m = hip_m;
}

bool VirtualFixture::surfaceAt(const Eigen::Vector3d& c, const Eigen::Vector3d& from, Eigen::Vector3d& point,
                               Eigen::Vector3d& normal, int& neighbors) {
  neighbors = model_->nearest(c, cfg_.n_neighbors, cfg_.search_radius_m, scratch_, idx_);
  if (neighbors < cfg_.min_neighbors) {
    // a hole: the last contact plane continues across it (bridging), else free space
    if (!have_normal_ || (c - last_fit_proxy_).norm() > cfg_.hole_bridge_m) return false;
    point = last_point_;
    normal = last_normal_;
    bridged_ = true;
    return true;
  }
  bridged_ = false;
  const PlaneFit f = fitPlane(model_->points(), idx_);
  if (f.n_points < 3) return false;
  normal = f.normal;
  if (f.curvature > cfg_.max_curvature) {
    // points but no clear plane (noisy blob, edge): never treat it as free space (the HIP would
    // fall through); keep the last contact normal, or push away from the points' centroid
    if (have_normal_) {
      normal = last_normal_;
    } else if (cfg_.use_viewpoint) {
      normal = (cfg_.viewpoint_m - f.centroid).normalized();
    } else {
      const Eigen::Vector3d away = from - f.centroid;
      if (away.norm() < 1e-9) return false;
      normal = away.normalized();
    }
    point = f.centroid + cfg_.surface_offset_m * normal;
    return true;
  }
  // Orientation: the cloud has no inside/outside. While in contact the previous contact normal
  // tells the side (it turns smoothly over a surface). Its position relative to the new patch
  // does not: on a rough, sparse cloud neighbouring patches differ by more than a millimetre,
  // and a proxy resting on one can lie below the next one's plane (taking that as the outside
  // flipped the normal and let the HIP fall through). Coming from free space, the proxy's
  // previous position `from` is outside.
  const double facing = cfg_.use_viewpoint ? normal.dot((cfg_.viewpoint_m - f.centroid).normalized()) : 0.0;
  if (std::abs(facing) > 0.1) {
    if (facing < 0.0) normal = -normal;
  } else if (have_normal_) {
    if (normal.dot(last_normal_) < 0.0) normal = -normal;
  } else if ((from - f.centroid).dot(normal) < 0.0) {
    normal = -normal;
  }
  point = f.centroid + cfg_.surface_offset_m * normal;
  return true;
}

VirtualFixture::ProxyMove VirtualFixture::moveProxy(const Eigen::Vector3d& hip, FixtureOutput& o) {
  ProxyMove mv;
  Eigen::Vector3d goal = hip;
  Eigen::Vector3d& p = mv.p;
  p = proxy_;
  mv.n_contact = last_normal_;
  mv.m_contact = p;
  // a plane met at candidate c holds the proxy: its contact, and the side for the next fit
  auto touch = [&](const Eigen::Vector3d& n, const Eigen::Vector3d& m, const Eigen::Vector3d& c) {
    mv.contact = true;
    mv.n_contact = n;
    mv.m_contact = m;
    last_normal_ = n;
    if (!bridged_) last_point_ = m, last_fit_proxy_ = c;
    have_normal_ = true;
  };
  int& it = mv.iterations;
  for (; it < cfg_.max_iterations; ++it) {
    const Eigen::Vector3d d = goal - p;
    const double len = d.norm();
    if (len <= cfg_.tolerance_m) {
      p = goal;
      break;
    }
    const Eigen::Vector3d c = len > cfg_.max_step_m ? Eigen::Vector3d(p + d * (cfg_.max_step_m / len)) : goal;
    Eigen::Vector3d m, n;
    int nb = 0;
    if (!surfaceAt(c, p, m, n, nb)) {  // free space around the candidate
      p = c;
      o.neighbors = nb;
      if (!mv.contact) have_normal_ = false;
      continue;
    }
    o.neighbors = nb;
    const double s = (c - m).dot(n);
    if (s >= 0.0) {  // candidate above the local surface: accept
      p = c;
      // still touching only if the HIP itself is below this plane
      if ((hip - m).dot(n) < 0.0) touch(n, m, c);
      continue;
    }
    // candidate penetrates: put it back on the plane and aim at the HIP's projection
    touch(n, m, c);
    p = c - s * n;
    const Eigen::Vector3d g = hip - (hip - m).dot(n) * n;
    if ((g - goal).norm() <= cfg_.tolerance_m && (p - goal).norm() <= cfg_.tolerance_m) break;
    goal = g;
  }
  return mv;
}

FixtureOutput VirtualFixture::update(const Eigen::Vector3d& hip, const Eigen::Vector3d& hip_velocity) {
  if (!initialized_ || !hip.allFinite()) {
    // first tick (or garbage input): no history, so assume free space at the HIP
    if (hip.allFinite()) reset(hip);
    out_.force_n.setZero();
    return out_;
  }
  FixtureOutput o;
  ProxyMove mv = moveProxy(hip, o);
  Eigen::Vector3d& p = mv.p;
  // the proxy is never left below the last plane it met
  if (mv.contact) {
    const double s = (p - mv.m_contact).dot(mv.n_contact);
    if (s < 0.0) p -= s * mv.n_contact;
  }
  proxy_ = p;
  o.iterations = mv.iterations;
  o.proxy_m = p;
  if (mv.contact) contactForce(cfg_, p, hip, hip_velocity, mv.n_contact, o);
  out_ = o;
  return o;
}

}  // namespace vhmmt::expert

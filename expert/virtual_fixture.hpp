// Point-cloud virtual fixture (paper Sec. II-B "Haptics", after Ryden & Chizeck's point-cloud
// proxy): a proxy point is kept on the surface implied by the cloud (no mesh); the surface near
// the proxy is a PCA plane through its n nearest points; a virtual spring-damper between the
// haptic interface point (HIP) and the proxy gives the force on the operator's hand.
//
// Frame: the model's common frame (normally the follower base s). Units: m, m/s, N.
// The HIP is the probe face centre u mapped through the teleoperation mapping
// (TeleopMapping::hipInBase); the force is mapped back with TeleopMapping::forceToMaster.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "expert/point_cloud_model.hpp"

namespace vhmmt::expert {

struct VirtualFixtureConfig {
  /// Virtual spring (N/m). The Touch X renders up to ~1 N/mm stably (docs/facts.md); 0.6 N/mm keeps
  /// a margin for the hand's own stiffness.
  double stiffness_n_per_m = 600.0;
  /// Virtual damper along the contact normal (N s/m), only while in contact.
  double damping_n_s_per_m = 1.0;
  /// Force magnitude limit (N): the Touch X peak force.
  double max_force_n = 7.9;
  /// n: points in the plane-fit neighbourhood.
  int n_neighbors = 12;
  /// Fewer points than this within the search radius: no surface (free space).
  int min_neighbors = 5;
  /// Neighbourhood search radius around the proxy (m); ~3 compounding voxels.
  double search_radius_m = 0.006;
  /// Longest proxy move per iteration (m). Must stay well below search_radius_m so that the
  /// proxy cannot step over the surface between two checks (no pop-through).
  double max_step_m = 0.0015;
  /// Proxy iterations per update (each costs one neighbourhood query).
  int max_iterations = 16;
  /// The proxy rides this far above the fitted plane (m); 0: the probe face touches the points.
  double surface_offset_m = 0.0;
  /// Plane fits with curvature (lambda_min / sum) above this are not trusted for the normal:
  /// the previous contact normal (or the direction from the points' centroid to the proxy) is
  /// used instead. Points are never ignored, so a noisy patch cannot be fallen through.
  double max_curvature = 0.25;
  /// Holes in the cloud (occlusion, sparse returns): while in contact, where fewer than
  /// min_neighbors points are found the last contact plane continues, up to this distance from
  /// the proxy's last position on a fitted plane (m); the HIP cannot drop into the hole.
  /// 0: no bridging.
  double hole_bridge_m = 0.04;
  /// Where the camera that captured the cloud was (common frame, m). A camera sees only
  /// surfaces that face it, so when set a fitted normal is turned to face this point (unless
  /// the plane is nearly edge-on to it); the proxy's side of a rough, sparse patch is weaker
  /// evidence. Unset: orientation from contact history and the proxy's side only.
  bool use_viewpoint = false;
  Eigen::Vector3d viewpoint_m = Eigen::Vector3d::Zero();
  /// Convergence: the proxy stops when it is this close to its goal (m).
  double tolerance_m = 1e-6;
};

/// Result of one haptic update (common frame).
struct FixtureOutput {
  Eigen::Vector3d force_n = Eigen::Vector3d::Zero();  ///< on the hand, N, clipped to max_force_n
  Eigen::Vector3d proxy_m = Eigen::Vector3d::Zero();  ///< proxy position (m)
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< outward surface normal at the proxy
  double penetration_m = 0.0;  ///< HIP depth below the proxy along the normal (>= 0)
  bool in_contact = false;     ///< proxy held back by the surface
  bool force_clipped = false;  ///< force magnitude hit max_force_n
  int iterations = 0;          ///< proxy iterations used
  int neighbors = 0;           ///< points in the last plane fit
};

/// One instance per haptic loop; not thread-safe (owns the query scratch).
class VirtualFixture {
 public:
  /// @throws std::invalid_argument on a null model or inconsistent config (names the field).
  VirtualFixture(std::shared_ptr<const PointCloudModel> model, const VirtualFixtureConfig& cfg = {});

  /// One 1 kHz servo tick: HIP position (m) and velocity (m/s) in the common frame.
  FixtureOutput update(const Eigen::Vector3d& hip_m, const Eigen::Vector3d& hip_velocity_mps);
  /// Puts the proxy on the HIP (free space assumption), e.g. when teleoperation (re)starts.
  void reset(const Eigen::Vector3d& hip_m);
  /// Swaps the model (e.g. after more frames were compounded); keeps the proxy.
  void setModel(std::shared_ptr<const PointCloudModel> model);

  const FixtureOutput& last() const { return out_; }
  const VirtualFixtureConfig& config() const { return cfg_; }
  const Eigen::Vector3d& proxy() const { return proxy_; }

 private:
  /// Local plane at c; false if there is no surface there. The normal is oriented outwards.
  bool surfaceAt(const Eigen::Vector3d& c, const Eigen::Vector3d& from, Eigen::Vector3d& point,
                 Eigen::Vector3d& normal, int& neighbors);
  /// Where one proxy move ended (m) and the last contact plane that held the proxy.
  struct ProxyMove {
    Eigen::Vector3d p;                     // proxy position (m)
    bool contact = false;                  // a plane held the proxy back
    Eigen::Vector3d n_contact, m_contact;  // that plane: outward normal, a point on it (m)
    int iterations = 0;
  };
  /// Moves the proxy from proxy_ towards the HIP (m) over the local surface, at most max_step_m a
  /// step; the neighbour count of the last fit goes into o.
  ProxyMove moveProxy(const Eigen::Vector3d& hip, FixtureOutput& o);

  std::shared_ptr<const PointCloudModel> model_;
  VirtualFixtureConfig cfg_;
  Eigen::Vector3d proxy_ = Eigen::Vector3d::Zero();
  bool initialized_ = false;
  bool have_normal_ = false;  // a contact normal from the previous tick orients the next fit
  Eigen::Vector3d last_normal_ = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d last_point_ = Eigen::Vector3d::Zero();  // a point of the last fitted contact plane
  Eigen::Vector3d last_fit_proxy_ = Eigen::Vector3d::Zero();  // the proxy candidate it was fitted at
  bool bridged_ = false;  // the last surfaceAt() continued that plane over a hole
  PointCloudModel::Scratch scratch_;
  std::vector<std::uint32_t> idx_;
  FixtureOutput out_;
};

}  // namespace vhmmt::expert

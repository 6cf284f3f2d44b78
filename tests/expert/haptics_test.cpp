// Point-cloud model (compounding, octree k-NN, PCA plane) and the proxy virtual fixture.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <algorithm>
#include <functional>
#include <random>

#include "expert/point_cloud_model.hpp"
#include "expert/virtual_fixture.hpp"

using namespace vhmmt::expert;
using Eigen::Vector3d;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDt = 0.001;  // 1 kHz

/// Grid of points on the plane through `origin` spanned by u, v (m), +-half extent, jittered.
std::vector<Vector3d> planeCloud(const Vector3d& origin, const Vector3d& u, const Vector3d& v, double half_u,
                                 double half_v, double spacing, double noise, std::mt19937& rng) {
  std::normal_distribution<double> nd(0.0, noise);
  const Vector3d n = u.cross(v).normalized();
  std::vector<Vector3d> pts;
  for (double a = -half_u; a <= half_u + 1e-12; a += spacing)
    for (double b = -half_v; b <= half_v + 1e-12; b += spacing)
      pts.push_back(origin + a * u + b * v + (noise > 0 ? nd(rng) : 0.0) * n);
  return pts;
}

/// Top and four side faces of a 150 x 100 x 60 mm block standing on a table at z = 0, plus the
/// table around it, as a camera above would see it (no bottom face).
std::vector<Vector3d> boxCloud(double spacing, double noise, std::mt19937& rng) {
  const double hx = 0.075, hy = 0.05, h = 0.06;
  std::vector<Vector3d> pts = planeCloud({0, 0, h}, Vector3d::UnitX(), Vector3d::UnitY(), hx, hy, spacing, noise, rng);
  auto add = [&](const std::vector<Vector3d>& v) { pts.insert(pts.end(), v.begin(), v.end()); };
  add(planeCloud({hx, 0, h / 2}, Vector3d::UnitY(), Vector3d::UnitZ(), hy, h / 2, spacing, noise, rng));
  add(planeCloud({-hx, 0, h / 2}, Vector3d::UnitY(), Vector3d::UnitZ(), hy, h / 2, spacing, noise, rng));
  add(planeCloud({0, hy, h / 2}, Vector3d::UnitX(), Vector3d::UnitZ(), hx, h / 2, spacing, noise, rng));
  add(planeCloud({0, -hy, h / 2}, Vector3d::UnitX(), Vector3d::UnitZ(), hx, h / 2, spacing, noise, rng));
  for (const auto& p : planeCloud({0, 0, 0}, Vector3d::UnitX(), Vector3d::UnitY(), 0.15, 0.12, spacing, noise, rng))
    if (std::abs(p.x()) > hx + 0.5 * spacing || std::abs(p.y()) > hy + 0.5 * spacing) pts.push_back(p);
  return pts;
}

std::shared_ptr<PointCloudModel> makeModel(const std::vector<Vector3d>& pts) {
  auto m = std::make_shared<PointCloudModel>();
  m->build(pts);
  return m;
}

double angleDeg(const Vector3d& a, const Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / kPi;
}

/// Moves the HIP from `from` to `to` at `speed` (m/s), one fixture update per ms.
FixtureOutput drive(VirtualFixture& vf, const Vector3d& from, const Vector3d& to, double speed,
                    const std::function<void(const Vector3d&, const FixtureOutput&)>& each = {}) {
  const double len = (to - from).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / (speed * kDt))));
  const Vector3d vel = (to - from) / (n * kDt);
  FixtureOutput o = vf.last();
  for (int i = 1; i <= n; ++i) {
    const Vector3d hip = from + (to - from) * (static_cast<double>(i) / n);
    o = vf.update(hip, vel);
    if (each) each(hip, o);
  }
  // settle at rest
  for (int i = 0; i < 5; ++i) o = vf.update(to, Vector3d::Zero());
  return o;
}

}  // namespace

TEST(PointCloudModel, NearestMatchesBruteForce) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.05, 0.05);
  std::vector<Vector3d> pts(20000);
  for (auto& p : pts) p = Vector3d(u(rng), u(rng), 0.2 * u(rng));
  const auto model = makeModel(pts);
  ASSERT_EQ(model->size(), pts.size());
  PointCloudModel::Scratch s;
  std::vector<std::uint32_t> idx;
  std::vector<double> d2;
  for (int q = 0; q < 200; ++q) {
    const Vector3d c(u(rng), u(rng), 0.2 * u(rng));
    const double r = 0.006;
    const int k = model->nearest(c, 10, r, s, idx, &d2);
    std::vector<double> brute;
    for (const auto& p : model->points())
      if ((p - c).squaredNorm() <= r * r) brute.push_back((p - c).squaredNorm());
    std::sort(brute.begin(), brute.end());
    ASSERT_EQ(k, std::min<int>(10, brute.size())) << "query " << c.transpose();
    for (int i = 0; i < k; ++i) EXPECT_NEAR(d2[i], brute[i], 1e-15);
  }
}

TEST(PointCloudModel, RejectsBadConfig) {
  EXPECT_THROW(PointCloudModel(PointCloudModelConfig{0.0}), std::invalid_argument);
  CompoundingConfig c;
  c.voxel_size_m = -1;
  EXPECT_THROW(PointCloudCompounder{c}, std::invalid_argument);
  VirtualFixtureConfig v;
  v.max_step_m = 0.01;  // larger than the search radius: could step through the surface
  EXPECT_THROW(VirtualFixture(makeModel({}), v), std::invalid_argument);
}

TEST(PointCloudCompounder, AveragingReducesDepthNoise) {
  std::mt19937 rng(3);
  const double sigma = 0.001;  // 1 mm depth noise per frame
  PointCloudCompounder comp;  // 2 mm voxels
  for (int f = 0; f < 20; ++f)
    comp.addPoints(planeCloud({0, 0, 0}, Vector3d::UnitX(), Vector3d::UnitY(), 0.05, 0.05, 0.001, sigma, rng));
  const auto pts = comp.compounded();
  ASSERT_GT(pts.size(), 1000u);
  double ss = 0.0;
  for (const auto& p : pts) ss += p.z() * p.z();
  const double rms = std::sqrt(ss / pts.size());
  EXPECT_LT(rms, 0.3 * sigma) << "compounded residual " << rms * 1e3 << " mm";
  EXPECT_EQ(comp.frames(), 20);
}

TEST(PointCloudCompounder, CameraFrameAndInvalidDepthAreHandled) {
  PointCloudCompounder comp;
  Eigen::Isometry3d sTr = Eigen::Isometry3d::Identity();
  sTr.translation() = Vector3d(0.1, 0.2, 0.3);
  std::vector<Eigen::Vector3f> pr{{0.f, 0.f, 1.f}, {0.f, 0.f, 0.f}, {NAN, 0.f, 1.f}};
  comp.addFrame(sTr, pr);
  const auto pts = comp.compounded();
  ASSERT_EQ(pts.size(), 1u);
  EXPECT_NEAR((pts[0] - Vector3d(0.1, 0.2, 1.3)).norm(), 0.0, 1e-9);
}

TEST(VirtualFixture, FreeSpaceGivesZeroForce) {
  std::mt19937 rng(1);
  auto model = makeModel(planeCloud({0, 0, 0}, Vector3d::UnitX(), Vector3d::UnitY(), 0.1, 0.1, 0.002, 0.0, rng));
  VirtualFixture vf(model);
  vf.reset({0, 0, 0.05});
  for (double z : {0.05, 0.02, 0.01, 0.004, 0.001}) {
    const auto o = drive(vf, vf.proxy(), {0.01, -0.02, z}, 0.1);
    EXPECT_FALSE(o.in_contact) << "z = " << z;
    EXPECT_EQ(o.force_n.norm(), 0.0) << "z = " << z;
    EXPECT_NEAR((o.proxy_m - Vector3d(0.01, -0.02, z)).norm(), 0.0, 1e-9);
  }
}

TEST(VirtualFixture, ForceAlongNormalOfFlatAndTiltedPlanes) {
  std::mt19937 rng(2);
  for (double tilt_deg : {0.0, 30.0, 60.0}) {
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd(tilt_deg * kPi / 180.0, Vector3d(1, 1, 0).normalized()).toRotationMatrix();
    const Vector3d o(0.3, -0.1, 0.05);
    const Vector3d n = R.col(2);
    auto model = makeModel(planeCloud(o, R.col(0), R.col(1), 0.08, 0.08, 0.002, 0.0002, rng));
    VirtualFixtureConfig cfg;
    VirtualFixture vf(model, cfg);
    const Vector3d lateral = 0.01 * R.col(0) - 0.02 * R.col(1);
    vf.reset(o + lateral + 0.02 * n);
    for (double depth : {0.001, 0.003, 0.006}) {
      const auto out = drive(vf, vf.last().proxy_m.isZero() ? o + 0.02 * n : vf.proxy() , o + lateral - depth * n, 0.05);
      ASSERT_TRUE(out.in_contact) << "tilt " << tilt_deg << " depth " << depth;
      const double err = angleDeg(out.force_n, n);
      std::printf("plane tilt %4.0f deg, HIP %.0f mm deep: force %.2f N, %.3f deg off the normal\n", tilt_deg,
                  depth * 1e3, out.force_n.norm(), err);
      EXPECT_LT(err, 5.0) << "tilt " << tilt_deg << " depth " << depth;
      EXPECT_NEAR(out.force_n.norm(), std::min(cfg.max_force_n, cfg.stiffness_n_per_m * depth),
                  0.1 * cfg.stiffness_n_per_m * depth + 0.05)
          << "tilt " << tilt_deg << " depth " << depth;
      EXPECT_LT(std::abs((out.proxy_m - o).dot(n)), 0.0005) << "proxy off the surface";
    }
  }
}

TEST(VirtualFixture, ForceAlongNormalOnCompoundedBoxTop) {
  std::mt19937 rng(4);
  PointCloudCompounder comp;
  for (int f = 0; f < 8; ++f) comp.addPoints(boxCloud(0.0015, 0.0008, rng));
  auto model = makeModel(comp.compounded());
  VirtualFixture vf(model);
  for (const Vector3d& xy : {Vector3d(0, 0, 0), Vector3d(0.05, 0.03, 0), Vector3d(-0.06, -0.035, 0)}) {
    vf.reset(xy + Vector3d(0, 0, 0.09));
    const auto out = drive(vf, vf.proxy(), xy + Vector3d(0, 0, 0.06 - 0.004), 0.05);
    ASSERT_TRUE(out.in_contact) << xy.transpose();
    std::printf("compounded box top at (%.3f, %.3f): %.3f deg off the normal\n", xy.x(), xy.y(),
                angleDeg(out.force_n, Vector3d::UnitZ()));
    EXPECT_LT(angleDeg(out.force_n, Vector3d::UnitZ()), 5.0) << xy.transpose();
    EXPECT_NEAR(out.proxy_m.z(), 0.06, 0.0006);
  }
  // the side wall pushes sideways
  vf.reset({0.11, 0.0, 0.03});
  const auto side = drive(vf, vf.proxy(), {0.072, 0.0, 0.03}, 0.05);
  ASSERT_TRUE(side.in_contact);
  EXPECT_LT(angleDeg(side.force_n, Vector3d::UnitX()), 5.0);
}

TEST(VirtualFixture, NoPopThroughAtHalfMetrePerSecond) {
  std::mt19937 rng(5);
  for (double tilt_deg : {0.0, 25.0}) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(tilt_deg * kPi / 180.0, Vector3d::UnitY()).toRotationMatrix();
    const Vector3d n = R.col(2), t = R.col(0), o(0, 0, 0);
    auto model = makeModel(planeCloud(o, R.col(0), R.col(1), 0.12, 0.06, 0.002, 0.0003, rng));
    VirtualFixture vf(model);
    vf.reset(o - 0.1 * t + 0.02 * n);
    double worst = 0.0;
    int free_ticks = 0;
    auto check = [&](const Vector3d& hip, const FixtureOutput& out) {
      const double s = (out.proxy_m - o).dot(n);
      worst = std::min(worst, s);
      if ((hip - o).dot(n) < -0.001 && !(out.in_contact && out.force_n.dot(n) > 0.0)) ++free_ticks;
    };
    // plunge 10 mm deep at 0.5 m/s, then sweep 200 mm across at 0.5 m/s, back and forth
    drive(vf, vf.proxy(), o - 0.1 * t - 0.01 * n, 0.5, check);
    drive(vf, vf.proxy(), o + 0.1 * t - 0.004 * n, 0.5, check);
    drive(vf, o + 0.1 * t - 0.004 * n, o - 0.1 * t - 0.008 * n, 0.5, check);
    std::printf("0.5 m/s sweep, tilt %.0f deg: proxy at worst %.3f mm below the surface\n", tilt_deg, -worst * 1e3);
    EXPECT_GT(worst, -0.0005) << "proxy went " << -worst * 1e3 << " mm below the surface, tilt " << tilt_deg;
    EXPECT_EQ(free_ticks, 0) << "HIP below the surface without a restoring force, tilt " << tilt_deg;
  }
}

TEST(VirtualFixture, ForceIsClippedToDevicePeak) {
  std::mt19937 rng(6);
  auto model = makeModel(planeCloud({0, 0, 0}, Vector3d::UnitX(), Vector3d::UnitY(), 0.1, 0.1, 0.002, 0.0, rng));
  VirtualFixture vf(model);
  vf.reset({0, 0, 0.01});
  const auto out = drive(vf, vf.proxy(), {0, 0, -0.03}, 0.2);
  ASSERT_TRUE(out.in_contact);
  EXPECT_TRUE(out.force_clipped);
  EXPECT_NEAR(out.force_n.norm(), 7.9, 1e-9);
  EXPECT_NEAR(out.proxy_m.z(), 0.0, 0.0005);
}

TEST(VirtualFixture, LeavesTheSurfaceWhenTheHipLifts) {
  std::mt19937 rng(8);
  auto model = makeModel(planeCloud({0, 0, 0}, Vector3d::UnitX(), Vector3d::UnitY(), 0.1, 0.1, 0.002, 0.0, rng));
  VirtualFixture vf(model);
  vf.reset({0, 0, 0.01});
  ASSERT_TRUE(drive(vf, vf.proxy(), {0, 0, -0.003}, 0.1).in_contact);
  const auto up = drive(vf, {0, 0, -0.003}, {0.01, 0, 0.003}, 0.1);
  EXPECT_FALSE(up.in_contact);
  EXPECT_EQ(up.force_n.norm(), 0.0);
  EXPECT_NEAR((up.proxy_m - Vector3d(0.01, 0, 0.003)).norm(), 0.0, 1e-9);
}

// A camera cloud of a patient's back is sparse and rough: points ~5 mm apart with 1-2 mm of depth
// noise, fitted with the chain's 32-neighbour, 12 mm patches. Sliding along it at a light press
// while pressing towards a target force (deeper whenever nothing is felt, as a hand does) must
// never take the HIP through the surface: neighbouring patches differ by more than a millimetre,
// so the proxy can sit below the next patch's plane; its side is not evidence of the outside.
TEST(VirtualFixture, SlidingOnASparseNoisyCloudNeverFallsThrough) {
  for (unsigned seed : {1u, 2u, 3u}) {
    std::mt19937 rng(seed);
    auto model = makeModel(planeCloud({0, 0, 0}, Vector3d::UnitX(), Vector3d::UnitY(), 0.1, 0.05, 0.005, 0.0015, rng));
    VirtualFixtureConfig cfg;
    cfg.n_neighbors = 32;
    cfg.search_radius_m = 0.012;
    VirtualFixture vf(model, cfg);
    Vector3d hip(-0.08, 0.0, 0.01);
    vf.reset(hip);
    double lowest = 0.0;
    for (int k = 0; k < 200000; ++k) {  // 160 mm at 1 mm/s... and the pressing loop
      hip.x() = std::min(0.08, -0.08 + 1e-6 * k);
      const FixtureOutput o = vf.update(hip, {0.001, 0, 0});
      const double f = o.force_n.norm();
      hip.z() -= f < 0.05 ? 1e-5 : 0.004 * (0.5 - f) * kDt;  // 10 mm/s in free space; 4 mm/(N s)
      lowest = std::min(lowest, hip.z());
    }
    std::printf("sparse noisy cloud, seed %u: HIP at worst %.2f mm below the mean surface\n", seed, -lowest * 1e3);
    // 0.5 N at 600 N/m is 0.8 mm; the noise adds a few mm at most, a fall-through goes on for cm
    EXPECT_GT(lowest, -0.006) << "seed " << seed;
  }
}

// Camera clouds have holes (occlusion by the arm, sparse returns). A hand sliding across a 40 mm
// hole while pressing must not drop into it: the last contact plane continues over the hole (up
// to hole_bridge_m). Without the bridge the pressing loop descends without limit.
TEST(VirtualFixture, ContactBridgesAHoleInTheCloud) {
  std::mt19937 rng(4);
  std::vector<Vector3d> pts;
  for (const auto& p : planeCloud({0, 0, 0}, Vector3d::UnitX(), Vector3d::UnitY(), 0.1, 0.05, 0.004, 0.0005, rng))
    if (p.head<2>().norm() > 0.02) pts.push_back(p);
  auto model = makeModel(pts);
  for (double bridge : {0.04, 0.0}) {
    VirtualFixtureConfig cfg;
    cfg.n_neighbors = 32;
    cfg.search_radius_m = 0.012;
    cfg.hole_bridge_m = bridge;
    VirtualFixture vf(model, cfg);
    Vector3d hip(-0.06, 0.0, 0.01);
    vf.reset(hip);
    double lowest = 0.0;
    for (int k = 0; k < 120000; ++k) {  // 120 mm at 1 mm/s, across the hole
      hip.x() = -0.06 + 1e-6 * k;
      const double f = vf.update(hip, {0.001, 0, 0}).force_n.norm();
      hip.z() -= f < 0.05 ? 1e-5 : 0.004 * (0.5 - f) * kDt;
      lowest = std::min(lowest, hip.z());
    }
    std::printf("hole, bridge %.0f mm: HIP at worst %.2f mm below the surface\n", bridge * 1e3, -lowest * 1e3);
    if (bridge > 0) EXPECT_GT(lowest, -0.003);
    else EXPECT_LT(lowest, -0.05) << "without the bridge the hand should fall into the hole (test sanity)";
  }
}

// Teleoperation can (re)start with the probe already pressed into the patient: the proxy starts
// at the HIP, below the surface, where its own side says nothing about the outside. With the
// camera's viewpoint known (the cloud is what the camera saw, so every surface faces it) the
// surface pushes the hand out; a hand pressing on from there stays within millimetres.
TEST(VirtualFixture, ViewpointTellsTheOutsideWhenStartingBelowTheSurface) {
  std::mt19937 rng(9);
  auto model = makeModel(planeCloud({0, 0, 0}, Vector3d::UnitX(), Vector3d::UnitY(), 0.1, 0.1, 0.004, 0.0005, rng));
  VirtualFixtureConfig cfg;
  cfg.n_neighbors = 32;
  cfg.search_radius_m = 0.012;
  cfg.use_viewpoint = true;
  cfg.viewpoint_m = Vector3d(0.05, -0.1, 0.6);  // a camera above and to the side
  VirtualFixture vf(model, cfg);
  Vector3d hip(0.0, 0.0, -0.002);
  vf.reset(hip);
  FixtureOutput o;
  for (int k = 0; k < 3000; ++k) {  // 3 s of pressing and sliding
    hip.x() = 1e-5 * k;
    o = vf.update(hip, {0.01, 0, 0});
    hip.z() -= o.force_n.norm() < 0.05 ? 1e-5 : 0.004 * (0.5 - o.force_n.norm()) * kDt;
  }
  EXPECT_TRUE(o.in_contact);
  EXPECT_GT(o.force_n.z(), 0.2);
  EXPECT_NEAR(o.proxy_m.z(), 0.0, 0.001);
  EXPECT_GT(hip.z(), -0.003);
}

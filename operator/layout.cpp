#include "operator/layout.hpp"

#include <algorithm>
#include <stdexcept>

#include <Eigen/Eigenvalues>

#include "comm/config.hpp"

namespace vhmmt::op {

PhantomLayout PhantomLayout::load(const std::string& path) {
  const Config c = Config::load(path);
  PhantomLayout L;
  L.source = path;
  const auto sz = c.getVector("size_m", 3, {});
  L.size_m = Eigen::Vector3d(sz[0], sz[1], sz[2]);
  for (const Config& v : c.child("vessels", true).elements()) {
    VesselLayout vl;
    vl.name = v.requireString("name");
    vl.radius_m = v.requireDouble("radius_m", 1e-4, 0.05);
    for (const Config& p : v.child("centerline", true).elements()) {
      const auto xyz = p.elements();
      if (xyz.size() != 3) p.fail("", "centreline point needs 3 numbers");
      vl.centerline.emplace_back(xyz[0].asDouble(), xyz[1].asDouble(), xyz[2].asDouble());
    }
    if (vl.centerline.size() < 2) v.fail("centerline", "needs at least 2 points");
    for (size_t i = 1; i < vl.centerline.size(); ++i)
      if (vl.centerline[i].x() <= vl.centerline[i - 1].x())
        v.fail("centerline", "x must increase along the polyline");
    L.vessels.push_back(vl);
  }
  const Config lm = c.child("landmarks", true);
  const auto sw = lm.getVector("sweep_min_x_m", 2, {});
  if (!(sw[0] < sw[1])) lm.fail("sweep_min_x_m", "the sweep's start must lie before its end ([start, end] with start < end)");
  L.sweep_min_x_m[0] = sw[0];
  L.sweep_min_x_m[1] = sw[1];
  L.view_switch_x_m = lm.requireDouble("view_switch_x_m");
  return L;
}

const VesselLayout* PhantomLayout::find(const std::string& name) const {
  for (const auto& v : vessels)
    if (v.name == name) return &v;
  return nullptr;
}

const VesselLayout& PhantomLayout::vessel(const std::string& name) const {
  if (const VesselLayout* v = find(name)) return *v;
  throw std::out_of_range(source + ": no vessel named '" + name + "'");
}

Eigen::Vector3d centerlineAtX(const VesselLayout& v, double x, Eigen::Vector2d* dir) {
  const auto& c = v.centerline;
  size_t i = 0;
  while (i + 2 < c.size() && x > c[i + 1].x()) ++i;
  const Eigen::Vector3d a = c[i], b = c[i + 1];
  const double t = std::clamp((x - a.x()) / (b.x() - a.x()), 0.0, 1.0);
  if (dir) *dir = (b - a).head<2>().normalized();
  return a + t * (b - a);
}

bool estimatePhantomPose(const std::vector<Eigen::Vector3d>& pts, Eigen::Isometry3d* sTp,
                         const PoseFitConfig& cfg) {
  if (int(pts.size()) < cfg.min_points) return false;
  std::vector<double> z;
  z.reserve(pts.size());
  for (const auto& p : pts) z.push_back(p.z());
  // robust top: the 99.5th percentile of heights (isolated outliers above the block are ignored)
  const size_t k = size_t(0.995 * double(z.size() - 1));
  std::nth_element(z.begin(), z.begin() + long(k), z.end());
  const double ztop = z[k];
  std::vector<Eigen::Vector3d> top;
  for (const auto& p : pts)
    if (p.z() > ztop - cfg.top_layer_m && p.z() < ztop + cfg.top_layer_m) top.push_back(p);
  if (int(top.size()) < cfg.min_points) return false;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  double zmean = 0;
  for (const auto& p : top) mean += p.head<2>(), zmean += p.z();
  mean /= double(top.size());
  zmean /= double(top.size());
  Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
  for (const auto& p : top) C += (p.head<2>() - mean) * (p.head<2>() - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(C);
  Eigen::Vector2d ex = es.eigenvectors().col(1);  // largest eigenvalue: the long axis
  if (ex.x() < 0) ex = -ex;
  const Eigen::Vector2d ey(-ex.y(), ex.x());
  double lo[2] = {1e9, 1e9}, hi[2] = {-1e9, -1e9};
  for (const auto& p : top) {
    const Eigen::Vector2d d = p.head<2>() - mean;
    const double u[2] = {d.dot(ex), d.dot(ey)};
    for (int i = 0; i < 2; ++i) lo[i] = std::min(lo[i], u[i]), hi[i] = std::max(hi[i], u[i]);
  }
  const Eigen::Vector2d c = mean + 0.5 * (lo[0] + hi[0]) * ex + 0.5 * (lo[1] + hi[1]) * ey;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  R.col(0) << ex, 0;
  R.col(1) << ey, 0;
  *sTp = Eigen::Isometry3d::Identity();
  sTp->linear() = R;
  sTp->translation() << c, zmean;
  return true;
}

}  // namespace vhmmt::op

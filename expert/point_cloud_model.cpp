#include "expert/point_cloud_model.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>
#include <string>

namespace vhmmt::expert {

namespace {
constexpr std::int64_t kVoxelOffset = 1 << 20;  // 21 bits per axis
constexpr std::uint64_t kVoxelMask = (1ull << 21) - 1;

bool finite3(const Eigen::Vector3d& p) { return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z()); }
}  // namespace

// ---------------------------------------------------------------------------------------------
void DepthFrameAverager::add(const cv::Mat& d) {
  if (d.type() != CV_32F)
    throw std::invalid_argument("DepthFrameAverager::add: depth must be CV_32F (metres), got type " +
                                std::to_string(d.type()));
  if (frames_ == 0) {
    sum_ = cv::Mat::zeros(d.size(), CV_64F);
    count_ = cv::Mat::zeros(d.size(), CV_32S);
  } else if (d.size() != sum_.size()) {
    throw std::invalid_argument("DepthFrameAverager::add: frame " + std::to_string(frames_) + " is " +
                                std::to_string(d.cols) + "x" + std::to_string(d.rows) + ", expected " +
                                std::to_string(sum_.cols) + "x" + std::to_string(sum_.rows));
  }
  for (int v = 0; v < d.rows; ++v) {
    const float* z = d.ptr<float>(v);
    double* s = sum_.ptr<double>(v);
    int* c = count_.ptr<int>(v);
    for (int u = 0; u < d.cols; ++u)
      if (std::isfinite(z[u]) && z[u] > 0.0f) {
        s[u] += z[u];
        ++c[u];
      }
  }
  ++frames_;
}

cv::Mat DepthFrameAverager::mean(int min_count) const {
  if (frames_ == 0) return cv::Mat();
  cv::Mat out = cv::Mat::zeros(sum_.size(), CV_32F);
  for (int v = 0; v < out.rows; ++v)
    for (int u = 0; u < out.cols; ++u) {
      const int c = count_.at<int>(v, u);
      if (c >= std::max(1, min_count)) out.at<float>(v, u) = static_cast<float>(sum_.at<double>(v, u) / c);
    }
  return out;
}

std::vector<Eigen::Vector3d> DepthFrameAverager::points(double fx, double fy, double cx, double cy, int min_count,
                                                        int stride, double max_depth_m) const {
  std::vector<Eigen::Vector3d> pts;
  if (frames_ == 0) return pts;
  if (!(fx > 0.0 && fy > 0.0) || stride < 1)
    throw std::invalid_argument("DepthFrameAverager::points: fx = " + std::to_string(fx) + ", fy = " +
                                std::to_string(fy) + ", stride = " + std::to_string(stride) + " are invalid");
  const cv::Mat z = mean(min_count);
  for (int v = 0; v < z.rows; v += stride)
    for (int u = 0; u < z.cols; u += stride) {
      const double d = z.at<float>(v, u);
      if (d > 0.0 && d <= max_depth_m) pts.emplace_back((u - cx) / fx * d, (v - cy) / fy * d, d);
    }
  return pts;
}

PointCloudCompounder::PointCloudCompounder(const CompoundingConfig& cfg) : cfg_(cfg) {
  if (!(cfg.voxel_size_m > 0.0))
    throw std::invalid_argument("CompoundingConfig.voxel_size_m must be > 0, got " +
                                std::to_string(cfg.voxel_size_m));
  if (cfg.min_points_per_voxel < 1)
    throw std::invalid_argument("CompoundingConfig.min_points_per_voxel must be >= 1, got " +
                                std::to_string(cfg.min_points_per_voxel));
}

void PointCloudCompounder::add(const Eigen::Vector3d& p) {
  if (!finite3(p)) return;
  if (cfg_.use_crop && ((p.array() < cfg_.crop_min.array()).any() || (p.array() > cfg_.crop_max.array()).any()))
    return;
  std::uint64_t key = 0;
  for (int a = 0; a < 3; ++a) {
    const std::int64_t i = static_cast<std::int64_t>(std::floor(p[a] / cfg_.voxel_size_m)) + kVoxelOffset;
    if (i < 0 || i > static_cast<std::int64_t>(kVoxelMask)) return;  // > 2 km away: ignore
    key |= (static_cast<std::uint64_t>(i) & kVoxelMask) << (21 * a);
  }
  Acc& acc = acc_[key];
  acc.sum += p;
  ++acc.count;
}

void PointCloudCompounder::addPoints(const std::vector<Eigen::Vector3d>& points) {
  for (const auto& p : points) add(p);
  ++frames_;
}

void PointCloudCompounder::addFrame(const Eigen::Isometry3d& cTr, const std::vector<Eigen::Vector3d>& points_r) {
  for (const auto& p : points_r)
    if (finite3(p) && p.z() > 0.0) add(cTr * p);
  ++frames_;
}

void PointCloudCompounder::addFrame(const Eigen::Isometry3d& cTr, const std::vector<Eigen::Vector3f>& points_r) {
  for (const auto& pf : points_r) {
    const Eigen::Vector3d p = pf.cast<double>();
    if (finite3(p) && p.z() > 0.0) add(cTr * p);
  }
  ++frames_;
}

std::vector<Eigen::Vector3d> PointCloudCompounder::compounded() const {
  std::vector<double> counts;
  std::vector<Eigen::Vector3d> pts = voxelMeans(&counts);
  if (cfg_.smoothing_radius_m > 0.0)
    pts = smoothCloud(pts, cfg_.smoothing_radius_m, cfg_.smoothing_neighbors, counts);
  if (cfg_.merge_voxel_m > 0.0) pts = voxelDownsample(pts, cfg_.merge_voxel_m);
  return pts;
}

std::vector<Eigen::Vector3d> voxelDownsample(const std::vector<Eigen::Vector3d>& points, double voxel_m) {
  CompoundingConfig c;
  c.voxel_size_m = voxel_m;
  PointCloudCompounder comp(c);
  comp.addPoints(points);
  return comp.voxelMeans();
}

std::vector<Eigen::Vector3d> smoothCloud(const std::vector<Eigen::Vector3d>& points, double radius_m, int k,
                                         const std::vector<double>& weights) {
  PointCloudModelConfig mc;
  mc.octree_resolution_m = std::max(1e-4, radius_m);
  PointCloudModel model(mc);
  model.build(points);
  const auto& pts = model.points();
  std::vector<double> w(pts.size(), 1.0);
  if (weights.size() == points.size())
    for (std::size_t i = 0; i < pts.size(); ++i) w[i] = weights[model.sourceIndex()[i]];
  std::vector<Eigen::Vector3d> out;
  out.reserve(pts.size());
  PointCloudModel::Scratch s;
  std::vector<std::uint32_t> idx;
  for (const auto& p : pts) {
    const int n = model.nearest(p, k, radius_m, s, idx);
    if (n < 6) {
      out.push_back(p);
      continue;
    }
    const PlaneFit f = fitPlaneWeighted(pts, w, idx);
    out.push_back(p - (p - f.centroid).dot(f.normal) * f.normal);
  }
  return out;
}

std::vector<Eigen::Vector3d> PointCloudCompounder::voxelMeans(std::vector<double>* counts) const {
  std::vector<std::pair<std::uint64_t, const Acc*>> v;
  v.reserve(acc_.size());
  for (const auto& [key, acc] : acc_)
    if (acc.count >= cfg_.min_points_per_voxel) v.emplace_back(key, &acc);
  std::sort(v.begin(), v.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<Eigen::Vector3d> out;
  out.reserve(v.size());
  if (counts) counts->clear();
  for (auto& e : v) {
    out.push_back(e.second->sum / e.second->count);
    if (counts) counts->push_back(e.second->count);
  }
  return out;
}

void PointCloudCompounder::clear() {
  acc_.clear();
  frames_ = 0;
}

// ---------------------------------------------------------------------------------------------
namespace {
PlaneFit planeFromMoments(const Eigen::Vector3d& c, const Eigen::Matrix3d& cov, int n) {
  PlaneFit f;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(cov);  // eigenvalues ascending
  const Eigen::Vector3d ev = es.eigenvalues();
  f.centroid = c;
  f.normal = es.eigenvectors().col(0).normalized();
  const double sum = ev.sum();
  f.curvature = sum > 0.0 ? std::max(0.0, ev(0)) / sum : 0.0;
  f.n_points = n;
  return f;
}
}  // namespace

PlaneFit fitPlaneWeighted(const std::vector<Eigen::Vector3d>& pts, const std::vector<double>& w,
                          const std::vector<std::uint32_t>& idx) {
  if (idx.size() < 3) return {};
  double ws = 0.0;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (auto i : idx) {
    c += w[i] * pts[i];
    ws += w[i];
  }
  if (!(ws > 0.0)) return {};
  c /= ws;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (auto i : idx) {
    const Eigen::Vector3d d = pts[i] - c;
    cov.noalias() += w[i] * d * d.transpose();
  }
  return planeFromMoments(c, cov / ws, static_cast<int>(idx.size()));
}

PlaneFit fitPlane(const std::vector<Eigen::Vector3d>& pts, const std::vector<std::uint32_t>& idx) {
  PlaneFit f;
  if (idx.size() < 3) return f;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (auto i : idx) c += pts[i];
  c /= static_cast<double>(idx.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (auto i : idx) {
    const Eigen::Vector3d d = pts[i] - c;
    cov.noalias() += d * d.transpose();
  }
  cov /= static_cast<double>(idx.size());
  return planeFromMoments(c, cov, static_cast<int>(idx.size()));
}

// ---------------------------------------------------------------------------------------------
PointCloudModel::PointCloudModel(const PointCloudModelConfig& cfg) : cfg_(cfg) {
  if (!(cfg.octree_resolution_m > 0.0))
    throw std::invalid_argument("PointCloudModelConfig.octree_resolution_m must be > 0, got " +
                                std::to_string(cfg.octree_resolution_m));
  tree_ = std::make_unique<octomap::OcTree>(cfg.octree_resolution_m);
}

void PointCloudModel::build(const std::vector<Eigen::Vector3d>& points) {
  tree_ = std::make_unique<octomap::OcTree>(cfg_.octree_resolution_m);
  leaf_range_.clear();
  points_.clear();
  bounds_.setEmpty();
  // bucket by leaf key; std::map keeps a deterministic order
  source_index_.clear();
  std::map<std::tuple<int, int, int>, std::vector<std::uint32_t>> buckets;
  for (std::uint32_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d& p = points[i];
    if (!finite3(p)) continue;
    octomap::OcTreeKey key;
    if (!tree_->coordToKeyChecked(octomap::point3d(static_cast<float>(p.x()), static_cast<float>(p.y()),
                                                   static_cast<float>(p.z())),
                                  key))
      continue;  // outside the octree's addressable range
    buckets[{key[0], key[1], key[2]}].push_back(i);
  }
  points_.reserve(points.size());
  for (auto& [k, pts] : buckets) {
    const octomap::OcTreeKey key(static_cast<octomap::key_type>(std::get<0>(k)),
                                 static_cast<octomap::key_type>(std::get<1>(k)),
                                 static_cast<octomap::key_type>(std::get<2>(k)));
    // lazy evaluation: no pruning, so every occupied leaf stays at full depth
    tree_->updateNode(key, true, /*lazy_eval=*/true);
    const auto begin = static_cast<std::uint32_t>(points_.size());
    for (const auto i : pts) {
      points_.push_back(points[i]);
      source_index_.push_back(i);
      bounds_.extend(points[i]);
    }
    leaf_range_[key] = {begin, static_cast<std::uint32_t>(points_.size())};
  }
  tree_->updateInnerOccupancy();
}

void PointCloudModel::collectLeaf(const octomap::OcTreeKey& key, const Eigen::Vector3d& q, double r2,
                                  Scratch& s) const {
  const auto it = leaf_range_.find(key);
  if (it == leaf_range_.end()) return;
  for (std::uint32_t i = it->second.first; i < it->second.second; ++i) {
    const double d2 = (points_[i] - q).squaredNorm();
    if (d2 <= r2) s.candidates.emplace_back(d2, i);
  }
}

int PointCloudModel::nearest(const Eigen::Vector3d& q, int n, double radius_m, Scratch& s,
                             std::vector<std::uint32_t>& out, std::vector<double>* d2) const {
  out.clear();
  if (d2) d2->clear();
  s.candidates.clear();
  if (n <= 0 || points_.empty() || !(radius_m > 0.0) || !finite3(q)) return 0;
  const double r2 = radius_m * radius_m;
  // cheap reject: query farther than radius from the cloud's bounding box
  if (bounds_.exteriorDistance(q) > radius_m) return 0;
  const octomap::point3d lo(static_cast<float>(q.x() - radius_m), static_cast<float>(q.y() - radius_m),
                            static_cast<float>(q.z() - radius_m));
  const octomap::point3d hi(static_cast<float>(q.x() + radius_m), static_cast<float>(q.y() + radius_m),
                            static_cast<float>(q.z() + radius_m));
  const unsigned max_depth = tree_->getTreeDepth();
  for (auto it = tree_->begin_leafs_bbx(lo, hi), end = tree_->end_leafs_bbx(); it != end; ++it) {
    if (it.getDepth() == max_depth) {
      collectLeaf(it.getKey(), q, r2, s);
    } else {
      // a pruned (merged) leaf: visit the full-resolution keys it covers inside the box
      const double half = 0.5 * it.getSize();
      const octomap::point3d c = it.getCoordinate();
      const double res = cfg_.octree_resolution_m;
      for (double x = std::max<double>(c.x() - half, lo.x()) + 0.5 * res; x < std::min<double>(c.x() + half, hi.x()) + 0.5 * res; x += res)
        for (double y = std::max<double>(c.y() - half, lo.y()) + 0.5 * res; y < std::min<double>(c.y() + half, hi.y()) + 0.5 * res; y += res)
          for (double z = std::max<double>(c.z() - half, lo.z()) + 0.5 * res; z < std::min<double>(c.z() + half, hi.z()) + 0.5 * res; z += res)
            collectLeaf(tree_->coordToKey(x, y, z), q, r2, s);
    }
  }
  auto& cand = s.candidates;
  const int k = std::min<int>(n, static_cast<int>(cand.size()));
  if (k < static_cast<int>(cand.size()))
    std::nth_element(cand.begin(), cand.begin() + k, cand.end());
  std::sort(cand.begin(), cand.begin() + k);
  for (int i = 0; i < k; ++i) {
    out.push_back(cand[i].second);
    if (d2) d2->push_back(cand[i].first);
  }
  return k;
}

}  // namespace vhmmt::expert

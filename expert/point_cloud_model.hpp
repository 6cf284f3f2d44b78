// Point-cloud model of the patient side for the haptic virtual fixture (paper Sec. II-B
// "Haptics"): many depth frames are compounded into one smooth cloud by voxel-grid averaging,
// the cloud is stored in an OctoMap octree, and the n nearest points to a query point are found
// by iterating the octree leaves in a bounding box around it (OctoMap has no k-NN; docs/facts.md).
//
// Frames: all points handed to the model are in ONE common frame, normally the follower base s
// (camera points are mapped with the hand-eye calibration sTr). Units: metres.
#pragma once

#include <octomap/OcTree.h>
#include <opencv2/core.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <unordered_map>
#include <utility>
#include <vector>

namespace vhmmt::expert {

/// Per-pixel temporal mean of the depth images of a static camera (m, 0 = no return): the first
/// compounding stage for a fixed RGB-D camera. N frames cut the depth noise by sqrt(N) without
/// thickening the surface, which 3D voxel averaging of noisy points does when the noise (~4 mm
/// for a D435 at 1 m) exceeds the voxel.
class DepthFrameAverager {
 public:
  /// depth_m: CV_32F, metres along the optical axis, 0 or non-finite = no return.
  /// @throws std::invalid_argument for another type or a size different from the first frame.
  void add(const cv::Mat& depth_m);
  /// Mean depth of pixels with >= min_count returns (0 elsewhere), CV_32F.
  cv::Mat mean(int min_count = 1) const;
  /// Back-projected mean depth in the camera frame r (OpenCV pinhole, pixels), every stride-th
  /// pixel, pixels farther than max_depth_m dropped.
  std::vector<Eigen::Vector3d> points(double fx, double fy, double cx, double cy, int min_count = 1, int stride = 1,
                                      double max_depth_m = 1e9) const;
  int frames() const { return frames_; }

 private:
  cv::Mat sum_, count_;  // CV_64F, CV_32S
  int frames_ = 0;
};

/// Voxel-grid compounding of depth frames (what the paper did with the ImFusion Suite).
struct CompoundingConfig {
  /// Edge of the averaging voxel (m). Every voxel that received points yields one point, the
  /// mean of all points that fell into it over all frames. 2 mm ~ a D435 at 0.8 m.
  double voxel_size_m = 0.002;
  /// Voxels hit by fewer points than this over all frames are dropped as outliers (flying
  /// pixels, single-frame noise). 1 keeps everything.
  int min_points_per_voxel = 1;
  /// Optional crop box in the common frame (m); points outside are ignored. Disabled if
  /// use_crop is false.
  bool use_crop = false;
  Eigen::Vector3d crop_min{-1e9, -1e9, -1e9};
  Eigen::Vector3d crop_max{1e9, 1e9, 1e9};
  /// Surface smoothing after averaging (moving-least-squares style, m): every voxel mean is
  /// projected onto the PCA plane of its neighbours within this radius. Depth noise comparable
  /// to the voxel spreads one surface over two or three voxel layers; the projection collapses
  /// them back onto one smooth surface. 0 disables. ~2.5 voxels.
  double smoothing_radius_m = 0.005;
  /// At most this many neighbours in the smoothing fit (enough to take all within the radius, so
  /// that the fit is not biased towards the point's own voxel layer); fewer than 6: kept as is.
  int smoothing_neighbors = 64;
  /// After smoothing, points closer than this are merged (voxel grid of this edge, m); 0 keeps
  /// all. Default: the averaging voxel.
  double merge_voxel_m = 0.002;
};

class PointCloudCompounder {
 public:
  /// @throws std::invalid_argument if voxel_size_m is not > 0 or min_points_per_voxel < 1.
  explicit PointCloudCompounder(const CompoundingConfig& cfg = {});

  /// Adds one frame of points already in the common frame (m). Non-finite points are skipped.
  void addPoints(const std::vector<Eigen::Vector3d>& points);
  /// Adds one depth frame given in the camera frame r (OpenCV convention, m), mapped with
  /// cTr (the common frame from the camera; the hand-eye calibration sTr for the base s).
  /// Points with z <= 0 or non-finite coordinates (no depth) are skipped.
  void addFrame(const Eigen::Isometry3d& cTr, const std::vector<Eigen::Vector3d>& points_r);
  void addFrame(const Eigen::Isometry3d& cTr, const std::vector<Eigen::Vector3f>& points_r);

  /// The compounded cloud: one averaged point per voxel with enough support, smoothed and merged
  /// as configured, in a deterministic order.
  std::vector<Eigen::Vector3d> compounded() const;
  /// Only the voxel means (no smoothing), sorted by voxel index.
  std::vector<Eigen::Vector3d> voxelMeans(std::vector<double>* counts = nullptr) const;
  int frames() const { return frames_; }
  std::size_t voxels() const { return acc_.size(); }
  void clear();

 private:
  struct Acc {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0;
  };
  void add(const Eigen::Vector3d& p);
  CompoundingConfig cfg_;
  std::unordered_map<std::uint64_t, Acc> acc_;
  int frames_ = 0;
};

/// Mean of the points in each cubic voxel of edge voxel_m (m), sorted by voxel index.
std::vector<Eigen::Vector3d> voxelDownsample(const std::vector<Eigen::Vector3d>& points, double voxel_m);
/// Projects every point onto the PCA plane of its (up to) k neighbours within radius_m; the fit
/// weights each neighbour by weights[i] (e.g. the number of raw points behind a voxel mean;
/// empty: equal weights).
std::vector<Eigen::Vector3d> smoothCloud(const std::vector<Eigen::Vector3d>& points, double radius_m, int k,
                                         const std::vector<double>& weights = {});

/// Least-squares plane through a neighbourhood (PCA).
struct PlaneFit {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  ///< m, common frame
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();   ///< unit; sign is arbitrary
  /// Smallest / sum of covariance eigenvalues: 0 for perfectly planar points, 1/3 for an
  /// isotropic blob. Used to reject ill-conditioned fits.
  double curvature = 0.0;
  int n_points = 0;
};
/// PCA plane through pts[idx[i]]. Needs >= 3 points (n_points = 0 otherwise).
PlaneFit fitPlane(const std::vector<Eigen::Vector3d>& pts, const std::vector<std::uint32_t>& idx);
/// Weighted PCA plane (weights w[idx[i]] > 0).
PlaneFit fitPlaneWeighted(const std::vector<Eigen::Vector3d>& pts, const std::vector<double>& w,
                          const std::vector<std::uint32_t>& idx);

struct PointCloudModelConfig {
  /// Octree leaf edge (m). The nearest-neighbour search visits the leaves of a box of
  /// +-radius around the query; a leaf of ~2x the compounding voxel keeps both the number of
  /// leaves visited and the points per leaf small.
  double octree_resolution_m = 0.004;
};

/// The compounded cloud in an OctoMap octree. Each occupied leaf owns a contiguous range of
/// the point array (a side table keyed by octomap::OcTreeKey); the octree itself answers the
/// spatial "which leaves intersect this box" question. Immutable after build(); the const
/// queries are thread-safe when each thread passes its own Scratch.
class PointCloudModel {
 public:
  /// Reusable buffers for nearest() so that the 1 kHz loop does not allocate.
  struct Scratch {
    std::vector<std::pair<double, std::uint32_t>> candidates;
  };

  /// @throws std::invalid_argument if octree_resolution_m is not > 0.
  explicit PointCloudModel(const PointCloudModelConfig& cfg = {});
  /// Builds from points in the common frame (m). Non-finite points are dropped.
  void build(const std::vector<Eigen::Vector3d>& points);
  /// For point i of points() (after build's reordering), its index in the input of build().
  const std::vector<std::uint32_t>& sourceIndex() const { return source_index_; }

  /// Up to n nearest points to q within radius_m (m), nearest first, as indices into points().
  /// Returns their count. Squared distances in *d2 if given.
  int nearest(const Eigen::Vector3d& q, int n, double radius_m, Scratch& scratch,
              std::vector<std::uint32_t>& out, std::vector<double>* d2 = nullptr) const;

  const std::vector<Eigen::Vector3d>& points() const { return points_; }
  std::size_t size() const { return points_.size(); }
  std::size_t leaves() const { return leaf_range_.size(); }
  const octomap::OcTree& octree() const { return *tree_; }
  double resolution() const { return cfg_.octree_resolution_m; }
  /// Bounding box of the cloud (m).
  const Eigen::AlignedBox3d& bounds() const { return bounds_; }

 private:
  PointCloudModelConfig cfg_;
  std::unique_ptr<octomap::OcTree> tree_;
  std::vector<Eigen::Vector3d> points_;  // sorted so that each leaf's points are contiguous
  std::vector<std::uint32_t> source_index_;
  std::unordered_map<octomap::OcTreeKey, std::pair<std::uint32_t, std::uint32_t>,
                     octomap::OcTreeKey::KeyHash>
      leaf_range_;  // leaf key -> [begin, end) into points_
  Eigen::AlignedBox3d bounds_;
  void collectLeaf(const octomap::OcTreeKey& key, const Eigen::Vector3d& q, double r2,
                   Scratch& s) const;
};

}  // namespace vhmmt::expert

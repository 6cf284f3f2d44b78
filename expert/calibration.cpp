#include "expert/calibration.hpp"

#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace vhmmt::expert {

namespace {
constexpr double kPi = 3.14159265358979323846;

Eigen::Isometry3d fromRvecTvec(const cv::Vec3d& rv, const cv::Vec3d& tv) {
  cv::Matx33d R;
  cv::Rodrigues(rv, R);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R(r, c);
    T.translation()[r] = tv[r];
  }
  return T;
}
void toRvecTvec(const Eigen::Isometry3d& T, cv::Vec3d& rv, cv::Vec3d& tv) {
  cv::Matx33d R;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R(r, c) = T.linear()(r, c);
    tv[r] = T.translation()[r];
  }
  cv::Rodrigues(R, rv);
}
double angleOf(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp(0.5 * (R.trace() - 1.0), -1.0, 1.0));
}
Eigen::Vector3d randomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d v;
  do v = Eigen::Vector3d(n(rng), n(rng), n(rng));
  while (v.norm() < 1e-9);
  return v.normalized();
}
cv::Mat distortionMat(const CameraIntrinsics& K) {
  if (K.distortion.empty()) return cv::Mat();
  return cv::Mat(K.distortion).clone().reshape(1, 1);
}
}  // namespace

CameraIntrinsics CameraIntrinsics::fromFovy(double fovy_rad, int width, int height) {
  if (!(fovy_rad > 0.0 && fovy_rad < kPi) || width <= 0 || height <= 0) {
    std::ostringstream os;
    os << "CameraIntrinsics::fromFovy: fovy " << fovy_rad << " rad, " << width << " x " << height << " px is invalid";
    throw std::invalid_argument(os.str());
  }
  CameraIntrinsics k;
  k.fy = 0.5 * height / std::tan(0.5 * fovy_rad);
  k.fx = k.fy;
  // pixel centres at integer coordinates: the optical axis goes through the image centre
  k.cx = 0.5 * (width - 1);
  k.cy = 0.5 * (height - 1);
  k.width = width;
  k.height = height;
  return k;
}

std::array<Eigen::Vector3d, 4> markerCorners(double s) {
  const double h = 0.5 * s;
  return {Eigen::Vector3d(-h, h, 0), Eigen::Vector3d(h, h, 0), Eigen::Vector3d(h, -h, 0), Eigen::Vector3d(-h, -h, 0)};
}

std::vector<MarkerDetection> detectMarkers(const cv::Mat& image, const CameraIntrinsics& K,
                                           const std::map<int, double>& sizes_m, int dictionary) {
  if (image.empty()) throw std::invalid_argument("detectMarkers: empty image");
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image, grey, cv::COLOR_RGB2GRAY);
  else if (image.channels() == 4)
    cv::cvtColor(image, grey, cv::COLOR_RGBA2GRAY);
  else
    grey = image;
  const auto dict = cv::aruco::getPredefinedDictionary(dictionary);
  auto prm = cv::aruco::DetectorParameters::create();
  prm->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  prm->cornerRefinementWinSize = 3;  // 7 x 7 px: stays inside the quiet zone of small, oblique markers
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::aruco::detectMarkers(grey, dict, corners, ids, prm);
  std::vector<MarkerDetection> out;
  const cv::Mat dist = distortionMat(K);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    const auto sz = sizes_m.find(ids[i]);
    if (sz == sizes_m.end()) continue;
    const auto obj_e = markerCorners(sz->second);
    std::vector<cv::Point3d> obj;
    std::vector<cv::Point2d> img;
    for (int c = 0; c < 4; ++c) {
      obj.emplace_back(obj_e[c].x(), obj_e[c].y(), obj_e[c].z());
      img.emplace_back(corners[i][c].x, corners[i][c].y);
    }
    cv::Vec3d rv, tv;
    if (!cv::solvePnP(obj, img, K.K(), dist, rv, tv, false, cv::SOLVEPNP_IPPE_SQUARE)) continue;
    std::vector<cv::Point2d> proj;
    cv::projectPoints(obj, rv, tv, K.K(), dist, proj);
    MarkerDetection d;
    d.id = ids[i];
    double ss = 0.0;
    for (int c = 0; c < 4; ++c) {
      d.corners_px[c] = Eigen::Vector2d(img[c].x, img[c].y);
      ss += std::pow(proj[c].x - img[c].x, 2) + std::pow(proj[c].y - img[c].y, 2);
    }
    d.reprojection_rms_px = std::sqrt(ss / 4.0);
    d.rTa = fromRvecTvec(rv, tv);
    out.push_back(d);
  }
  return out;
}

Eigen::Isometry3d linkPoseInBase(const ctrl::Kinematics& kin, const ctrl::Vec7& q, const std::string& link) {
  const auto& names = kin.linkNames();
  if (!names.empty() && link == names.back()) return kin.forward(q);
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == link) return kin.linkPoses(q)[i];
  if (link == "panda_link0" || link == "base" || link == "world_base") return Eigen::Isometry3d::Identity();
  throw std::invalid_argument("linkPoseInBase: link '" + link + "' is not on the kinematic chain of " + kin.sourcePath());
}

std::vector<HandEyeSample> makeHandEyeSamples(const ctrl::Kinematics& kin, const ctrl::Vec7& q,
                                              const std::vector<MarkerModel>& markers,
                                              const std::vector<MarkerDetection>& detections) {
  std::vector<HandEyeSample> out;
  for (const auto& d : detections)
    for (const auto& m : markers) {
      if (m.id != d.id) continue;
      HandEyeSample s;
      s.marker_id = d.id;
      s.sTa = linkPoseInBase(kin, q, m.link) * m.lTa;
      s.rTa = d.rTa;
      s.size_m = m.size_m;
      s.has_corners = true;
      s.corners_px = d.corners_px;
      out.push_back(s);
    }
  return out;
}

HandEyeResult evaluateHandEye(const std::vector<HandEyeSample>& samples, const CameraIntrinsics* K,
                              const Eigen::Isometry3d& sTr) {
  HandEyeResult r;
  r.sTr = sTr;
  r.samples = static_cast<int>(samples.size());
  double st = 0.0, sr = 0.0, sp = 0.0;
  int np = 0;
  const Eigen::Isometry3d rTs = sTr.inverse();
  for (const auto& s : samples) {
    const Eigen::Isometry3d pred = sTr * s.rTa;
    st += (pred.translation() - s.sTa.translation()).squaredNorm();
    sr += std::pow(angleOf(pred.linear().transpose() * s.sTa.linear()), 2);
    if (K && s.has_corners) {
      const auto c = markerCorners(s.size_m);
      for (int i = 0; i < 4; ++i) {
        const Eigen::Vector3d p = rTs * (s.sTa * c[i]);
        if (p.z() <= 0) continue;
        const Eigen::Vector2d uv(K->fx * p.x() / p.z() + K->cx, K->fy * p.y() / p.z() + K->cy);
        sp += (uv - s.corners_px[i]).squaredNorm();
        ++np;
      }
    }
  }
  if (!samples.empty()) {
    r.rms_translation_residual_m = std::sqrt(st / samples.size());
    r.rms_rotation_residual_rad = std::sqrt(sr / samples.size());
  }
  if (np > 0) r.reprojection_rms_px = std::sqrt(sp / np);
  return r;
}

namespace {
Eigen::Isometry3d separableOnce(const std::vector<HandEyeSample>& samples, const std::vector<double>& w,
                                SeparableRotation mode) {
  double wsum = 0.0;
  for (double x : w) wsum += x;
  if (!(wsum > 0.0)) throw std::invalid_argument("solveHandEyeSeparable: weights sum to zero");
  Eigen::Matrix3d R;
  if (mode == SeparableRotation::Orientations) {
    Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
    for (std::size_t i = 0; i < samples.size(); ++i) {
      const Eigen::Quaterniond q(Eigen::Matrix3d(samples[i].sTa.linear() * samples[i].rTa.linear().transpose()));
      const Eigen::Vector4d v = q.normalized().coeffs();
      M += w[i] * v * v.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> es(M);
    Eigen::Quaterniond q;
    q.coeffs() = es.eigenvectors().col(3);  // largest eigenvalue
    R = q.normalized().toRotationMatrix();
  } else {
    // Horn (1987): p = corners in r, y = the same corners in s; maximise sum w y.(R p)
    std::vector<Eigen::Vector3d> P, Y;
    std::vector<double> W;
    for (std::size_t i = 0; i < samples.size(); ++i) {
      const double h = samples[i].size_m > 0.0 ? samples[i].size_m : 0.0;
      const auto c = markerCorners(h);
      for (int k = 0; k < (h > 0.0 ? 4 : 1); ++k) {
        const Eigen::Vector3d ca = h > 0.0 ? c[k] : Eigen::Vector3d::Zero();
        P.push_back(samples[i].rTa * ca);
        Y.push_back(samples[i].sTa * ca);
        W.push_back(w[i]);
      }
    }
    Eigen::Vector3d pm = Eigen::Vector3d::Zero(), ym = Eigen::Vector3d::Zero();
    double ws = 0.0;
    for (std::size_t k = 0; k < P.size(); ++k) {
      pm += W[k] * P[k];
      ym += W[k] * Y[k];
      ws += W[k];
    }
    pm /= ws;
    ym /= ws;
    Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
    for (std::size_t k = 0; k < P.size(); ++k) S += W[k] * (P[k] - pm) * (Y[k] - ym).transpose();
    const double Sxx = S(0, 0), Sxy = S(0, 1), Sxz = S(0, 2), Syx = S(1, 0), Syy = S(1, 1), Syz = S(1, 2),
                 Szx = S(2, 0), Szy = S(2, 1), Szz = S(2, 2);
    Eigen::Matrix4d N;
    N << Sxx + Syy + Szz, Syz - Szy, Szx - Sxz, Sxy - Syx,  //
        Syz - Szy, Sxx - Syy - Szz, Sxy + Syx, Szx + Sxz,   //
        Szx - Sxz, Sxy + Syx, -Sxx + Syy - Szz, Syz + Szy,  //
        Sxy - Syx, Szx + Sxz, Syz + Szy, -Sxx - Syy + Szz;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> es(N);
    const Eigen::Vector4d v = es.eigenvectors().col(3);  // (w, x, y, z)
    R = Eigen::Quaterniond(v(0), v(1), v(2), v(3)).normalized().toRotationMatrix();
  }
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < samples.size(); ++i)
    t += w[i] * (samples[i].sTa.translation() - R * samples[i].rTa.translation());
  t /= wsum;
  Eigen::Isometry3d sTr = Eigen::Isometry3d::Identity();
  sTr.linear() = R;
  sTr.translation() = t;
  return sTr;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}
}  // namespace

HandEyeResult solveHandEyeSeparable(const std::vector<HandEyeSample>& samples, const std::vector<double>& weights,
                                    const SeparableOptions& opt) {
  if (samples.empty()) throw std::invalid_argument("solveHandEyeSeparable: no samples");
  if (!weights.empty() && weights.size() != samples.size()) {
    std::ostringstream os;
    os << "solveHandEyeSeparable: " << weights.size() << " weights for " << samples.size() << " samples";
    throw std::invalid_argument(os.str());
  }
  std::vector<double> w = weights.empty() ? std::vector<double>(samples.size(), 1.0) : weights;
  Eigen::Isometry3d sTr = separableOnce(samples, w, opt.rotation);
  if (opt.outlier_factor > 0.0 && samples.size() >= 4) {
    std::vector<double> et(samples.size()), er(samples.size());
    for (std::size_t i = 0; i < samples.size(); ++i) {
      const Eigen::Isometry3d pred = sTr * samples[i].rTa;
      et[i] = (pred.translation() - samples[i].sTa.translation()).norm();
      er[i] = angleOf(pred.linear().transpose() * samples[i].sTa.linear());
    }
    const double tt = std::max(opt.outlier_factor * median(et), opt.outlier_floor_m);
    const double tr = std::max(opt.outlier_factor * median(er), opt.outlier_floor_rad);
    std::vector<HandEyeSample> in;
    std::vector<double> win;
    for (std::size_t i = 0; i < samples.size(); ++i) {
      // orientation residuals only count when orientations were used
      const bool bad = et[i] > tt || (opt.rotation == SeparableRotation::Orientations && er[i] > tr);
      if (!bad) {
        in.push_back(samples[i]);
        win.push_back(w[i]);
      }
    }
    if (in.size() >= 3 && in.size() < samples.size()) {
      sTr = separableOnce(in, win, opt.rotation);
      HandEyeResult r = evaluateHandEye(in, nullptr, sTr);
      return r;
    }
  }
  return evaluateHandEye(samples, nullptr, sTr);
}

namespace {
Eigen::Isometry3d refineOnce(const std::vector<const HandEyeSample*>& samples, const CameraIntrinsics& K,
                             const Eigen::Isometry3d& sTr0) {
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (const auto* s : samples) {
    const auto c = markerCorners(s->size_m);
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector3d p = s->sTa * c[i];
      obj.emplace_back(p.x(), p.y(), p.z());
      img.emplace_back(s->corners_px[i].x(), s->corners_px[i].y());
    }
  }
  cv::Vec3d rv, tv;
  toRvecTvec(sTr0.inverse(), rv, tv);
  cv::solvePnP(obj, img, K.K(), distortionMat(K), rv, tv, true, cv::SOLVEPNP_ITERATIVE);
  return fromRvecTvec(rv, tv).inverse();
}
double sampleReprojectionRms(const HandEyeSample& s, const CameraIntrinsics& K, const Eigen::Isometry3d& rTs) {
  const auto c = markerCorners(s.size_m);
  double ss = 0.0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d p = rTs * (s.sTa * c[i]);
    if (p.z() <= 0) return INFINITY;
    const Eigen::Vector2d uv(K.fx * p.x() / p.z() + K.cx, K.fy * p.y() / p.z() + K.cy);
    ss += (uv - s.corners_px[i]).squaredNorm();
  }
  return std::sqrt(ss / 4.0);
}
}  // namespace

HandEyeResult refineHandEyeReprojection(const std::vector<HandEyeSample>& samples, const CameraIntrinsics& K,
                                        const Eigen::Isometry3d& sTr_initial, double outlier_px) {
  std::vector<const HandEyeSample*> use;
  for (const auto& s : samples)
    if (s.has_corners && s.size_m > 0.0) use.push_back(&s);
  if (use.empty()) throw std::invalid_argument("refineHandEyeReprojection: no sample with corners (need >= 1 marker view)");
  Eigen::Isometry3d sTr = refineOnce(use, K, sTr_initial);
  // views whose corners disagree with the common solution (partly occluded, blurred) are dropped
  for (int round = 0; round < 2 && outlier_px > 0.0; ++round) {
    std::vector<double> e;
    for (const auto* s : use) e.push_back(sampleReprojectionRms(*s, K, sTr.inverse()));
    std::vector<double> sorted = e;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double thr = std::max(outlier_px, 3.0 * sorted[sorted.size() / 2]);
    std::vector<const HandEyeSample*> keep;
    for (std::size_t i = 0; i < use.size(); ++i)
      if (e[i] <= thr) keep.push_back(use[i]);
    if (keep.size() == use.size() || keep.size() < 2) break;
    use = keep;
    sTr = refineOnce(use, K, sTr);
  }
  std::vector<HandEyeSample> inliers;
  for (const auto* s : use) inliers.push_back(*s);
  return evaluateHandEye(inliers, &K, sTr);
}

HandEyeCalibrator::HandEyeCalibrator(const ctrl::Kinematics& kin, std::vector<MarkerModel> markers,
                                     const CameraIntrinsics& K, int dictionary)
    : kin_(kin), markers_(std::move(markers)), K_(K), dictionary_(dictionary) {
  if (markers_.empty()) throw std::invalid_argument("HandEyeCalibrator: no marker models");
  if (!(K.fx > 0.0 && K.fy > 0.0)) {
    std::ostringstream os;
    os << "HandEyeCalibrator: intrinsics fx = " << K.fx << ", fy = " << K.fy << " must be > 0";
    throw std::invalid_argument(os.str());
  }
  for (const auto& m : markers_) {
    linkPoseInBase(kin_, ctrl::Vec7::Zero(), m.link);  // throws early for an unknown link
    sizes_[m.id] = m.size_m;
  }
}

int HandEyeCalibrator::addView(const cv::Mat& image, const ctrl::Vec7& q) {
  auto det = detectMarkers(image, K_, sizes_, dictionary_);
  det.erase(std::remove_if(det.begin(), det.end(),
                           [&](const MarkerDetection& d) { return d.reprojection_rms_px > max_view_reprojection_px; }),
            det.end());
  const auto s = makeHandEyeSamples(kin_, q, markers_, det);
  samples_.insert(samples_.end(), s.begin(), s.end());
  ++views_;
  return static_cast<int>(s.size());
}

HandEyeResult HandEyeCalibrator::solve(bool refine, const SeparableOptions& opt) const {
  if (samples_.empty())
    throw std::invalid_argument("HandEyeCalibrator::solve: no marker detected in " + std::to_string(views_) + " views");
  HandEyeResult r = solveHandEyeSeparable(samples_, {}, opt);
  if (refine) {
    const int inliers = r.samples;
    r = refineHandEyeReprojection(samples_, K_, r.sTr);
    r.samples = std::min(inliers, r.samples);
  }
  return r;
}

PivotResult pivotCalibration(const std::vector<Eigen::Isometry3d>& sTf) {
  const int n = static_cast<int>(sTf.size());
  if (n < 3) throw std::invalid_argument("pivotCalibration: " + std::to_string(n) + " poses, need >= 3");
  Eigen::MatrixXd A(3 * n, 6);
  Eigen::VectorXd b(3 * n);
  for (int i = 0; i < n; ++i) {
    A.block<3, 3>(3 * i, 0) = sTf[i].linear();
    A.block<3, 3>(3 * i, 3) = -Eigen::Matrix3d::Identity();
    b.segment<3>(3 * i) = -sTf[i].translation();
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd x = svd.solve(b);
  PivotResult r;
  r.tip_f = x.head<3>();
  r.pivot_s = x.tail<3>();
  r.samples = n;
  const auto& sv = svd.singularValues();
  r.condition = sv(5) > 0 ? sv(0) / sv(5) : INFINITY;
  double ss = 0.0;
  for (const auto& T : sTf) ss += (T * r.tip_f - r.pivot_s).squaredNorm();
  r.rms_residual_m = std::sqrt(ss / n);
  return r;
}

std::vector<Eigen::Isometry3d> simulatePivotPoses(const Eigen::Vector3d& tip_f, const Eigen::Isometry3d& sTf_nominal,
                                                  int n, double max_tilt_rad, double pos_noise_m, double rot_noise_rad,
                                                  std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> nd(0.0, 1.0);
  const Eigen::Vector3d pivot = sTf_nominal * tip_f;
  const Eigen::Vector3d axis_s = (sTf_nominal.linear() * tip_f).normalized();  // flange -> tip
  std::vector<Eigen::Isometry3d> out;
  out.reserve(n);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d tilt_axis = randomUnit(rng);
    tilt_axis = (tilt_axis - tilt_axis.dot(axis_s) * axis_s).normalized();
    const Eigen::Matrix3d Rt = Eigen::AngleAxisd(max_tilt_rad * std::abs(u(rng)), tilt_axis).toRotationMatrix() *
                               Eigen::AngleAxisd(max_tilt_rad * u(rng), axis_s).toRotationMatrix();
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Rt * sTf_nominal.linear();
    T.translation() = pivot - T.linear() * tip_f;
    // measurement (FK) noise
    Eigen::Isometry3d N = Eigen::Isometry3d::Identity();
    N.linear() = Eigen::AngleAxisd(rot_noise_rad * nd(rng), randomUnit(rng)).toRotationMatrix();
    N.translation() = pos_noise_m * Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
    out.push_back(T * N);
  }
  return out;
}

PoseError poseError(const Eigen::Isometry3d& est, const Eigen::Isometry3d& truth) {
  PoseError e;
  e.translation_mm = 1e3 * (est.translation() - truth.translation()).norm();
  e.rotation_deg = angleOf(est.linear().transpose() * truth.linear()) * 180.0 / kPi;
  return e;
}

Eigen::Isometry3d perturbPose(const Eigen::Isometry3d& T, double translation_m, double rotation_rad, std::mt19937_64& rng) {
  Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d dir = randomUnit(rng);
  const Eigen::Vector3d axis = randomUnit(rng);
  D.linear() = Eigen::AngleAxisd(rotation_rad, axis).toRotationMatrix();
  D.translation() = translation_m * dir;
  return T * D;
}

StationCalibration injectCalibrationError(const StationCalibration& c, const CalibrationErrorConfig& e) {
  const double v[4] = {e.sTr_translation_mm, e.sTr_rotation_deg, e.fTu_translation_mm, e.fTu_rotation_deg};
  const char* names[4] = {"sTr_translation_mm", "sTr_rotation_deg", "fTu_translation_mm", "fTu_rotation_deg"};
  for (int i = 0; i < 4; ++i)
    if (!(std::isfinite(v[i]) && v[i] >= 0.0)) {
      std::ostringstream os;
      os << "CalibrationErrorConfig." << names[i] << " = " << v[i] << ": must be finite and >= 0";
      throw std::invalid_argument(os.str());
    }
  std::mt19937_64 rng(e.seed);
  StationCalibration out;
  out.sTr = perturbPose(c.sTr, 1e-3 * e.sTr_translation_mm, e.sTr_rotation_deg * kPi / 180.0, rng);
  out.fTu = perturbPose(c.fTu, 1e-3 * e.fTu_translation_mm, e.fTu_rotation_deg * kPi / 180.0, rng);
  return out;
}

}  // namespace vhmmt::expert

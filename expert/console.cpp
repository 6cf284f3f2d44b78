#include "expert/console.hpp"

#include <unistd.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

namespace vhmmt::expert {
namespace {

const cv::Scalar kRed(0, 0, 255), kWhite(235, 235, 235), kGrey(150, 150, 150),
    kPanelBg(22, 22, 22), kTitleBg(48, 40, 36), kGhost(0, 165, 255), kGreen(90, 200, 90);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

constexpr double kStatusScale = 0.52, kMinScale = 0.3;  ///< status bar text; no text smaller (~7 px)

void text(cv::Mat& img, const std::string& s, cv::Point org, double scale, const cv::Scalar& col,
          int thick = 1) {
  cv::putText(img, s, org, kFont, scale, col, thick, cv::LINE_AA);
}

int textWidth(const std::string& s, double scale, int thick = 1) {
  int base = 0;
  return cv::getTextSize(s, kFont, scale, thick, &base).width;
}

/// `scale`, or the largest smaller one (not below kMinScale) at which `s` is at most max_w wide.
double fitScale(const std::string& s, double scale, int max_w, int thick = 1) {
  while (scale > kMinScale && textWidth(s, scale, thick) > max_w) scale = std::max(kMinScale, scale * 0.95);
  return scale;
}

/// `s` cut to at most max_w pixels at `scale`, ending in ".." if cut ("" if nothing fits).
std::string clip(std::string s, double scale, int max_w, int thick = 1) {
  if (textWidth(s, scale, thick) <= max_w) return s;
  while (!s.empty() && textWidth(s + "..", scale, thick) > max_w) s.pop_back();
  return s.empty() ? s : s + "..";
}

/// Text within max_w pixels of org.x: smaller if it must be, cut if even kMinScale is too wide.
void fitText(cv::Mat& img, const std::string& s, cv::Point org, double scale, const cv::Scalar& col, int thick,
             int max_w) {
  scale = fitScale(s, scale, max_w, thick);
  text(img, clip(s, scale, max_w, thick), org, scale, col, thick);
}

/// Text centred on `centre.x` (baseline centre.y) within max_w pixels.
void centredText(cv::Mat& img, const std::string& s, cv::Point centre, double scale, const cv::Scalar& col,
                 int thick, int max_w) {
  scale = fitScale(s, scale, max_w, thick);
  const std::string c = clip(s, scale, max_w, thick);
  text(img, c, {centre.x - textWidth(c, scale, thick) / 2, centre.y}, scale, col, thick);
}

/// A panel title within the panel's width: in full if legible, else up to its first ':' or " (".
void titleText(cv::Mat& panel, const std::string& title, double scale) {
  const int max_w = panel.cols - 12;
  const std::string brief = title.substr(0, std::min(title.find(':'), title.find(" (")));
  fitText(panel, fitScale(title, scale, max_w) >= 0.4 ? title : brief, {6, 16}, scale, kWhite, 1, max_w);
}

int gapAt(double scale) { return int(std::lround(22 * scale / kStatusScale)); }

/// The scale (kStatusScale, or smaller down to kMinScale) at which the items fit max_w in a row.
double rowScale(const std::vector<std::string>& items, int max_w) {
  auto width = [&](double sc) {
    int w = -gapAt(sc);
    for (const auto& i : items) w += textWidth(i, sc) + gapAt(sc);
    return w;
  };
  double scale = kStatusScale;
  while (scale > kMinScale && width(scale) > max_w) scale = std::max(kMinScale, scale * 0.95);
  return scale;
}

/// Largest rectangle of aspect w:h centred in `box`.
cv::Rect fitRect(const cv::Rect& box, int w, int h) {
  const double s = std::min(double(box.width) / w, double(box.height) / h);
  const int rw = std::max(1, int(w * s)), rh = std::max(1, int(h * s));
  return {box.x + (box.width - rw) / 2, box.y + (box.height - rh) / 2, rw, rh};
}

void toBgr(const cv::Mat& src, cv::Mat& dst) {
  if (src.channels() == 1) {
    cv::Mat u8;
    if (src.depth() != CV_8U) src.convertTo(u8, CV_8U); else u8 = src;
    cv::cvtColor(u8, dst, cv::COLOR_GRAY2BGR);
  } else if (src.channels() == 4) {
    cv::cvtColor(src, dst, cv::COLOR_BGRA2BGR);
  } else {
    if (src.depth() != CV_8U) src.convertTo(dst, CV_8U); else dst = src;
  }
}

std::string fmt(const char* f, double v) {
  char b[96];
  std::snprintf(b, sizeof(b), f, v);
  return b;
}

}  // namespace

// ---------------------------------------------------------------- ExpertConsole
ExpertConsole::ExpertConsole(const ConsoleConfig& config) : cfg_(config) {
  if (cfg_.width < 320 || cfg_.height < 180)
    throw std::invalid_argument("ExpertConsole: size must be at least 320x180, got " +
                                std::to_string(cfg_.width) + "x" + std::to_string(cfg_.height));
  const int W = cfg_.width, H = cfg_.height;
  const int bar = std::max(24, H * 36 / 720);
  const int pw = int(std::lround(W * 0.3125));
  const int ch = H - bar;
  status_rect_ = {0, 0, W, bar};
  preview_rect_ = {0, bar, pw, ch};
  live_rect_ = {pw, bar, pw, ch};
  const int rgb_h = int(ch * 0.46);
  rgb_rect_ = {2 * pw, bar, W - 2 * pw, rgb_h};
  view_rect_ = {2 * pw, bar + rgb_h, W - 2 * pw, ch - rgb_h};
  canvas_.create(H, W);
}

void ExpertConsole::setCamera(const ConsoleInput& in) {
  Eigen::Vector3d target = cfg_.camera.target_s;
  if (cfg_.camera.auto_target) {
    if (in.points_s && !in.points_s->empty()) {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (const auto& p : *in.points_s) c += p;
      target = c / double(in.points_s->size());
    } else if (!in.robot_commanded_s.empty()) {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (const auto& p : in.robot_commanded_s) c += p;
      target = c / double(in.robot_commanded_s.size());
    }
  }
  eye_s_ = cfg_.camera.eye_s;
  Eigen::Vector3d f = target - eye_s_;
  if (f.norm() < 1e-9) f = Eigen::Vector3d::UnitX();
  f.normalize();
  Eigen::Vector3d right = f.cross(Eigen::Vector3d::UnitZ());
  if (right.norm() < 1e-6) right = Eigen::Vector3d::UnitY();
  right.normalize();
  const Eigen::Vector3d down = f.cross(right);
  cRs_.row(0) = right.transpose();
  cRs_.row(1) = down.transpose();
  cRs_.row(2) = f.transpose();
  focal_px_ = 0.5 * (view_rect_.height - 22) / std::tan(0.5 * cfg_.camera.vertical_fov_rad);
}

bool ExpertConsole::project(const Eigen::Vector3d& p_s, cv::Point2f* px) const {
  const Eigen::Vector3d pc = cRs_ * (p_s - eye_s_);
  if (pc.z() < 1e-3) return false;
  const double cx = view_rect_.x + 0.5 * view_rect_.width;
  const double cy = view_rect_.y + 22 + 0.5 * (view_rect_.height - 22);
  px->x = float(cx + focal_px_ * pc.x() / pc.z());
  px->y = float(cy + focal_px_ * pc.y() / pc.z());
  return true;
}

namespace {

/// The preview body hatched over and labelled, as the paper covered the laptop during MMT.
void drawCoveredPreview(cv::Mat b) {
  b.setTo(cv::Scalar(55, 55, 55));
  for (int x = -b.rows; x < b.cols; x += 24)
    cv::line(b, {x, b.rows}, {x + b.rows, 0}, cv::Scalar(65, 65, 65), 6);
  centredText(b, "PREVIEW COVERED", {b.cols / 2, b.rows / 2 - 10}, 0.7, kWhite, 2, b.cols - 8);
  centredText(b, "conventional MMT", {b.cols / 2, b.rows / 2 + 20}, 0.55, kGrey, 1, b.cols - 8);
}

/// The image's rectangle in the body: its physical aspect (um) if the spacings are known, else
/// its pixel aspect.
cv::Rect usImageRect(const cv::Rect& body, const cv::Mat& img, const ConsoleInput& in) {
  const bool metric = in.us_spacing_lateral_m > 0 && in.us_spacing_axial_m > 0;
  return metric ? fitRect(body, int(std::lround(img.cols * in.us_spacing_lateral_m * 1e6)),
                          int(std::lround(img.rows * in.us_spacing_axial_m * 1e6)))
                : fitRect(body, img.cols, img.rows);
}

/// Paints the scaled image's empty region (mask == 0) in the empty colour with diagonal hatching;
/// `scratch` caches the hatch pattern for the size of `dst`.
void paintEmpty(cv::Mat& scaled, const cv::Mat& mask, const cv::Rect& dst, cv::Mat3b& scratch,
                const ConsoleConfig& cfg) {
  cv::Mat m, empty;
  cv::resize(mask, m, dst.size(), 0, 0, cv::INTER_NEAREST);
  cv::compare(m, 0, empty, cv::CMP_EQ);
  scaled.setTo(cfg.empty_colour, empty);
  // diagonal hatching over the empty region
  if (scratch.size() != dst.size()) {
    scratch.create(dst.size());
    scratch.setTo(cv::Scalar(0, 0, 0));
    for (int x = -dst.height; x < dst.width; x += 14)
      cv::line(scratch, {x, dst.height}, {x + dst.height, 0}, cv::Scalar(255, 255, 255), 1);
  }
  cv::Mat hatch;
  cv::extractChannel(scratch, hatch, 0);
  hatch &= empty;
  scaled.setTo(cfg.hatch_colour, hatch);
}

/// Red centring guides (paper Fig. 4) at +-guide_half_spacing_m (m) about the image centre line
/// of an image `cols` pixels wide drawn into `dst`.
void drawCentreGuides(cv::Mat& canvas, const cv::Rect& dst, int cols, const ConsoleInput& in,
                      const ConsoleConfig& cfg) {
  const double sx = double(dst.width) / cols;
  const double off_px = in.us_spacing_lateral_m > 0
                            ? cfg.guide_half_spacing_m / in.us_spacing_lateral_m
                            : 0.1 * cols;
  const double cx = 0.5 * (cols - 1);
  for (double xi : {cx - off_px, cx + off_px}) {
    const int x = dst.x + int(std::lround((xi + 0.5) * sx));
    if (x > dst.x && x < dst.x + dst.width) cv::line(canvas, {x, dst.y}, {x, dst.y + dst.height - 1}, kRed, 2);
  }
}

}  // namespace

void ExpertConsole::drawUsPanel(const cv::Rect& r, const char* title, const cv::Mat* img,
                                const cv::Mat* mask, const ConsoleInput& in, bool is_preview) {
  cv::Mat panel = canvas_(r);
  panel.setTo(kPanelBg);
  cv::rectangle(panel, cv::Rect(0, 0, r.width, 22), kTitleBg, cv::FILLED);
  titleText(panel, title, 0.5);
  const cv::Rect body(r.x + 4, r.y + 26, r.width - 8, r.height - 30 - 20);
  const bool covered = is_preview && in.mode == ConsoleMode::kMMT;
  if (covered) {
    // the paper covered the preview laptop during conventional MMT
    drawCoveredPreview(canvas_(body));
    return;
  }
  if (!img || img->empty()) {
    centredText(canvas_, "no signal", {body.x + body.width / 2, body.y + body.height / 2}, 0.6, kGrey, 1, body.width - 8);
    return;
  }
  // true aspect: fit the image's physical size (um), not its pixel count
  const cv::Rect dst = usImageRect(body, *img, in);
  cv::Mat bgr, scaled;
  toBgr(*img, bgr);
  cv::resize(bgr, scaled, dst.size(), 0, 0, cv::INTER_LINEAR);
  if (mask && !mask->empty() && mask->size() == img->size())
    paintEmpty(scaled, *mask, dst, scratch_, cfg_);
  scaled.copyTo(canvas_(dst));
  // red centring guides (paper Fig. 4), symmetric about the image centre line
  if (cfg_.draw_centre_guides) drawCentreGuides(canvas_, dst, img->cols, in, cfg_);
  const int ty = r.y + r.height - 7;
  if (is_preview && in.preview_coverage >= 0)
    fitText(canvas_, fmt("coverage %.0f %%", 100.0 * in.preview_coverage), {r.x + 6, ty}, 0.45, kWhite, 1, r.width - 12);
  if (!is_preview && in.live_us_age_s >= 0)
    fitText(canvas_, fmt("age %.0f ms", 1000.0 * in.live_us_age_s), {r.x + 6, ty}, 0.45, kWhite, 1, r.width - 12);
}

void ExpertConsole::drawRgbPanel(const ConsoleInput& in) {
  const cv::Rect& r = rgb_rect_;
  cv::Mat panel = canvas_(r);
  panel.setTo(kPanelBg);
  cv::rectangle(panel, cv::Rect(0, 0, r.width, 22), kTitleBg, cv::FILLED);
  titleText(panel, "RGB camera (delayed)", 0.5);
  const cv::Rect body(r.x + 4, r.y + 26, r.width - 8, r.height - 30);
  if (!in.rgb || in.rgb->empty()) {
    centredText(canvas_, "no signal", {body.x + body.width / 2, body.y + body.height / 2}, 0.6, kGrey, 1, body.width - 8);
    return;
  }
  const cv::Rect dst = fitRect(body, in.rgb->cols, in.rgb->rows);
  cv::Mat bgr;
  toBgr(*in.rgb, bgr);
  cv::resize(bgr, canvas_(dst), dst.size(), 0, 0, cv::INTER_AREA);
}

namespace {

/// The 3D panel's view below its title bar: projects points (s frame, m) with the console's
/// camera into it and draws there.
struct View3d {
  const ExpertConsole& console;
  cv::Mat clip;   // the view (a region of the canvas)
  cv::Point off;  // its top-left corner on the canvas (px)

  /// The view pixel of p (s, m); false behind the camera or far outside the view.
  bool pixel(const Eigen::Vector3d& p, cv::Point* q) const {
    cv::Point2f f;
    if (!console.project(p, &f)) return false;
    if (std::abs(f.x) > 1e5f || std::abs(f.y) > 1e5f) return false;
    *q = cv::Point(int(std::lround(f.x)), int(std::lround(f.y))) - off;
    return true;
  }
  /// A line from a to b (s, m), colour c, t px thick; not drawn unless both ends project.
  void line(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const cv::Scalar& c, int t) {
    cv::Point pa, pb;
    if (pixel(a, &pa) && pixel(b, &pb)) cv::line(clip, pa, pb, c, t, cv::LINE_AA);
  }
};

/// The floor grid (z = 0 in s), 0.1 m pitch, 1 m square around the camera target t_s.
void drawFloorGrid(View3d& v, const Eigen::Vector3d& t_s) {
  for (int k = -5; k <= 5; ++k) {
    const double o = 0.1 * k;
    v.line({t_s.x() + o, t_s.y() - 0.5, 0}, {t_s.x() + o, t_s.y() + 0.5, 0}, cv::Scalar(60, 55, 52), 1);
    v.line({t_s.x() - 0.5, t_s.y() + o, 0}, {t_s.x() + 0.5, t_s.y() + o, 0}, cv::Scalar(60, 55, 52), 1);
  }
}

/// The patient point cloud (s, m), at most about max_points_drawn points, coloured by height.
void drawCloud(View3d& v, const std::vector<Eigen::Vector3d>& pts, int max_points_drawn) {
  const size_t stride = std::max<size_t>(1, pts.size() / size_t(std::max(1, max_points_drawn)));
  double zmin = 1e300, zmax = -1e300;
  for (size_t i = 0; i < pts.size(); i += stride) zmin = std::min(zmin, pts[i].z()), zmax = std::max(zmax, pts[i].z());
  const double zr = std::max(1e-6, zmax - zmin);
  for (size_t i = 0; i < pts.size(); i += stride) {
    cv::Point q;
    if (!v.pixel(pts[i], &q) || q.x < 0 || q.y < 0 || q.x >= v.clip.cols - 1 || q.y >= v.clip.rows - 1) continue;
    const double a = (pts[i].z() - zmin) / zr;
    const cv::Vec3b col(uchar(120 + 80 * a), uchar(140 + 90 * a), uchar(150 + 90 * a));
    v.clip.at<cv::Vec3b>(q) = col;
    v.clip.at<cv::Vec3b>(q + cv::Point(1, 0)) = col;
    v.clip.at<cv::Vec3b>(q + cv::Point(0, 1)) = col;
    v.clip.at<cv::Vec3b>(q + cv::Point(1, 1)) = col;
  }
}

/// The sweep volume's bounding box as a wireframe.
void drawSweepBox(View3d& v, const VolumeGrid& g) {
  const Eigen::Vector3d n(g.nx - 1, g.ny - 1, g.nz - 1);
  auto corner = [&](int b) {
    return g.indexToS(Eigen::Vector3d((b & 1) ? n.x() : 0, (b & 2) ? n.y() : 0, (b & 4) ? n.z() : 0));
  };
  for (int b = 0; b < 8; ++b)
    for (int bit : {1, 2, 4})
      if (!(b & bit)) v.line(corner(b), corner(b | bit), kGreen, 1);
}

/// A robot as its joint positions j (s, m) joined by lines, colour c, thick px.
void drawChain(View3d& v, const std::vector<Eigen::Vector3d>& j, const cv::Scalar& c, int thick) {
  for (size_t i = 0; i + 1 < j.size(); ++i) v.line(j[i], j[i + 1], c, thick);
  for (const auto& p : j) {
    cv::Point q;
    if (v.pixel(p, &q)) cv::circle(v.clip, q, thick + 1, c, cv::FILLED, cv::LINE_AA);
  }
}

/// The predicted probe plane (red rectangle, like the paper's Fig. 1C) and the ghost's link to it.
void drawProbePlane(View3d& v, const ConsoleInput& in) {
  const ImageGeometry& g = in.probe_geometry;
  const Eigen::Vector3d c00 = in.probe_sTu * g.pixelToProbe(0, 0);
  const Eigen::Vector3d c10 = in.probe_sTu * g.pixelToProbe(g.width - 1, 0);
  const Eigen::Vector3d c11 = in.probe_sTu * g.pixelToProbe(g.width - 1, g.height - 1);
  const Eigen::Vector3d c01 = in.probe_sTu * g.pixelToProbe(0, g.height - 1);
  v.line(c00, c10, kRed, 2);
  v.line(c10, c11, kRed, 2);
  v.line(c11, c01, kRed, 2);
  v.line(c01, c00, kRed, 2);
  if (!in.robot_commanded_s.empty()) v.line(in.robot_commanded_s.back(), in.probe_sTu.translation(), kGhost, 3);
}

}  // namespace

void ExpertConsole::draw3dPanel(const ConsoleInput& in) {
  const cv::Rect& r = view_rect_;
  cv::Mat panel = canvas_(r);
  panel.setTo(cv::Scalar(38, 32, 30));
  setCamera(in);
  View3d v{*this, canvas_(cv::Rect(r.x, r.y + 22, r.width, r.height - 22)), cv::Point(r.x, r.y + 22)};
  // floor grid (z = 0 in s), 0.1 m pitch around the camera target
  drawFloorGrid(v, cfg_.camera.target_s);
  // patient point cloud, coloured by height
  if (in.points_s && !in.points_s->empty()) drawCloud(v, *in.points_s, cfg_.max_points_drawn);
  // sweep volume box
  if (in.sweep_box && in.sweep_box->voxelCount() > 0) drawSweepBox(v, *in.sweep_box);
  // robots: delayed measured (grey) and commanded ghost (orange)
  drawChain(v, in.robot_measured_s, cv::Scalar(170, 170, 170), 2);
  drawChain(v, in.robot_commanded_s, kGhost, 3);
  // predicted probe plane (red rectangle, like the paper's Fig. 1C)
  if (in.has_probe) drawProbePlane(v, in);
  cv::rectangle(panel, cv::Rect(0, 0, r.width, 22), kTitleBg, cv::FILLED);
  titleText(panel, "3D model: cloud, robot ghost (commanded), probe plane", 0.45);
}

namespace {

/// The MMT / VH-MMT badge at the bar's left (narrower below 640 px); returns the x after it.
int drawBadge(cv::Mat& bar, ConsoleMode mode) {
  const bool vh = mode == ConsoleMode::kVHMMT;
  const double k = std::min(1.0, bar.cols / 640.0);
  const int w = int(std::lround(96 * k));
  cv::rectangle(bar, cv::Rect(6, 4, w, bar.rows - 8), vh ? cv::Scalar(60, 140, 40) : cv::Scalar(40, 90, 170),
                cv::FILLED);
  text(bar, vh ? "VH-MMT" : "MMT", {6 + int(std::lround(8 * k)), bar.rows / 2 + int(std::lround(6 * k))}, 0.6 * k,
       kWhite, k < 0.75 ? 1 : 2);
  return 6 + w + 12;
}

/// Time, delay, force, state: labelled, or (compact) the values alone.
std::vector<std::string> statusItems(const ConsoleInput& in, bool compact) {
  const double e2f_ms = 1000.0 * in.delay_e2f_s, f2e_ms = 1000.0 * in.delay_f2e_s;
  const bool same = std::lround(e2f_ms) == std::lround(f2e_ms);  // else "to the robot / back"
  const std::string delay = fmt("%.0f", e2f_ms) + (same ? "" : fmt("/%.0f", f2e_ms)) + " ms";
  std::string force = fmt("%.1f N", in.force_n);
  if (in.measured_force_n >= 0) force += fmt(compact ? " (%.1f)" : " (meas. %.1f N)", in.measured_force_n);
  std::vector<std::string> items{fmt(compact ? "%.2f s" : "t %.2f s", in.time_s),
                                 compact ? delay : "delay " + delay + fmt(" (RTT %.0f ms)", e2f_ms + f2e_ms),
                                 compact ? force : "force " + force};
  if (!in.state.empty()) items.push_back(compact ? in.state : "state " + in.state);
  return items;
}

}  // namespace

// The items in one row, labelled if they fit at a legible size, then the note in what is left.
void ExpertConsole::drawStatus(const ConsoleInput& in) {
  cv::Mat bar = canvas_(status_rect_);
  bar.setTo(cv::Scalar(30, 26, 24));
  const int x0 = in.mode_badge ? drawBadge(bar, in.mode) : 8;
  std::vector<std::string> items = statusItems(in, false);
  double scale = rowScale(items, bar.cols - x0 - 6);
  if (scale < 0.4) scale = rowScale(items = statusItems(in, true), bar.cols - x0 - 6);
  const int y = bar.rows / 2 + int(std::lround(6 * scale / kStatusScale));
  int x = x0;
  for (const auto& s : items) {
    if (bar.cols - x - 6 > 0) fitText(bar, s, {x, y}, scale, kWhite, 1, bar.cols - x - 6);
    x += textWidth(s, scale) + gapAt(scale);
  }
  if (!in.note.empty() && bar.cols - x - 6 >= 40) text(bar, clip(in.note, scale, bar.cols - x - 6), {x, y}, scale, kWhite);
}

const cv::Mat3b& ExpertConsole::compose(const ConsoleInput& in) {
  drawStatus(in);
  drawUsPanel(preview_rect_, "Preview: re-sliced sweep (instant)", in.preview, in.preview_mask, in, true);
  drawUsPanel(live_rect_, "Live ultrasound (delayed)", in.live_us, nullptr, in, false);
  drawRgbPanel(in);
  draw3dPanel(in);
  // panel separators
  for (const cv::Rect& r : {preview_rect_, live_rect_, rgb_rect_, view_rect_})
    cv::rectangle(canvas_, r, cv::Scalar(70, 70, 70), 1);
  return canvas_;
}

// ---------------------------------------------------------------- recording
void writeImageAtomic(const std::string& path, const cv::Mat& img) {
  const std::filesystem::path p(path);
  const std::string ext = p.extension().string();
  if (ext.empty()) throw std::runtime_error("writeImageAtomic: no file extension in " + path);
  const std::string tmp = path + ".tmp" + std::to_string(::getpid()) + ext;
  bool ok = false;
  try {
    ok = cv::imwrite(tmp, img);
  } catch (const cv::Exception& e) {
    ok = false;
  }
  if (!ok) {
    std::remove(tmp.c_str());
    throw std::runtime_error("writeImageAtomic: cannot write " + tmp);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error("writeImageAtomic: cannot rename " + tmp + " to " + path);
  }
}

ConsoleRecorder::ConsoleRecorder(const RecorderConfig& config) : cfg_(config) {
  std::error_code ec;
  std::filesystem::create_directories(cfg_.dir, ec);
  if (ec || !std::filesystem::is_directory(cfg_.dir))
    throw std::runtime_error("ConsoleRecorder: cannot create directory " + cfg_.dir + ": " + ec.message());
  if (!(cfg_.fps > 0)) throw std::invalid_argument("ConsoleRecorder: fps must be > 0, got " + std::to_string(cfg_.fps));
  if (cfg_.png_every < 0) throw std::invalid_argument("ConsoleRecorder: png_every must be >= 0");
}

ConsoleRecorder::~ConsoleRecorder() {
  try {
    close();
  } catch (...) {
  }
}

std::string ConsoleRecorder::videoPath() const {
  return cfg_.video_name.empty() ? std::string() : (std::filesystem::path(cfg_.dir) / cfg_.video_name).string();
}

void ConsoleRecorder::write(const cv::Mat& bgr) {
  if (closed_) throw std::runtime_error("ConsoleRecorder::write after close() (" + videoPath() + ")");
  if (bgr.empty() || bgr.type() != CV_8UC3)
    throw std::runtime_error("ConsoleRecorder::write: need a non-empty CV_8UC3 frame");
  if (frames_ == 0) {
    size_ = bgr.size();
    if (!cfg_.video_name.empty()) {
      const std::filesystem::path final_path = videoPath();
      // keep the extension last so the FFMPEG backend picks the container from it
      video_tmp_ = (final_path.parent_path() /
                    ("." + final_path.stem().string() + ".tmp" + std::to_string(::getpid()) +
                     final_path.extension().string())).string();
      for (const std::string& cc : {cfg_.fourcc, std::string("mp4v")}) {
        if (cc.size() != 4) continue;
        writer_.open(video_tmp_, cv::CAP_FFMPEG, cv::VideoWriter::fourcc(cc[0], cc[1], cc[2], cc[3]),
                     cfg_.fps, size_);
        if (writer_.isOpened()) {
          fourcc_used_ = cc;
          break;
        }
      }
      if (!writer_.isOpened())
        throw std::runtime_error("ConsoleRecorder: cannot open video writer for " + video_tmp_);
    }
  } else if (bgr.size() != size_) {
    throw std::runtime_error("ConsoleRecorder::write: frame size changed from " +
                             std::to_string(size_.width) + "x" + std::to_string(size_.height) + " to " +
                             std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows));
  }
  if (writer_.isOpened()) writer_.write(bgr);
  if (cfg_.png_every > 0 && frames_ % cfg_.png_every == 0) {
    char name[64];
    std::snprintf(name, sizeof(name), "%06lld.png", static_cast<long long>(frames_));
    const std::string path = (std::filesystem::path(cfg_.dir) / (cfg_.png_prefix + name)).string();
    writeImageAtomic(path, bgr);
    pngs_.push_back(path);
  }
  ++frames_;
}

void ConsoleRecorder::close() {
  if (closed_) return;
  closed_ = true;
  if (writer_.isOpened()) {
    writer_.release();
    if (std::rename(video_tmp_.c_str(), videoPath().c_str()) != 0)
      throw std::runtime_error("ConsoleRecorder: cannot rename " + video_tmp_ + " to " + videoPath());
  }
}

}  // namespace vhmmt::expert

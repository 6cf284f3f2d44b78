#include "video/compose.hpp"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "comm/config.hpp"
#include "expert/console.hpp"
#include "expert/point_cloud_model.hpp"
#include "expert/reslice.hpp"
#include "controllers/kinematics.hpp"
#include "expert/teleop_fsm.hpp"
#include "video/timeline.hpp"

namespace vhmmt::video {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

Layout parseLayout(const std::string& s) {
  if (s == "scene") return Layout::kScene;
  if (s == "console") return Layout::kConsole;
  if (s == "side-by-side") return Layout::kSideBySide;
  throw ConfigError("option --layout: '" + s + "' is not one of scene, console, side-by-side");
}

namespace {

double ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

/// What the overlay shows for one run at one moment.
struct Status {
  double t_s = 0, delay_s = 0, force_n = 0;
  std::string state, label, step;  ///< step: the operator's task step (operator_trace.tsv), or empty
};

void drawOverlay(cv::Mat& img, const Status& st) {
  const double scale = std::max(0.45, img.rows / 1080.0 * 0.9);
  const int bar = static_cast<int>(34 * scale + 6);
  cv::Mat roi = img(cv::Rect(0, 0, img.cols, std::min(bar, img.rows)));
  roi *= 0.35;  // darken, keep the scene visible beneath
  char text[256];
  std::snprintf(text, sizeof(text), "%s%st %6.2f s   delay %.2f s   force %5.1f N   %s%s%s", st.label.c_str(),
                st.label.empty() ? "" : "   ", st.t_s, st.delay_s, st.force_n, st.state.c_str(),
                st.step.empty() ? "" : "   step: ", st.step.c_str());
  cv::putText(img, text, cv::Point(int(10 * scale), int(bar * 0.68)), cv::FONT_HERSHEY_SIMPLEX, 0.7 * scale,
              cv::Scalar(255, 255, 255), std::max(1, int(std::round(1.5 * scale))), cv::LINE_AA);
}

void drawProgressBar(cv::Mat& img, double frac) {
  const int h = std::max(4, img.rows / 120);
  const cv::Rect all(0, img.rows - h, img.cols, h);
  img(all) *= 0.3;
  cv::rectangle(img, cv::Rect(0, img.rows - h, int(std::round(frac * img.cols)), h), cv::Scalar(40, 170, 255),
                cv::FILLED);
}

/// One run replayed: its timeline, a scene view or console of the panel size, the sweep volume.
class RunView {
 public:
  RunView(const Source& src, const std::string& panel, cv::Size size) : src_(src), tl_(Timeline::load(src.log_path)) {
    readSummary();
    // "both": the console above the scene, each half the panel's height
    const cv::Size part = panel == "both" ? cv::Size(size.width, size.height / 2) : size;
    if (panel != "console") scene_ = std::make_unique<SceneView>(src_.scene_xml, part.width, part.height);
    if (panel != "scene") {
      expert::ConsoleConfig cc;
      cc.width = part.width;
      cc.height = part.height;
      console_ = std::make_unique<expert::ExpertConsole>(cc);
      if (!tl_.sweep.empty()) buildVolume();
      fTu_ = probeInFlange();
    }
  }
  const Timeline& timeline() const { return tl_; }
  std::optional<Eigen::Vector3d> phantomTop() const { return scene_ ? scene_->phantomTop() : std::nullopt; }
  const Source& source() const { return src_; }

  /// Frame at run time t (us): BGR, panel size, the scene part with the overlay if asked.
  const cv::Mat& frame(utime_t t, const CameraPose& cam, bool overlay) {
    const Status st = status(t);
    cv::Mat scene, console;
    if (scene_) {
      scene = scene_->render(tl_.qAt(t), cam);
      if (overlay) drawOverlay(scene, st);
    }
    if (console_) console = console_->compose(consoleInput(t, st));
    if (scene_ && console_)
      cv::vconcat(console, scene, out_);
    else
      (scene_ ? scene : console).copyTo(out_);
    return out_;
  }

 private:
  void readSummary() {
    const fs::path dir = fs::path(src_.log_path).parent_path();
    if (src_.scene_xml.empty()) src_.scene_xml = (dir / "scene.xml").string();
    std::ifstream in(dir / "summary.json");
    const auto j = in ? nlohmann::json::parse(in, nullptr, false) : nlohmann::json();
    if (!j.is_object()) return;
    if (src_.label.empty()) src_.label = j.value("name", "");
    if (j.contains("mode") && j["mode"].is_string()) src_.mode = j["mode"];
    if (src_.delay_s < 0 && j.contains("delay_s") && j["delay_s"].is_number()) src_.delay_s = j["delay_s"];
    if (j.contains("sweep_volume") && j["sweep_volume"].is_object()) readVolumeSettings(j["sweep_volume"]);
    readSteps(dir / "operator_trace.tsv");
  }

  void readVolumeSettings(const nlohmann::json& v) {
    vol_spacing_m_ = v.value("spacing_m", vol_spacing_m_);
    vol_spacing_z_m_ = v.value("spacing_z_m", vol_spacing_z_m_);
    vol_margin_m_ = v.value("margin_m", vol_margin_m_);
    vol_cfg_.slice_sigma_m = v.value("slice_sigma_m", vol_cfg_.slice_sigma_m);
    if (!v.contains("compression") || !v["compression"].is_object()) return;
    const nlohmann::json& c = v["compression"];
    expert::TissueCompression& tc = vol_cfg_.compression;
    tc.enabled = c.value("enabled", tc.enabled);
    tc.decay_length_m = c.value("decay_length_m", tc.decay_length_m);
    tc.thickness_m = c.value("thickness_m", tc.thickness_m);
    tc.max_indentation_m = c.value("max_indentation_m", tc.max_indentation_m);
    tc.surface_radius_m = c.value("surface_radius_m", tc.surface_radius_m);
  }

  /// The run's sweep volume from the logged sweep; with its compression model, each frame's
  /// indentation below the logged patient model, as the station measured them.
  void buildVolume() {
    std::vector<expert::PosedImage> frames = tl_.sweep;
    if (vol_cfg_.compression.enabled && !tl_.cloud.empty()) {
      surface_ = std::make_unique<expert::PointCloudModel>();
      surface_->build(tl_.cloud);
    }
    for (auto& f : frames) f.indentation_m = indentation(f.sTu);
    vol_.emplace(expert::SweepVolume::fromSweep(frames, vol_spacing_m_, vol_margin_m_, vol_cfg_, vol_spacing_z_m_));
    probe_ = tl_.sweep.front().geometry();  // the probe that took the sweep: the preview's geometry
  }

  double indentation(const Eigen::Isometry3d& sTu) const {
    if (!surface_) return 0.0;
    return expert::indentationAlongBeam(*surface_, sTu, vol_cfg_.compression.surface_radius_m).value_or(0.0);
  }

  /// The operator's task step over time, from the run's operator_trace.tsv (if it has one).
  void readSteps(const fs::path& path) {
    std::ifstream in(path);
    std::string line;
    if (!in || !std::getline(in, line)) return;  // no trace, or no header
    while (std::getline(in, line)) {
      const auto a = line.find('\t'), b = line.find('\t', a + 1);
      if (a == std::string::npos || b == std::string::npos) continue;
      const std::string step = line.substr(a + 1, b - a - 1);
      if (step == "-" || step == "waiting" || step == "alignment") continue;
      steps_.emplace_back(fromSeconds(std::atof(line.substr(0, a).c_str())), step);
    }
  }

  std::string stepAt(utime_t t) const {
    auto it = std::upper_bound(steps_.begin(), steps_.end(), t,
                               [](utime_t v, const std::pair<utime_t, std::string>& s) { return v < s.first; });
    return it == steps_.begin() ? std::string() : std::prev(it)->second;
  }

  /// fTu from a US frame and the state sampled at the same follower time (both logged).
  Eigen::Isometry3d probeInFlange() const {
    for (const auto& u : tl_.us) {
      const StateSample& s = tl_.stateAt(u.t);
      if (s.t == u.t) return s.sTf.inverse() * u.sTi;
    }
    return Eigen::Isometry3d::Identity();
  }

  Status status(utime_t t) const {
    Status st;
    st.t_s = toSeconds(t);
    st.label = src_.label;
    st.force_n = tl_.stateAt(t).force_n;
    const StateSample* seen = tl_.stateSeen(t);
    st.delay_s = src_.delay_s >= 0 ? src_.delay_s : seen ? toSeconds(seen->at - seen->t) : 0.0;
    const GoalSample* g = tl_.goalSeen(t);
    st.state = g ? expert::toString(static_cast<expert::TeleopState>(g->mode)) : "scripted";
    st.step = stepAt(t);
    return st;
  }

  expert::ConsoleInput consoleInput(utime_t t, const Status& st);
  void integrateLive(utime_t upto);

  Source src_;
  Timeline tl_;
  std::unique_ptr<SceneView> scene_;
  std::unique_ptr<expert::ExpertConsole> console_;
  std::optional<expert::SweepVolume> vol_;
  /// The run's volume grid and settings (summary.json "sweep_volume"; these for logs written
  /// before it).
  double vol_spacing_m_ = 0.0003, vol_spacing_z_m_ = 0.0, vol_margin_m_ = 0.002;
  expert::SweepVolumeConfig vol_cfg_;
  std::unique_ptr<expert::PointCloudModel> surface_;  ///< the logged patient model (compression only)
  size_t live_integrated_ = 0;  ///< US frames of the log looked at for live integration so far
  Eigen::Isometry3d fTu_ = Eigen::Isometry3d::Identity();
  std::vector<std::pair<utime_t, std::string>> steps_;  ///< (time, task step) from the trace
  cv::Mat1b preview_, mask_;
  expert::ImageGeometry probe_ = expert::ImageGeometry::defaultProbe();
  cv::Mat out_;
  ctrl::Kinematics kin_ = ctrl::Kinematics::fromUrdf(std::string(VHMMT_SOURCE_DIR) + "/models/panda/panda_probe.urdf");
};

/// The live frames the station integrated into its sweep volume, up to and including log time `upto` (in
/// order, the station's contact rule; frames the station's validator refused are not marked in
/// the log and are integrated too). Time only moves forward in a video.
void RunView::integrateLive(utime_t upto) {
  for (; live_integrated_ < tl_.us.size() && tl_.us[live_integrated_].at <= upto; ++live_integrated_) {
    const ImageSample& u = tl_.us[live_integrated_];
    if (!(u.force_n > vol_->config().live_min_contact_force_n)) continue;
    expert::PosedImage pi;
    pi.image = u.image;
    pi.sTu = u.sTi;
    pi.spacing_lateral_m = u.spacing_lateral_m;
    pi.spacing_axial_m = u.spacing_axial_m;
    pi.utime = u.t;
    pi.indentation_m = indentation(pi.sTu);
    vol_->integrateLive(pi);
  }
}

// The station's console at tick t sees follower messages delivered up to t (the streams leave at
// the end of the follower's period and are delivered before the station's next tick: log time
// <= t) and its own goal of tick t (log time <= t).
expert::ConsoleInput RunView::consoleInput(utime_t t, const Status& st) {
  expert::ConsoleInput ci;
  ci.mode = src_.mode == "mmt" ? expert::ConsoleMode::kMMT : expert::ConsoleMode::kVHMMT;
  ci.time_s = st.t_s;
  ci.delay_e2f_s = ci.delay_f2e_s = st.delay_s;  // the log gives the states' age (follower to expert)
  ci.state = st.state;
  ci.note = src_.label + (st.step.empty() ? "" : ": " + st.step) + " (replayed from " +
            fs::path(src_.log_path).filename().string() + ")";
  const StateSample* s = tl_.stateSeen(t);
  ci.measured_force_n = s ? s->force_n : -1.0;
  const GoalSample* g = tl_.goalSeen(t);
  ci.force_n = g ? g->force_n : 0.0;
  if (const ImageSample* u = tl_.imageSeen(tl_.us, t)) {
    ci.live_us = &u->image;
    ci.live_us_age_s = toSeconds(t - u->t);
    ci.us_spacing_lateral_m = u->spacing_lateral_m;
  }
  if (const ImageSample* r = tl_.imageSeen(tl_.rgb, t)) ci.rgb = &r->image;
  if (!tl_.cloud.empty()) ci.points_s = &tl_.cloud;
  if (vol_) {
    integrateLive(t);
    ci.sweep_box = &vol_->grid();
  }
  if (g) {
    ci.has_probe = true;
    ci.probe_sTu = g->sTf * fTu_;
    if (vol_) {
      ci.preview_coverage = expert::reslice(*vol_, ci.probe_sTu, probe_, preview_, mask_,
                                            indentation(ci.probe_sTu));
      ci.preview = &preview_;
      ci.preview_mask = &mask_;
    }
  }
  if (s)  // the delayed measured robot: joint positions from the logged joint angles
    for (const auto& P : kin_.linkPoses(s->q)) ci.robot_measured_s.push_back(P.translation());
  return ci;
}

void checkSpec(const std::vector<Source>& sources, const VideoSpec& spec) {
  const size_t want = spec.layout == Layout::kSideBySide ? 2 : 1;
  if (sources.size() != want)
    throw ConfigError("layout " + std::string(spec.layout == Layout::kSideBySide ? "side-by-side needs 2 runs" : "scene/console needs 1 run") +
                      ", got " + std::to_string(sources.size()));
  if (spec.width < 320 || spec.height < 180 || spec.width > 1920 || spec.height > 1080 || spec.width % 4 || spec.height % 2)
    throw ConfigError("option --size: " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                      " must lie within 320x180 .. 1920x1080, width a multiple of 4, height even");
  if (spec.panel != "scene" && spec.panel != "console" && spec.panel != "both")
    throw ConfigError("option --panel: '" + spec.panel + "' is not scene, console or both");
}

}  // namespace

VideoStats renderVideo(const std::vector<Source>& sources, const VideoSpec& spec, const std::string& out_mp4,
                       const VideoProgress& progress) {
  checkSpec(sources, spec);
  const bool sbs = spec.layout == Layout::kSideBySide;
  const std::string panel = spec.layout == Layout::kScene ? "scene" : spec.layout == Layout::kConsole ? "console" : spec.panel;
  const cv::Size psize(sbs ? spec.width / 2 : spec.width, spec.height);
  std::vector<std::unique_ptr<RunView>> views;
  for (const auto& s : sources) views.push_back(std::make_unique<RunView>(s, panel, psize));
  std::optional<CameraPath> path;
  // the probe preset looks at the first run's phantom (a console-only video draws no scene)
  const Eigen::Vector3d phantom_top = views[0]->phantomTop().value_or(CameraPose{}.lookat_w);
  if (!spec.camera_path.empty()) path = CameraPath::parse(spec.camera_path, phantom_top);
  const CameraPose fixed = cameraPreset(spec.camera, phantom_top);
  const Timeline& tl0 = views[0]->timeline();
  // default start: the log's first state, down to a whole frame period (frames at k / fps)
  const double t0 = spec.t_start_s >= 0 ? spec.t_start_s : std::floor(toSeconds(tl0.t_begin) * spec.encoder.fps) / spec.encoder.fps;
  double t1 = spec.t_end_s;
  if (t1 < 0) {  // the span all runs cover
    t1 = toSeconds(tl0.t_end);
    for (const auto& v : views) t1 = std::min(t1, toSeconds(v->timeline().t_end));
  }
  if (t1 <= t0) throw ConfigError("options --from/--to: empty window [" + std::to_string(t0) + ", " + std::to_string(t1) + "] s");
  const int64_t n = std::max<int64_t>(1, int64_t(std::floor((t1 - t0) * spec.encoder.fps)) + 1);

  FfmpegWriter writer(out_mp4, spec.width, spec.height, spec.encoder);
  VideoStats stats;
  cv::Mat canvas(spec.height, spec.width, CV_8UC3);
  std::vector<bool> png_done(spec.png_at_s.size(), false);
  Clock::duration t_render{}, t_enc{};
  const auto wall0 = Clock::now();
  for (int64_t k = 0; k < n; ++k) {
    const double ts = t0 + k / spec.encoder.fps;
    const CameraPose cam = path ? path->at(ts - t0) : fixed;
    for (size_t i = 0; i < views.size(); ++i) {
      const auto a = Clock::now();
      const cv::Mat& f = views[i]->frame(fromSeconds(ts), cam, spec.overlay);
      t_render += Clock::now() - a;
      f.copyTo(canvas(cv::Rect(int(i) * psize.width, 0, psize.width, psize.height)));
    }
    if (sbs) cv::line(canvas, {psize.width, 0}, {psize.width, spec.height}, cv::Scalar(255, 255, 255), 2);
    if (spec.progress_bar) drawProgressBar(canvas, n > 1 ? double(k) / double(n - 1) : 1.0);
    for (size_t p = 0; p < spec.png_at_s.size(); ++p)
      if (!png_done[p] && ts + 0.5 / spec.encoder.fps > spec.png_at_s[p]) {
        png_done[p] = true;
        char name[64];
        std::snprintf(name, sizeof(name), "_frame_%.3f.png", spec.png_at_s[p]);
        const std::string pth = (fs::path(spec.png_dir) / (fs::path(out_mp4).stem().string() + name)).string();
        expert::writeImageAtomic(pth, canvas);
        stats.pngs.push_back(pth);
      }
    const auto b = Clock::now();
    writer.write(canvas);
    t_enc += Clock::now() - b;
    if (progress) progress(double(k + 1) / double(n));
  }
  writer.close();
  stats.frames = n;
  stats.render_ms_per_frame = ms(t_render) / n;
  stats.encode_ms_per_frame = ms(t_enc) / n;
  stats.total_ms_per_frame = ms(Clock::now() - wall0) / n;
  return stats;
}

}  // namespace vhmmt::video

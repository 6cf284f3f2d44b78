#include "video/compose.hpp"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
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
  void setLabel(const std::string& label) { src_.label = label; }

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
    if (src_.mode.empty() && j.contains("mode") && j["mode"].is_string()) src_.mode = j["mode"];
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
  ci.mode_badge = !src_.mode.empty();  // a lockstep run has no teleop mode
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

std::string secs(double t_s) {
  char b[48];
  std::snprintf(b, sizeof(b), "%.3f", t_s);
  return b;
}

void checkTimes(const VideoSpec& spec) {
  auto nonNegative = [](const char* option, double t) {
    if (!(t >= 0)) throw ConfigError(std::string("option ") + option + ": " + secs(t) + " s is negative (run time starts at 0)");
  };
  if (spec.t_start_s) nonNegative("--from", *spec.t_start_s);
  if (spec.t_end_s) nonNegative("--to", *spec.t_end_s);
  for (double t : spec.png_at_s) nonNegative("--png-at", t);
  if (spec.t_start_s && spec.t_end_s && *spec.t_end_s <= *spec.t_start_s)
    throw ConfigError("options --from/--to: empty window [" + secs(*spec.t_start_s) + ", " + secs(*spec.t_end_s) + "] s");
}

}  // namespace

void checkSpec(size_t runs, const VideoSpec& spec) {
  const size_t want = spec.layout == Layout::kSideBySide ? 2 : 1;
  if (runs != want)
    throw ConfigError("layout " + std::string(spec.layout == Layout::kSideBySide ? "side-by-side needs 2 runs" : "scene/console needs 1 run") +
                      ", got " + std::to_string(runs));
  if (spec.width < 320 || spec.height < 180 || spec.width > 1920 || spec.height > 1080 || spec.width % 4 || spec.height % 2)
    throw ConfigError("option --size: " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                      " must lie within 320x180 .. 1920x1080, width a multiple of 4, height even");
  if (spec.panel != "scene" && spec.panel != "console" && spec.panel != "both")
    throw ConfigError("option --panel: '" + spec.panel + "' is not scene, console or both");
  checkTimes(spec);
}

namespace {

/// The frames of a video: t0 + k / fps for k < n, none past t1 (s), within the span every log
/// covers; the frame each PNG time asks for.
struct Window {
  double t0 = 0, t1 = 0, fps = 1;
  int64_t n = 0;
  std::vector<int64_t> png_frames;  ///< per VideoSpec::png_at_s
  double at(int64_t k) const { return t0 + double(k) / fps; }
};

/// The frame nearest each PNG time; more than half a period outside the window is an error.
std::vector<int64_t> pngFrames(const Window& w, const VideoSpec& spec, const std::string& span) {
  std::vector<int64_t> frames;
  for (double t : spec.png_at_s) {
    const double k = std::round((t - w.t0) * w.fps);
    if (k < 0 || k > double(w.n - 1))
      throw ConfigError("option --png-at: " + secs(t) + " s is outside the video, which spans [" + secs(w.t0) + ", " +
                        secs(w.at(w.n - 1)) + "] s (the log" + span);
    frames.push_back(int64_t(k));
  }
  return frames;
}

Window window(const std::vector<std::unique_ptr<RunView>>& views, const VideoSpec& spec) {
  double begin = 0, end = std::numeric_limits<double>::infinity();
  for (const auto& v : views) {
    begin = std::max(begin, toSeconds(v->timeline().t_begin));
    end = std::min(end, toSeconds(v->timeline().t_end));
  }
  const std::string span = (views.size() > 1 ? "s both cover [" : " spans [") + secs(begin) + ", " + secs(end) + "] s)";
  Window w;
  w.fps = spec.encoder.fps;
  // default start: the log's first state, down to a whole frame period (frames at k / fps)
  w.t0 = spec.t_start_s.value_or(std::floor(begin * w.fps) / w.fps);
  if (w.t0 >= end) throw ConfigError("option --from: " + secs(w.t0) + " s is not before the end of the log (the log" + span);
  w.t1 = std::min(spec.t_end_s.value_or(end), end);
  if (spec.t_end_s && *spec.t_end_s > end)
    std::fprintf(stderr, "vhmmt video: --to %s s is past the end of the log (the log%s: the video ends at %s s\n",
                 secs(*spec.t_end_s).c_str(), span.c_str(), secs(end).c_str());
  if (w.t1 <= w.t0) throw ConfigError("options --from/--to: empty window [" + secs(w.t0) + ", " + secs(w.t1) + "] s");
  w.n = int64_t(std::floor((w.t1 - w.t0) * w.fps + 1e-9)) + 1;
  w.png_frames = pngFrames(w, spec, span);
  return w;
}

/// PNG of frame k (if a PNG time asked for it), named by the frame's time.
void writePng(const Window& w, int64_t k, const cv::Mat& canvas, const VideoSpec& spec, const std::string& out_mp4,
              VideoStats* stats) {
  if (std::find(w.png_frames.begin(), w.png_frames.end(), k) == w.png_frames.end()) return;
  const std::string name = fs::path(out_mp4).stem().string() + "_frame_" + secs(w.at(k)) + ".png";
  const std::string path = (fs::path(spec.png_dir) / name).string();
  expert::writeImageAtomic(path, canvas);
  stats->pngs.push_back(path);
}

/// The runs replayed, labelled distinctly (labels: as drawn).
std::vector<std::unique_ptr<RunView>> openViews(const std::vector<Source>& sources, const std::string& panel,
                                                cv::Size size, std::vector<std::string>* labels) {
  std::vector<std::unique_ptr<RunView>> views;
  std::vector<std::string> logs;
  for (const auto& s : sources) {
    views.push_back(std::make_unique<RunView>(s, panel, size));
    labels->push_back(views.back()->source().label);
    logs.push_back(s.log_path);
  }
  *labels = distinctLabels(*labels, logs);
  for (size_t i = 0; i < views.size(); ++i) views[i]->setLabel((*labels)[i]);
  return views;
}

}  // namespace

std::vector<std::string> distinctLabels(std::vector<std::string> labels, const std::vector<std::string>& logs) {
  auto folder = [&](size_t i) { return fs::path(logs[i]).parent_path().filename().string(); };
  auto tag = [](const std::string& label, const std::string& t) { return label.empty() ? t : label + " (" + t + ")"; };
  const std::vector<std::string> given = labels;
  for (size_t i = 0; i < given.size(); ++i) {
    const auto same = [&](size_t j) { return j != i && given[j] == given[i]; };
    bool dup = false, dup_folder = false;
    for (size_t j = 0; j < given.size(); ++j) {
      dup = dup || same(j);
      dup_folder = dup_folder || (same(j) && folder(j) == folder(i));
    }
    if (dup) labels[i] = dup_folder ? tag(given[i], "#" + std::to_string(i + 1)) : tag(given[i], folder(i));
  }
  return labels;
}

VideoStats renderVideo(const std::vector<Source>& sources, const VideoSpec& spec, const std::string& out_mp4,
                       const VideoProgress& progress) {
  checkSpec(sources.size(), spec);
  const bool sbs = spec.layout == Layout::kSideBySide;
  const std::string panel = spec.layout == Layout::kScene ? "scene" : spec.layout == Layout::kConsole ? "console" : spec.panel;
  const cv::Size psize(sbs ? spec.width / 2 : spec.width, spec.height);
  VideoStats stats;
  const std::vector<std::unique_ptr<RunView>> views = openViews(sources, panel, psize, &stats.labels);
  const Window w = window(views, spec);
  std::optional<CameraPath> path;
  // the probe preset looks at the first run's phantom (a console-only video draws no scene)
  const Eigen::Vector3d phantom_top = views[0]->phantomTop().value_or(CameraPose{}.lookat_w);
  if (!spec.camera_path.empty()) path = CameraPath::parse(spec.camera_path, phantom_top);
  const CameraPose fixed = cameraPreset(spec.camera, phantom_top);

  FfmpegWriter writer(out_mp4, spec.width, spec.height, spec.encoder);
  cv::Mat canvas(spec.height, spec.width, CV_8UC3);
  Clock::duration t_render{}, t_enc{};
  const auto wall0 = Clock::now();
  for (int64_t k = 0; k < w.n; ++k) {
    const double ts = w.at(k);
    const CameraPose cam = path ? path->at(ts - w.t0) : fixed;
    for (size_t i = 0; i < views.size(); ++i) {
      const auto a = Clock::now();
      const cv::Mat& f = views[i]->frame(fromSeconds(ts), cam, spec.overlay);
      t_render += Clock::now() - a;
      f.copyTo(canvas(cv::Rect(int(i) * psize.width, 0, psize.width, psize.height)));
    }
    if (sbs) cv::line(canvas, {psize.width, 0}, {psize.width, spec.height}, cv::Scalar(255, 255, 255), 2);
    if (spec.progress_bar) drawProgressBar(canvas, w.n > 1 ? double(k) / double(w.n - 1) : 1.0);
    writePng(w, k, canvas, spec, out_mp4, &stats);
    const auto b = Clock::now();
    writer.write(canvas);
    t_enc += Clock::now() - b;
    if (progress) progress(double(k + 1) / double(w.n));
  }
  writer.close();
  stats.frames = w.n;
  stats.t_start_s = w.t0;
  stats.t_end_s = w.at(w.n - 1);
  stats.render_ms_per_frame = ms(t_render) / w.n;
  stats.encode_ms_per_frame = ms(t_enc) / w.n;
  stats.total_ms_per_frame = ms(Clock::now() - wall0) / w.n;
  return stats;
}

}  // namespace vhmmt::video

// vhmmt video: videos of runs, from scenarios (run first) or replayed from their LCM logs.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>

#include "comm/config.hpp"
#include "tools/command.hpp"
#include "chain/output.hpp"
#include "chain/spec.hpp"
#include "video/compose.hpp"

namespace {
namespace fs = std::filesystem;
using namespace vhmmt::video;

struct VideoOptions {
  std::vector<std::string> scenarios, logs, labels;
  std::string out = "out/video.mp4", layout = "scene", size = "1280x720";
  VideoSpec spec;
  bool quiet = false;
};

void parseSize(const std::string& s, VideoSpec* spec) {
  int w = 0, h = 0;
  char x = 0, extra = 0;
  if (std::sscanf(s.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || x != 'x')
    throw vhmmt::ConfigError("option --size: expected WIDTHxHEIGHT (e.g. 1920x1080), got '" + s + "'");
  spec->width = w;
  spec->height = h;
}

/// Checks each scenario before any runs: it loads, and it writes the log the video replays.
void checkScenarios(const std::vector<std::string>& scenarios) {
  for (const auto& s : scenarios)
    if (!vhmmt::chain::loadScenario(s).output.lcm_log)
      throw vhmmt::ConfigError(s + ": key 'output.lcm_log' is false, but the video replays the run's log (set it true)");
}

/// OUT_DIR/run_STEM per scenario; a stem given twice (files of the same name in different
/// folders) gets run_STEM_2, _3, ... so no run overwrites another.
std::vector<fs::path> runDirs(const std::vector<std::string>& scenarios, const fs::path& dir) {
  std::vector<fs::path> dirs;
  for (const auto& s : scenarios) {
    const std::string base = "run_" + fs::path(s).stem().string();
    fs::path d = dir / base;
    for (int k = 2; std::find(dirs.begin(), dirs.end(), d) != dirs.end(); ++k) d = dir / (base + "_" + std::to_string(k));
    dirs.push_back(d);
  }
  return dirs;
}

/// Runs a scenario with `vhmmt run` into DIR and returns DIR/run.lcm.
std::string runScenario(const std::string& scenario, const fs::path& dir, bool quiet) {
  const std::string self = vhmmt::tools::selfExecutable();
  const std::string cmd = "'" + self + "' run " + (quiet ? "-q '" : "'") + scenario + "' --out '" + dir.string() + "'";
  if (!quiet) std::cerr << "vhmmt video: running " << scenario << " -> " << dir.string() << "\n";
  if (std::system(cmd.c_str()) != 0) throw std::runtime_error("vhmmt video: the run failed: " + cmd);
  const fs::path log = dir / "run.lcm";
  if (!fs::exists(log)) throw vhmmt::ConfigError(scenario + ": key 'output.lcm_log': the run wrote no log (set it true)");
  return log.string();
}

void progressBar(double f) {
  const int n = static_cast<int>(f * 40 + 0.5);
  std::fprintf(stderr, "\r  [%s%s] %3d %%", std::string(n, '#').c_str(), std::string(40 - n, '.').c_str(),
               static_cast<int>(100 * f + 0.5));
  if (f >= 1.0) std::fprintf(stderr, "\n");
}

void addOptions(CLI::App& app, VideoOptions& o) {
  app.add_option("scenarios", o.scenarios, "scenario YAML(s) to run first (1, or 2 for side-by-side)")
      ->check(CLI::ExistingFile);
  app.add_option("--from-log", o.logs, "replay this run.lcm instead of running (repeat for side-by-side)")
      ->check(CLI::ExistingFile);
  app.add_option("--out,-o", o.out, "output MP4 (H.264); scenario runs go to OUT_DIR/run_NAME/")->capture_default_str();
  app.add_option("--layout", o.layout, "scene, console or side-by-side")->capture_default_str();
  app.add_option("--panel", o.spec.panel, "side-by-side: what each half shows (scene, console, or both: console above scene)")->capture_default_str();
  app.add_option("--size", o.size, "WIDTHxHEIGHT, up to 1920x1080")->capture_default_str();
  app.add_option("--fps", o.spec.encoder.fps, "frames per second")->check(CLI::Range(1.0, 120.0))->capture_default_str();
  app.add_option("--crf", o.spec.encoder.crf, "x264 quality (lower is better)")->check(CLI::Range(0, 51))->capture_default_str();
  app.add_option_function<double>("--from", [&o](double t) { o.spec.t_start_s = t; },
                                  "start at this run time (s, >= 0, before the log's end; default: the log's start)");
  app.add_option_function<double>("--to", [&o](double t) { o.spec.t_end_s = t; },
                                  "end at this run time (s, > --from; the frame at --to is the last one; past the "
                                  "log's end: the log's end, with a note; default: the log's end)");
  app.add_option("--camera", o.spec.camera, "preset: overview, side, front, top, probe, rgbd")->capture_default_str();
  app.add_option("--camera-path", o.spec.camera_path, "moving camera: key frames T:PRESET,... (T in s from the start)");
  app.add_option("--label", o.labels, "label per run (default: the run's name)");
  app.add_option("--png-at", o.spec.png_at_s,
                 "also write the video frame nearest this run time (s, inside the video) as PNG next to the video "
                 "(VIDEO_frame_T.png, T the frame's time)");
  app.add_flag("--no-overlay", [&o](int64_t) { o.spec.overlay = false; }, "no time/delay/force/state overlay");
  app.add_flag("--no-progress-bar", [&o](int64_t) { o.spec.progress_bar = false; }, "no timeline bar in the video");
  app.add_flag("--quiet,-q", o.quiet, "no progress output");
}

std::function<int()> setupVideo(CLI::App& app) {
  auto o = std::make_shared<VideoOptions>();
  addOptions(app, *o);
  app.footer(
      "Replays logged ROBOT_STATE (joint angles: the follower scene rendered with MuJoCo/OSMesa from "
      "the run's scene.xml), US_FRAME, RGB_FRAME, GOAL_POSE (FSM state, haptic force, the preview's "
      "pose) and SWEEP_FRAME (the sweep volume the preview is re-sliced from) without simulating. "
      "Writes OUT (H.264, yuv420p) and OUT.json (frames, the first and last frame's run time, the labels "
      "drawn, PNGs, render/encode ms per frame). Scenarios are checked before any runs (each needs "
      "output.lcm_log: true) and run into OUT_DIR/run_STEM/ (run_STEM_2/ for a second file of that name); "
      "runs with equal labels are told apart by their folder. Times are run times (s, >= 0) inside the "
      "span the logs cover: a --to past it is clamped to its end, a --from or --png-at outside it is an error.");
  return [o]() {
    o->spec.layout = parseLayout(o->layout);
    parseSize(o->size, &o->spec);
    const fs::path dir = fs::path(o->out).parent_path().empty() ? fs::path(".") : fs::path(o->out).parent_path();
    fs::create_directories(dir);
    checkSpec(o->scenarios.size() + o->logs.size(), o->spec);
    checkScenarios(o->scenarios);
    std::vector<Source> sources;
    const std::vector<fs::path> run_dirs = runDirs(o->scenarios, dir);
    for (size_t i = 0; i < o->scenarios.size(); ++i)
      sources.push_back({runScenario(o->scenarios[i], run_dirs[i], o->quiet), "", "", "", -1});
    for (const auto& l : o->logs) sources.push_back({l, "", "", "", -1});
    for (size_t i = 0; i < o->labels.size() && i < sources.size(); ++i) sources[i].label = o->labels[i];
    o->spec.png_dir = dir.string();
    if (!o->quiet) std::cerr << "vhmmt video: " << o->layout << " " << o->size << " -> " << o->out << "\n";
    const VideoStats st = renderVideo(sources, o->spec, o->out, o->quiet ? VideoProgress{} : progressBar);
    nlohmann::json j{{"video", o->out}, {"layout", o->layout}, {"width", o->spec.width}, {"height", o->spec.height},
                     {"fps", o->spec.encoder.fps}, {"frames", st.frames}, {"render_ms_per_frame", st.render_ms_per_frame},
                     {"encode_ms_per_frame", st.encode_ms_per_frame}, {"total_ms_per_frame", st.total_ms_per_frame},
                     {"t_start_s", st.t_start_s}, {"t_end_s", st.t_end_s}, {"labels", st.labels},
                     {"pngs", st.pngs}};
    vhmmt::chain::writeFileAtomic(o->out + ".json", j.dump(2) + "\n");
    if (!o->quiet)
      std::fprintf(stderr, "done: %lld frames, render %.1f ms/frame, encode %.1f ms/frame, total %.1f ms/frame\n",
                   static_cast<long long>(st.frames), st.render_ms_per_frame, st.encode_ms_per_frame, st.total_ms_per_frame);
    return 0;
  };
}

}  // namespace

VHMMT_COMMAND(video, "render a video of a run (scene, console, side by side), from a scenario or its LCM log",
              setupVideo);

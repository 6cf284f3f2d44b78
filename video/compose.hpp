// `vhmmt video`: frames of one or two runs replayed from their LCM logs, composed into a
// layout with overlays, encoded to H.264.
//   scene:        the follower scene (SceneView) at the follower's time, overlays on top
//   console:      the expert console (expert::ExpertConsole) as the expert saw it: delayed
//                 live US and RGB, the re-sliced preview from the logged sweep (compounded with
//                 the run's spacing, live frames in contact integrated as the station did) at the
//                 logged goal (VH-MMT; covered in MMT), the logged patient cloud and the delayed
//                 measured robot in the 3D view
//   side-by-side: two runs, each half showing `panel` (scene, console, or both: the console above
//                 the scene), labelled
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "video/encoder.hpp"
#include "video/scene_view.hpp"

namespace vhmmt::video {

enum class Layout { kScene, kConsole, kSideBySide };
/// "scene", "console", "side-by-side". @throws vhmmt::ConfigError naming the value.
Layout parseLayout(const std::string& s);

/// One run to show: its log, the scene MJCF it was simulated in, a label, the console mode.
struct Source {
  std::string log_path;
  std::string scene_xml;       ///< default: scene.xml next to the log
  std::string label;           ///< default: the run's name from summary.json next to the log
  /// console: "vhmmt" shows the preview and its badge, "mmt" covers it; default: summary.json's
  /// "mode" (a lockstep run has none: no badge)
  std::string mode;
  double delay_s = -1;         ///< shown in the overlay; < 0: measured from the log
};

struct VideoSpec {
  Layout layout = Layout::kScene;
  std::string panel = "both";    ///< side-by-side: what each half shows (scene, console, both)
  int width = 1280, height = 720;
  /// Window in run time (s), default the span all runs' logs cover; negative or --from >= --to:
  /// ConfigError. A start at or past the logs' end is an error; an end past it is clamped to it
  /// (one stderr line), so every frame shows a time the logs hold.
  std::optional<double> t_start_s, t_end_s;
  std::string camera = "overview";      ///< preset (scene_view.hpp)
  std::string camera_path;              ///< "T:PRESET,..."; overrides camera
  bool overlay = true;                  ///< time, delay, force, FSM state, label
  bool progress_bar = true;             ///< a timeline bar along the bottom of the video
  EncoderConfig encoder;
  /// Also write the video frames nearest these run times as PNG; a time more than half a frame
  /// period outside the window is a ConfigError naming it and the window.
  std::vector<double> png_at_s;
  std::string png_dir;  ///< where: <video stem>_frame_T.png, T the drawn frame's time (%.3f s)
};

struct VideoStats {
  int64_t frames = 0;
  double render_ms_per_frame = 0;   ///< scene rendering (OSMesa) or console composition, per frame
  double encode_ms_per_frame = 0;   ///< piping to ffmpeg (includes waiting for the encoder)
  double total_ms_per_frame = 0;
  std::vector<std::string> pngs;
  double t_start_s = 0, t_end_s = 0;  ///< the first and the last frame's run time (s)
  std::vector<std::string> labels;    ///< per run, as drawn (distinctLabels)
};

/// The runs' labels made distinct: equal labels (two empty ones too) get the run's folder name
/// (the log's parent), or, if that is equal too, their position ("#2").
std::vector<std::string> distinctLabels(std::vector<std::string> labels, const std::vector<std::string>& logs);

/// Progress: fraction of frames done (0..1).
using VideoProgress = std::function<void(double)>;

/// What can be checked before any log is read: the number of runs, size, panel, times (all >= 0,
/// --from < --to). @throws vhmmt::ConfigError naming the option.
void checkSpec(size_t runs, const VideoSpec& spec);

/// Renders `sources` (1, or 2 for side-by-side) into out_mp4. @throws vhmmt::ConfigError for bad
/// specs, std::runtime_error for unreadable logs/scenes or encoder failures.
VideoStats renderVideo(const std::vector<Source>& sources, const VideoSpec& spec, const std::string& out_mp4,
                       const VideoProgress& progress = {});

}  // namespace vhmmt::video

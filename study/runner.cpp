#include "study/runner.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <utility>
#include <cstring>

#include "comm/config.hpp"
#include "comm/out_folder.hpp"
#include "comm/process.hpp"

namespace vhmmt::study {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

void writeAtomic(const std::string& path, const std::string& content) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error("cannot write '" + tmp + "'");
    f << content;
    f.flush();
    if (!f) throw std::runtime_error("cannot write '" + tmp + "'");
  }
  fs::rename(tmp, path);
}

namespace {

/// The node at a dotted JSON path, or nullptr.
const nlohmann::json* jsonPathNode(const nlohmann::json& j, const std::string& path) {
  const nlohmann::json* n = &j;
  std::stringstream ss(path);
  std::string part;
  while (std::getline(ss, part, '.')) {
    if (!n->is_object() || !n->contains(part)) return nullptr;
    n = &(*n)[part];
  }
  return n;
}

}  // namespace

double jsonPathNumber(const nlohmann::json& j, const std::string& path) {
  const nlohmann::json* n = jsonPathNode(j, path);
  if (n && n->is_boolean()) return n->get<bool>() ? 1.0 : 0.0;
  return n && n->is_number() ? n->get<double>() : std::nan("");
}

std::string unmeasuredWarning(const std::string& measure, const std::string& path,
                              const std::vector<nlohmann::json>& summaries) {
  for (const auto& s : summaries)
    if (std::isfinite(jsonPathNumber(s, path))) return "";
  if (summaries.empty()) return "";
  const nlohmann::json* n = jsonPathNode(summaries.front(), path);
  const std::string what = !n ? "absent" : n->is_object() ? "an object" : n->is_array() ? "a list"
                           : n->is_string() ? "a string" : n->is_null() ? "null" : "not a number";
  return "measure '" + measure + "' (path '" + path + "') is not a number in any case's summary.json (" + what +
         " in the first): its column is empty";
}

nlohmann::json readResult(const std::string& path) {
  std::ifstream f(path);
  if (!f) return nullptr;
  const auto j = nlohmann::json::parse(f, nullptr, false);
  const bool ok = j.is_object() && j.contains("status") && (j["status"] == "ok" || j["status"] == "failed");
  return ok ? j : nlohmann::json(nullptr);
}

namespace {

/// Folders written before study.json named its kind: a sweep's case files say `# vhmmt tune`.
std::string legacyKind(const std::string& dir, const nlohmann::json& m) {
  if (!m["cases"].is_array() || m["cases"].empty() || !m["cases"][0].contains("id")) return "study";
  std::ifstream f(fs::path(dir) / "cases" / (m["cases"][0]["id"].get<std::string>() + ".yaml"));
  std::string first;
  std::getline(f, first);
  return first.rfind("# vhmmt tune", 0) == 0 ? "tune" : "study";
}

}  // namespace

nlohmann::json readManifest(const std::string& dir) {
  const fs::path p = fs::path(dir) / "study.json";
  std::error_code ec;
  if (!fs::exists(p, ec)) throw ConfigError(dir + ": no study.json (not a `vhmmt study` or `vhmmt tune` output folder)");
  std::ifstream f(p);
  auto j = nlohmann::json::parse(f, nullptr, false);
  if (!j.is_object() || !j["digest"].is_string() || !j["cases"].is_array() || !j["name"].is_string())
    throw ConfigError(p.string() + ": unreadable (truncated, or not a vhmmt manifest with name, digest and cases)");
  if (!j.contains("kind")) j["kind"] = legacyKind(dir, j);
  return j;
}

nlohmann::json manifest(const Study& st) {
  const StudySpec& s = st.spec;
  nlohmann::json j;
  j["format"] = "vhmmt-study-1";
  j["kind"] = s.kind;
  j["name"] = s.name;
  j["source"] = s.source;
  j["base"] = s.base;
  j["digest"] = st.digest;
  j["order"] = s.order;
  j["seed"] = s.seed;
  for (const auto& c : s.conditions) j["conditions"].push_back(c.name);
  for (const auto& m : s.measures) j["measures"].push_back({{"name", m.name}, {"path", m.path}, {"label", m.label}});
  j["comparisons"] = nlohmann::json::array();
  for (const auto& c : s.comparisons) j["comparisons"].push_back({{"name", c.name}, {"a", c.a}, {"b", c.b}});
  j["tables"] = nlohmann::json::array();
  for (const auto& t : s.tables)
    j["tables"].push_back({{"name", t.name}, {"title", t.title}, {"layout", t.layout}, {"measures", t.measures}});
  j["plot"] = {{"x", s.plot_x}, {"series", s.plot_series}};
  j["paper"] = s.paper;
  for (const auto& c : st.cases)
    j["cases"].push_back({{"index", c.index}, {"id", c.id}, {"label", c.label}, {"subject", c.subject_id},
                          {"repetition", c.repetition + 1}, {"position", c.position + 1}, {"condition", c.condition},
                          {"x", c.x_values["x"]}, {"series", c.x_values["series"]}});
  return j;
}

namespace {

volatile std::sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }

struct Running {
  pid_t pid;
  const Case* c;
  Clock::time_point start;
};

std::string tail(const std::string& path, size_t max_chars) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  std::string s = ss.str();
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s.size() > max_chars ? "..." + s.substr(s.size() - max_chars) : s;
}

pid_t spawnCase(const RunOptions& o, const std::string& yaml, const std::string& tmp) {
  fs::create_directories(tmp);
  const std::string log = tmp + "/study_case.log";
  const pid_t pid = comm::forkDying();
  if (pid == 0) {
    comm::redirectOutput(log);
    if (o.run_in_process) {
      ::prctl(PR_SET_NAME, "vhmmt-case");  // what ps and top show for it
      // the study's signal handlers are not the case's (exec would have reset them)
      std::signal(SIGINT, SIG_DFL);
      std::signal(SIGTERM, SIG_DFL);
      int rc = 1;
      try {
        rc = o.run_in_process(yaml, tmp);
      } catch (const std::exception& e) {
        std::cerr << "vhmmt: error: " << e.what() << "\n";
      }
      std::cout.flush();
      std::cerr.flush();
      std::fflush(nullptr);
      ::_exit(rc);
    }
    comm::execOrDie({o.vhmmt_exe, "run", yaml, "--out", tmp, "--quiet"});
  }
  return pid;
}

void writeResult(const RunOptions& o, const Case& c, const nlohmann::json& r) {
  writeAtomic((fs::path(o.out_dir) / "results" / (c.id + ".json")).string(), r.dump(1) + "\n");
}

/// ID.tmp becomes runs/ID (or goes); "" or the folder error, which fails the case, not the study.
std::string keepRun(const RunOptions& o, const fs::path& tmp, const fs::path& final_dir) {
  std::error_code ec;
  fs::remove_all(final_dir, ec);
  if (!o.keep_runs) fs::remove_all(tmp, ec);
  else fs::rename(tmp, final_dir, ec);
  return ec ? "cannot move " + tmp.string() + " to " + final_dir.string() + ": " + ec.message() : "";
}

/// Turns a finished case process into DIR/runs/ID and the atomic DIR/results/ID.json.
bool recordCase(const RunOptions& o, const Case& c, int status, double wall_s) {
  const fs::path dir(o.out_dir), tmp = dir / "runs" / (c.id + ".tmp"), final_dir = dir / "runs" / c.id;
  nlohmann::json r{{"id", c.id}, {"label", c.label}, {"wall_s", wall_s}};
  nlohmann::json summary;
  std::ifstream sf(tmp / "summary.json");
  if (sf) summary = nlohmann::json::parse(sf, nullptr, false);
  const bool exited = WIFEXITED(status);
  const int code = exited ? WEXITSTATUS(status) : -1;
  r["exit_code"] = code;
  std::string why = exited ? "exit code " + std::to_string(code) : "killed by signal " + std::to_string(WTERMSIG(status));
  if (exited && code == 0) why = "no readable summary.json";
  if (exited && code == 0 && summary.is_object()) why = "";
  if (!why.empty()) why += ": " + tail((tmp / "study_case.log").string(), 1500);
  const std::string moved = keepRun(o, tmp, final_dir);
  if (why.empty()) why = moved;
  r["status"] = why.empty() ? "ok" : "failed";
  r["error"] = why;
  r["summary"] = summary.is_object() ? summary : nlohmann::json(nullptr);
  writeResult(o, c, r);
  return why.empty();
}

/// A case whose process could not be started (its folder, fork) is recorded as failed.
void recordStartFailure(const RunOptions& o, const Case& c, const std::string& why) {
  writeResult(o, c, {{"id", c.id}, {"label", c.label}, {"wall_s", 0.0}, {"exit_code", -1}, {"status", "failed"},
                     {"error", "cannot start the case: " + why}, {"summary", nullptr}});
}

std::string mmss(double s) {
  if (!std::isfinite(s) || s < 0) return "--:--";
  char buf[32];
  const long t = std::lround(s);
  std::snprintf(buf, sizeof(buf), "%ld:%02ld", t / 60, t % 60);
  return buf;
}

void progress(const RunStats& r, size_t todo, size_t running, Clock::time_point t0, bool tty, bool final) {
  const size_t done = static_cast<size_t>(r.ran);
  const double el = std::chrono::duration<double>(Clock::now() - t0).count();
  const double eta = done ? el / done * static_cast<double>(todo - done) : NAN;
  const int width = 30, fill = todo ? static_cast<int>(width * done / todo) : width;
  std::ostringstream os;
  os << "[" << std::string(fill, '#') << std::string(width - fill, '.') << "] " << done + r.skipped << "/" << r.total
     << " done (" << r.skipped << " resumed), " << r.failed << " failed, " << running << " running, elapsed " << mmss(el)
     << ", ETA " << mmss(eta);
  std::cerr << (tty ? "\r" : "") << os.str() << (tty && !final ? "" : "\n") << std::flush;
}

double cpuSeconds() {
  rusage u{};
  ::getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

std::string selfExe() {
  std::error_code ec;
  const auto p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("vhmmt") : p.string();
}

}  // namespace

namespace {

/// The status recorded in results/ID.json ("" for none). An unreadable file is moved aside
/// (ID.json.corrupt, .corrupt.2, ...: nothing is lost) with a warning, and its case runs again.
std::string recordedStatus(const fs::path& res, const Case& c) {
  std::error_code ec;
  if (!fs::exists(res, ec)) return "";
  const auto j = readResult(res.string());
  if (!j.is_null()) return j["status"];
  fs::path aside = res.string() + ".corrupt";
  for (int k = 2; fs::exists(aside, ec); ++k) aside = res.string() + ".corrupt." + std::to_string(k);
  fs::rename(res, aside);
  std::cerr << "vhmmt: warning: " << res.string() << " (case " << c.label << ") is unreadable: moved to "
            << aside.filename().string() << "; the case runs again\n";
  return "";
}

/// Case files of this shard (identical content from every shard; written atomically).
std::vector<const Case*> prepare(const Study& st, const RunOptions& o, RunStats& r) {
  const fs::path dir(o.out_dir);
  for (const char* sub : {"cases", "results", "runs"}) fs::create_directories(dir / sub);
  std::vector<const Case*> todo;
  for (const auto& c : st.cases) {
    if (c.index % o.shards != o.shard - 1) continue;
    ++r.total;
    const fs::path yaml = dir / "cases" / (c.id + ".yaml");
    if (!fs::exists(yaml)) writeAtomic(yaml.string(), c.yaml);
    std::error_code ec;
    fs::remove_all(dir / "runs" / (c.id + ".tmp"), ec);  // a case in flight when a study was killed
    const std::string status = recordedStatus(dir / "results" / (c.id + ".json"), c);
    const bool finished = status == "ok" || (status == "failed" && !o.retry_failed);
    if (finished) ++r.skipped;
    else todo.push_back(&c);
  }
  return todo;
}

/// An open lock file, closed when it goes out of scope unless released.
struct LockFd {
  int fd;
  explicit LockFd(const std::string& path) : fd(::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644)) {}
  explicit LockFd(int f) : fd(f) {}
  LockFd(const LockFd&) = delete;
  LockFd& operator=(const LockFd&) = delete;
  ~LockFd() { if (fd >= 0) ::close(fd); }
  int release() { return std::exchange(fd, -1); }
  std::string owner() const {  // the PID its holder wrote
    char buf[32] = {};
    return fd >= 0 && ::pread(fd, buf, sizeof(buf) - 1, 0) > 0 ? std::string(buf, std::strcspn(buf, "\n")) : "?";
  }
};

std::string busyText(const RunOptions& o, int i, int n, const std::string& pid) {
  const std::string theirs = std::to_string(i) + "/" + std::to_string(n), ours = std::to_string(o.shard) + "/" + std::to_string(o.shards);
  return o.out_dir + ": process " + pid + " is running shard " + theirs + " in this folder" +
         (theirs == ours ? "" : ", whose cases overlap shard " + ours) + ": wait for it to end, or give another --out";
}

/// Some case index < n_cases is in both shard i/n and this one.
bool overlaps(const RunOptions& o, int i, int n, size_t n_cases) {
  for (size_t k = 0; k < n_cases; ++k)
    if (static_cast<int>(k % o.shards) == o.shard - 1 && static_cast<int>(k % n) == i - 1) return true;
  return false;
}

/// Refuses while another live scheduler (its .lock-shard-I-of-N held) runs cases of this shard.
void refuseOverlap(const RunOptions& o, size_t n_cases) {
  for (const auto& e : fs::directory_iterator(o.out_dir)) {
    int i = 0, n = 0;
    char extra = 0;
    if (std::sscanf(e.path().filename().c_str(), ".lock-shard-%d-of-%d%c", &i, &n, &extra) != 2 || n < 1) continue;
    if ((i == o.shard && n == o.shards) || !overlaps(o, i, n, n_cases)) continue;
    LockFd other(e.path().string());
    if (other.fd >= 0 && ::flock(other.fd, LOCK_SH | LOCK_NB) != 0) throw ConfigError(busyText(o, i, n, other.owner()));
  }
}

/// One lock per shard, taken under the folder lock DIR/.lock: two processes never run the same
/// case in one folder (the same shard, or overlapping shardings such as 1/1 and 1/2).
int lockShard(const RunOptions& o, size_t n_cases) {
  LockFd mine(o.out_dir + "/.lock-shard-" + std::to_string(o.shard) + "-of-" + std::to_string(o.shards));
  if (mine.fd < 0) throw std::runtime_error(o.out_dir + ": cannot create a lock file");
  if (::flock(mine.fd, LOCK_EX | LOCK_NB) != 0) throw ConfigError(busyText(o, o.shard, o.shards, mine.owner()));
  refuseOverlap(o, n_cases);
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(mine.fd, 0) != 0 || ::pwrite(mine.fd, pid.data(), pid.size(), 0) < 0) { /* the PID is informative */ }
  return mine.release();
}

/// DIR/study.json, when present, must be this study's or sweep's (same kind and name: a resume,
/// or the same study with cases added); else nothing may be written into DIR.
void checkOwner(const Study& st, const std::string& dir) {
  std::error_code ec;
  if (!fs::exists(fs::path(dir) / "study.json", ec)) return;
  const auto m = readManifest(dir);
  if (m["kind"] == st.spec.kind && m["name"] == st.spec.name) return;
  throw ConfigError(dir + ": belongs to " + m["kind"].get<std::string>() + " '" + m["name"].get<std::string>() +
                    "' (its study.json), not to " + st.spec.kind + " '" + st.spec.name +
                    "': give another --out (nothing was written)");
}

/// Checks DIR, takes its locks, validates and writes the manifest; returns the shard lock.
int claimFolder(const Study& st, const RunOptions& o) {
  vhmmt::comm::checkOutFolder(o.out_dir);
  checkOwner(st, o.out_dir);  // before anything is created in another study's folder
  fs::create_directories(o.out_dir);
  LockFd folder(o.out_dir + "/.lock");  // held while checking and writing the manifest
  if (folder.fd < 0 || ::flock(folder.fd, LOCK_EX) != 0) throw std::runtime_error(o.out_dir + ": cannot lock the folder");
  checkOwner(st, o.out_dir);  // again: another study may have started meanwhile
  LockFd shard(lockShard(o, st.cases.size()));
  if (o.validate) o.validate(st, o.out_dir);
  writeAtomic(o.out_dir + "/study.json", manifest(st).dump(1) + "\n");
  return shard.release();
}

void stopAll(std::deque<Running>& running, const RunOptions& o) {
  for (auto& k : running) ::kill(k.pid, SIGTERM);
  for (auto& k : running) {
    int st = 0;
    ::waitpid(k.pid, &st, 0);
    std::error_code ec;
    fs::remove_all(fs::path(o.out_dir) / "runs" / (k.c->id + ".tmp"), ec);
  }
  running.clear();
}

/// The scheduler's state between polls: the cases running, the next case to start.
struct Scheduler {
  std::deque<Running> running;
  size_t next = 0;                              // index into the cases to do
  Clock::time_point busy_since = Clock::now();  // when running last became non-empty
};

/// Records the running cases that have exited into r; true if any had.
bool reapFinished(const RunOptions& o, Scheduler& s, RunStats& r) {
  bool changed = false;
  for (auto it = s.running.begin(); it != s.running.end();) {
    int status = 0;
    if (::waitpid(it->pid, &status, WNOHANG) != it->pid) {
      ++it;
      continue;
    }
    const double w = std::chrono::duration<double>(Clock::now() - it->start).count();
    r.cases_wall_s += w;
    ++r.ran;
    if (!recordCase(o, *it->c, status, w)) ++r.failed;
    it = s.running.erase(it);
    if (s.running.empty()) r.busy_wall_s += std::chrono::duration<double>(Clock::now() - s.busy_since).count();
    changed = true;
  }
  return changed;
}

/// Starts cases until o.jobs run or none are left; true if one failed to start (recorded in r).
bool startCases(const RunOptions& o, const std::vector<const Case*>& todo, Scheduler& s, RunStats& r) {
  bool changed = false;
  while (s.running.size() < static_cast<size_t>(o.jobs) && s.next < todo.size()) {
    const Case* c = todo[s.next++];
    const std::string tmp = o.out_dir + "/runs/" + c->id + ".tmp";
    try {
      const pid_t pid = spawnCase(o, o.out_dir + "/cases/" + c->id + ".yaml", tmp);
      if (s.running.empty()) s.busy_since = Clock::now();
      s.running.push_back({pid, c, Clock::now()});
    } catch (const std::exception& e) {  // this case's folder (or fork): the case fails, the study goes on
      recordStartFailure(o, *c, e.what());
      ++r.ran, ++r.failed, changed = true;
    }
  }
  return changed;
}

}  // namespace

RunStats runStudy(const Study& st, const RunOptions& opt) {
  RunOptions o = opt;
  if (!o.vhmmt_exe.empty()) o.run_in_process = nullptr;  // another program: exec it
  if (o.vhmmt_exe.empty()) o.vhmmt_exe = selfExe();
  if (o.shards < 1 || o.shard < 1 || o.shard > o.shards) throw std::runtime_error("shard must be i/N with 1 <= i <= N");
  RunStats r;
  const auto t0 = Clock::now();
  const int lock_fd = claimFolder(st, o);
  auto todo = prepare(st, o, r);
  r.setup_s = std::chrono::duration<double>(Clock::now() - t0).count();
  const bool tty = ::isatty(2);
  const auto old_int = std::signal(SIGINT, onSignal), old_term = std::signal(SIGTERM, onSignal);
  g_stop = 0;
  const double cpu0 = cpuSeconds();
  Scheduler s;
  auto last_print = Clock::now();
  if (!o.quiet) progress(r, todo.size(), 0, t0, tty, false);
  while ((s.next < todo.size() || !s.running.empty()) && !g_stop) {
    bool changed = reapFinished(o, s, r);
    if (startCases(o, todo, s, r)) changed = true;
    const bool tick = Clock::now() - last_print > std::chrono::seconds(tty ? 1 : 30);
    if (!o.quiet && (changed || tick)) {
      progress(r, todo.size(), s.running.size(), t0, tty, false);
      last_print = Clock::now();
    }
    if (!changed) std::this_thread::sleep_for(std::chrono::milliseconds(50));  // cases take seconds
  }
  if (g_stop) {
    if (!s.running.empty()) r.busy_wall_s += std::chrono::duration<double>(Clock::now() - s.busy_since).count();
    stopAll(s.running, o);
    r.interrupted = true;
  }
  std::signal(SIGINT, old_int);
  std::signal(SIGTERM, old_term);
  r.sched_cpu_s = cpuSeconds() - cpu0;
  if (!o.quiet && tty) std::cerr << "\n";
  ::close(lock_fd);
  r.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  return r;
}


int runChild(const std::vector<std::string>& argv) {
  pid_t pid = -1;
  try {
    pid = comm::forkDying();
  } catch (const std::exception&) {
    return -1;
  }
  if (pid == 0) comm::execOrDie(argv);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace vhmmt::study

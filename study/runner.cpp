#include "study/runner.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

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

double jsonPathNumber(const nlohmann::json& j, const std::string& path) {
  const nlohmann::json* n = &j;
  std::stringstream ss(path);
  std::string part;
  while (std::getline(ss, part, '.')) {
    if (!n->is_object() || !n->contains(part)) return std::nan("");
    n = &(*n)[part];
  }
  if (n->is_boolean()) return n->get<bool>() ? 1.0 : 0.0;
  return n->is_number() ? n->get<double>() : std::nan("");
}

nlohmann::json manifest(const Study& st) {
  const StudySpec& s = st.spec;
  nlohmann::json j;
  j["format"] = "vhmmt-study-1";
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
  const pid_t parent = ::getpid();
  std::cout.flush();  // nothing buffered here may be written again by the child
  std::cerr.flush();
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);  // a killed study takes its cases with it
    if (::getppid() != parent) ::_exit(127);
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      ::close(fd);
    }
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
    ::execl(o.vhmmt_exe.c_str(), o.vhmmt_exe.c_str(), "run", yaml.c_str(), "--out", tmp.c_str(), "--quiet",
            static_cast<char*>(nullptr));
    std::perror("exec");
    ::_exit(127);
  }
  return pid;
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
  const bool ok = exited && code == 0 && summary.is_object();
  r["status"] = ok ? "ok" : "failed";
  if (!ok) {
    std::string why = exited ? "exit code " + std::to_string(code) : "killed by signal " + std::to_string(WTERMSIG(status));
    if (exited && code == 0) why = "no readable summary.json";
    r["error"] = why + ": " + tail((tmp / "study_case.log").string(), 1500);
  } else {
    r["error"] = "";
  }
  r["summary"] = summary.is_object() ? summary : nlohmann::json(nullptr);
  std::error_code ec;
  fs::remove_all(final_dir, ec);
  if (o.keep_runs) fs::rename(tmp, final_dir);
  else fs::remove_all(tmp, ec);
  writeAtomic((dir / "results" / (c.id + ".json")).string(), r.dump(1) + "\n");
  return ok;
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

/// Manifest and case files (identical content from every shard; written atomically).
std::vector<const Case*> prepare(const Study& st, const RunOptions& o, RunStats& r) {
  const fs::path dir(o.out_dir);
  for (const char* sub : {"cases", "results", "runs"}) fs::create_directories(dir / sub);
  writeAtomic((dir / "study.json").string(), manifest(st).dump(1) + "\n");
  std::vector<const Case*> todo;
  for (const auto& c : st.cases) {
    if (c.index % o.shards != o.shard - 1) continue;
    ++r.total;
    const fs::path yaml = dir / "cases" / (c.id + ".yaml");
    if (!fs::exists(yaml)) writeAtomic(yaml.string(), c.yaml);
    std::error_code ec;
    fs::remove_all(dir / "runs" / (c.id + ".tmp"), ec);  // a case in flight when a study was killed
    const fs::path res = dir / "results" / (c.id + ".json");
    bool finished = fs::exists(res);
    if (finished && o.retry_failed) {
      std::ifstream f(res);
      const auto j = nlohmann::json::parse(f, nullptr, false);
      finished = j.is_object() && j.value("status", "") == "ok";
    }
    if (finished) ++r.skipped;
    else todo.push_back(&c);
  }
  return todo;
}

/// One lock per shard: two processes never run the same shard in the same folder.
int lockShard(const RunOptions& o) {
  const std::string p = o.out_dir + "/.lock-shard-" + std::to_string(o.shard) + "-of-" + std::to_string(o.shards);
  const int fd = ::open(p.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);  // not inherited by cases
  if (fd < 0 || ::flock(fd, LOCK_EX | LOCK_NB) != 0)
    throw std::runtime_error(o.out_dir + ": shard " + std::to_string(o.shard) + "/" + std::to_string(o.shards) +
                             " is being run by another process");
  return fd;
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

}  // namespace

RunStats runStudy(const Study& st, const RunOptions& opt) {
  RunOptions o = opt;
  if (!o.vhmmt_exe.empty()) o.run_in_process = nullptr;  // another program: exec it
  if (o.vhmmt_exe.empty()) o.vhmmt_exe = selfExe();
  if (o.shards < 1 || o.shard < 1 || o.shard > o.shards) throw std::runtime_error("shard must be i/N with 1 <= i <= N");
  RunStats r;
  const auto t0 = Clock::now();
  fs::create_directories(o.out_dir);
  const int lock_fd = lockShard(o);
  auto todo = prepare(st, o, r);
  r.setup_s = std::chrono::duration<double>(Clock::now() - t0).count();
  const bool tty = ::isatty(2);
  const auto old_int = std::signal(SIGINT, onSignal), old_term = std::signal(SIGTERM, onSignal);
  g_stop = 0;
  const double cpu0 = cpuSeconds();
  std::deque<Running> running;
  size_t next = 0;
  auto last_print = Clock::now();
  auto busy_since = Clock::now();
  if (!o.quiet) progress(r, todo.size(), 0, t0, tty, false);
  while ((next < todo.size() || !running.empty()) && !g_stop) {
    bool changed = false;
    for (auto it = running.begin(); it != running.end();) {
      int status = 0;
      if (::waitpid(it->pid, &status, WNOHANG) != it->pid) {
        ++it;
        continue;
      }
      const double w = std::chrono::duration<double>(Clock::now() - it->start).count();
      r.cases_wall_s += w;
      ++r.ran;
      if (!recordCase(o, *it->c, status, w)) ++r.failed;
      it = running.erase(it);
      if (running.empty()) r.busy_wall_s += std::chrono::duration<double>(Clock::now() - busy_since).count();
      changed = true;
    }
    while (running.size() < static_cast<size_t>(o.jobs) && next < todo.size()) {
      const Case* c = todo[next++];
      if (running.empty()) busy_since = Clock::now();
      const std::string tmp = o.out_dir + "/runs/" + c->id + ".tmp";
      running.push_back({spawnCase(o, o.out_dir + "/cases/" + c->id + ".yaml", tmp), c, Clock::now()});
    }
    const bool tick = Clock::now() - last_print > std::chrono::seconds(tty ? 1 : 30);
    if (!o.quiet && (changed || tick)) {
      progress(r, todo.size(), running.size(), t0, tty, false);
      last_print = Clock::now();
    }
    if (!changed) std::this_thread::sleep_for(std::chrono::milliseconds(50));  // cases take seconds
  }
  if (g_stop) {
    if (!running.empty()) r.busy_wall_s += std::chrono::duration<double>(Clock::now() - busy_since).count();
    stopAll(running, o);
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

}  // namespace vhmmt::study

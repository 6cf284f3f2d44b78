#include "comm/lcm_log.hpp"

#include <cstdio>

#include <cstdio>
#include <filesystem>
#include <stdexcept>

namespace vhmmt::comm {

LogWriter::LogWriter(const std::string& path) : path_(path), part_(path + ".part") {
  const auto dir = std::filesystem::path(path).parent_path();
  if (!dir.empty()) std::filesystem::create_directories(dir);
  log_ = std::make_unique<lcm::LogFile>(part_, "w");
  if (!log_->good()) throw std::runtime_error("LCM log: cannot create '" + part_ + "'");
}

LogWriter::~LogWriter() {
  try {
    close();
  } catch (...) {
  }
}

void LogWriter::write(utime_t utime, const std::string& channel, const void* data, size_t size) {
  if (!log_) throw std::runtime_error("LCM log: write after close: " + path_);
  lcm::LogEvent ev;
  ev.eventnum = static_cast<int64_t>(events_);
  ev.timestamp = utime;
  ev.channel = channel;
  ev.datalen = static_cast<int32_t>(size);
  ev.data = const_cast<void*>(data);
  if (log_->writeEvent(&ev) != 0) throw std::runtime_error("LCM log: write failed: " + part_);
  ++events_;
  bytes_ += size;
}

void LogWriter::flush() {
  if (log_) std::fflush(log_->getFilePtr());
}

void LogWriter::close() {
  if (!log_) return;
  log_.reset();  // closes the file
  std::error_code ec;
  std::filesystem::rename(part_, path_, ec);
  if (ec) throw std::runtime_error("LCM log: cannot rename '" + part_ + "' to '" + path_ + "': " + ec.message());
}

LogRecorder::LogRecorder(const std::string& path, const std::string& channel_regex, const Clock* clock)
    : writer_(path), regex_(channel_regex), clock_(clock) {}

LogRecorder::~LogRecorder() {
  try {
    close();
  } catch (...) {
  }
}

void LogRecorder::attach(Transport& t, const std::string& prefix) {
  auto id = t.subscribeRaw(
      regex_,
      [this, prefix](const std::string& ch, const uint8_t* d, size_t n, utime_t recv) {
        writer_.write(clock_ ? clock_->now() : recv, prefix.empty() ? ch : prefix + ch, d, n);
      },
      100000);
  subs_.emplace_back(&t, id);
}

void LogRecorder::close() {
  for (auto& [t, id] : subs_) t->unsubscribe(id);
  subs_.clear();
  writer_.close();
}

LogReader::LogReader(const std::string& path) {
  if (!std::filesystem::exists(path)) throw std::runtime_error("LCM log: no such file: " + path);
  log_ = std::make_unique<lcm::LogFile>(path, "r");
  if (!log_->good()) throw std::runtime_error("LCM log: cannot open '" + path + "'");
  std::error_code ec;
  file_bytes_ = std::filesystem::file_size(path, ec);
  if (ec) throw std::runtime_error("LCM log: '" + path + "' is not a regular file");
}

LogReader::~LogReader() = default;

bool LogReader::next(LogRecord& out) {
  const lcm::LogEvent* ev = log_->readNextEvent();
  if (!ev) return false;
  ++events_;
  // the reader stands at the end of this event
  const long pos = std::ftell(log_->getFilePtr());
  if (pos >= 0) good_bytes_ = uint64_t(pos);
  out.eventnum = ev->eventnum;
  out.utime = ev->timestamp;
  out.channel = ev->channel;
  const auto* p = static_cast<const uint8_t*>(ev->data);
  out.data.assign(p, p + ev->datalen);
  return true;
}

std::vector<LogRecord> LogReader::readAll(const std::string& path, const std::string& channel_regex) {
  LogReader r(path);
  const std::regex re(channel_regex);
  std::vector<LogRecord> all;
  LogRecord rec;
  while (r.next(rec))
    if (std::regex_match(rec.channel, re)) all.push_back(rec);
  return all;
}

}  // namespace vhmmt::comm

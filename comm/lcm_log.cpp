#include "comm/lcm_log.hpp"

#include <algorithm>
#include <cstdio>
#include <cstring>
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

namespace {

constexpr uint32_t kLogSync = 0xEDA1DA01u;
constexpr size_t kHeaderBytes = 28;        // sync, event number, time stamp, two lengths
constexpr uint32_t kMaxChannelLen = 1000;  // LCM's own bound on a logged channel name

uint64_t bigEndian(const uint8_t* p, int n) {
  uint64_t v = 0;
  for (int i = 0; i < n; ++i) v = (v << 8) | p[i];
  return v;
}

}  // namespace

LogReader::LogReader(const std::string& path) {
  if (!std::filesystem::exists(path)) throw std::runtime_error("LCM log: no such file: " + path);
  if (!std::filesystem::is_regular_file(path)) throw std::runtime_error("LCM log: '" + path + "' is not a regular file");
  f_ = std::fopen(path.c_str(), "rb");
  if (!f_) throw std::runtime_error("LCM log: cannot open '" + path + "'");
  measure(path);
}

LogReader::LogReader(std::FILE* stream, const std::string& name) : f_(stream) {
  if (!f_) throw std::runtime_error("LCM log: no stream for '" + name + "'");
  measure(name);
}

void LogReader::measure(const std::string& name) {
  const bool ok = std::fseek(f_, 0, SEEK_END) == 0;
  const long end = ok ? std::ftell(f_) : -1;
  if (end < 0) throw std::runtime_error("LCM log: cannot seek in '" + name + "'");
  file_bytes_ = uint64_t(end);
}

LogReader::~LogReader() {
  if (f_) std::fclose(f_);
}

bool LogReader::readRaw(uint64_t pos, void* dst, size_t n) {
  return std::fseek(f_, long(pos), SEEK_SET) == 0 && std::fread(dst, 1, n, f_) == n;
}

// through one window of the file: a header, its channel, the peek at the next sync word and
// most payloads come from one read (a seek per event each was 4 lseek calls per event)
bool LogReader::readAt(uint64_t pos, void* dst, size_t n) {
  if (pos + n > file_bytes_) return false;
  if (pos < win_pos_ || pos + n > win_pos_ + win_.size()) {
    if (n >= kWindowBytes) return readRaw(pos, dst, n);
    win_.resize(size_t(std::min<uint64_t>(kWindowBytes, file_bytes_ - pos)));
    win_pos_ = pos;
    if (!readRaw(pos, win_.data(), win_.size())) {
      win_.clear();
      return false;
    }
  }
  std::memcpy(dst, win_.data() + (pos - win_pos_), n);
  return true;
}

bool LogReader::headerAt(uint64_t pos, Header& h, std::string& channel) {
  uint8_t b[kHeaderBytes];
  if (!readAt(pos, b, sizeof b) || bigEndian(b, 4) != kLogSync) return false;
  h.eventnum = int64_t(bigEndian(b + 4, 8));
  h.utime = int64_t(bigEndian(b + 12, 8));
  h.channel_len = uint32_t(bigEndian(b + 20, 4));
  h.data_len = uint32_t(bigEndian(b + 24, 4));
  if (h.channel_len == 0 || h.channel_len >= kMaxChannelLen) return false;
  if (pos + kHeaderBytes + h.channel_len + h.data_len > file_bytes_) return false;  // also a cut last event
  channel.resize(h.channel_len);
  if (!readAt(pos + kHeaderBytes, channel.data(), h.channel_len)) return false;
  for (char c : channel)
    if (c < 0x20 || c > 0x7e) return false;
  return true;
}

uint64_t LogReader::resync(uint64_t pos, uint64_t end) {
  Header h;
  std::string ch;
  if (pos + 1 + kHeaderBytes > end) return file_bytes_;
  std::vector<uint8_t> buf(size_t(std::min<uint64_t>(1 << 16, end - pos - 1)));
  for (uint64_t at = pos + 1; at + kHeaderBytes <= end;) {
    const size_t n = size_t(std::min<uint64_t>(buf.size(), end - at));
    if (!readAt(at, buf.data(), n)) break;
    for (size_t i = 0; i + 4 <= n; ++i)
      if (bigEndian(&buf[i], 4) == kLogSync && headerAt(at + i, h, ch)) return at + i;
    at += n - 3;  // a sync word may straddle two chunks
  }
  return file_bytes_;
}

bool LogReader::swallows(uint64_t pos, const Header& h) {
  const uint64_t end = pos + kHeaderBytes + h.channel_len + h.data_len;
  uint8_t next[4];
  if (end + 4 > file_bytes_ || (readAt(end, next, 4) && bigEndian(next, 4) == kLogSync)) return false;
  // no sync word where the next event should start: a damaged length, if a valid header lies
  // inside what this one claims (an intact event before a damaged one is kept)
  return resync(pos, end) < file_bytes_;
}

bool LogReader::next(LogRecord& out) {
  Header h;
  std::string channel;
  const uint64_t start = pos_;
  while (pos_ + kHeaderBytes <= file_bytes_ && !(headerAt(pos_, h, channel) && !swallows(pos_, h)))
    pos_ = resync(pos_, file_bytes_);
  if (pos_ + kHeaderBytes > file_bytes_) {  // nothing valid follows: the end, or a cut or damaged tail
    pos_ = file_bytes_;
    return false;
  }
  if (pos_ > start) {
    ++corrupt_regions_;
    corrupt_bytes_ += pos_ - start;
  }
  out.eventnum = h.eventnum;
  out.utime = h.utime;
  out.channel = std::move(channel);
  out.data.resize(h.data_len);
  if (h.data_len > 0 && !readAt(pos_ + kHeaderBytes + h.channel_len, out.data.data(), h.data_len)) return false;
  pos_ += kHeaderBytes + h.channel_len + h.data_len;
  good_bytes_ = pos_;
  ++events_;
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

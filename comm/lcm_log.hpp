// LCM event logs (the lcm-logger file format, readable by lcm-logplayer, lcm-spy, lcm-logplayer-gui
// and the LCM Python/Java log readers): a writer, a recorder that subscribes to transports, and
// a reader for analysis.
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>
#include <regex>
#include <string>
#include <vector>

#include "comm/time.hpp"
#include "comm/transport.hpp"

namespace vhmmt::comm {

struct LogRecord {
  int64_t eventnum = 0;
  utime_t utime = 0;
  std::string channel;
  std::vector<uint8_t> data;
  /// Strict decode into an lcm-gen type.
  template <class T>
  bool decode(T& out) const {
    return decodeStrict(data.data(), data.size(), out);
  }
};

/// Writes an event log. The file appears under its final name only after close() (written as
/// PATH.part, then renamed), so an interrupted run never leaves a log that looks complete.
class LogWriter {
 public:
  /// @throws std::runtime_error if the file cannot be created.
  explicit LogWriter(const std::string& path);
  ~LogWriter();  ///< closes (and renames) if still open
  LogWriter(const LogWriter&) = delete;
  LogWriter& operator=(const LogWriter&) = delete;

  void write(utime_t utime, const std::string& channel, const void* data, size_t size);
  void flush();
  /// Closes and renames into place. Idempotent.
  void close();
  uint64_t events() const { return events_; }
  uint64_t bytes() const { return bytes_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_, part_;
  std::unique_ptr<lcm::LogFile> log_;
  uint64_t events_ = 0, bytes_ = 0;
};

/// Records every message on the attached transports whose channel matches `channel_regex`.
/// Time stamps come from `clock` if given (simulated time in lockstep: deterministic logs), else
/// LCM's receive time (wall clock).
class LogRecorder {
 public:
  LogRecorder(const std::string& path, const std::string& channel_regex = ".*", const Clock* clock = nullptr);
  ~LogRecorder();
  /// Subscribes to `t` (must outlive the recorder or be detached by close()). `prefix` is put in
  /// front of channel names (e.g. "F/" to tell the follower side's copy apart).
  void attach(Transport& t, const std::string& prefix = "");
  void close();
  LogWriter& writer() { return writer_; }
  uint64_t events() const { return writer_.events(); }

 private:
  LogWriter writer_;
  std::string regex_;
  const Clock* clock_;
  std::vector<std::pair<Transport*, Transport::SubId>> subs_;
};

/// Reads the lcm-logger format itself (each event: sync word 0xEDA1DA01, event number, time
/// stamp, channel and data lengths, big-endian, then the channel name and the data). A header
/// that fails its checks (sync word, a channel name of 1-999 printable characters, data within
/// the file, and no valid header inside its data unless the next one follows it) starts a
/// corrupt region: the reader skips to the next byte where a valid header begins and goes on,
/// counting the regions and their bytes, so one damaged byte does not lose the rest of a run
/// (LCM's own reader stops there).
class LogReader {
 public:
  /// @throws std::runtime_error if the file cannot be opened.
  explicit LogReader(const std::string& path);
  /// Reads an open stream from its start (e.g. fmemopen'd bytes); takes ownership, closes it.
  /// @throws std::runtime_error naming `name` if it is null or cannot seek.
  LogReader(std::FILE* stream, const std::string& name);
  ~LogReader();
  LogReader(const LogReader&) = delete;
  LogReader& operator=(const LogReader&) = delete;
  /// Next event, false at the end (after the last complete event).
  bool next(LogRecord& out);
  /// Every event whose channel matches `channel_regex`.
  static std::vector<LogRecord> readAll(const std::string& path, const std::string& channel_regex = ".*");

  /// After next() returned false: true if bytes follow the last complete event (an interrupted
  /// writer left a partial event, e.g. in run.lcm.part).
  bool truncated() const { return file_bytes_ > good_bytes_; }
  /// Bytes up to the end of the last complete event, and the file size (bytes).
  uint64_t goodBytes() const { return good_bytes_; }
  uint64_t fileBytes() const { return file_bytes_; }
  /// Events read so far.
  uint64_t events() const { return events_; }
  /// Corrupt regions skipped so far (between two valid events), and their bytes.
  uint64_t corruptRegions() const { return corrupt_regions_; }
  uint64_t corruptBytes() const { return corrupt_bytes_; }

 private:
  struct Header {
    int64_t eventnum = 0, utime = 0;
    uint32_t channel_len = 0, data_len = 0;
  };
  /// The header at `pos` and its channel name, if they pass the checks.
  bool headerAt(uint64_t pos, Header& h, std::string& channel);
  /// The first position in (pos, end - header) where a valid header starts; file_bytes_ if none.
  uint64_t resync(uint64_t pos, uint64_t end);
  /// The event at pos claims bytes that hold another valid header (its length is damaged).
  bool swallows(uint64_t pos, const Header& h);
  bool readAt(uint64_t pos, void* dst, size_t n);   // through win_
  bool readRaw(uint64_t pos, void* dst, size_t n);  // from the stream
  static constexpr size_t kWindowBytes = size_t(1) << 18;
  void measure(const std::string& name);  // file_bytes_ from the stream's end

  std::FILE* f_ = nullptr;
  std::vector<uint8_t> win_;  // file bytes [win_pos_, win_pos_ + size)
  uint64_t win_pos_ = 0;
  uint64_t pos_ = 0, good_bytes_ = 0, file_bytes_ = 0, events_ = 0;
  uint64_t corrupt_regions_ = 0, corrupt_bytes_ = 0;
};

}  // namespace vhmmt::comm

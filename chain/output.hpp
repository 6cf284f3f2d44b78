// Atomic result files: everything a run writes goes to NAME.tmp first and is renamed into place
// once complete, so a reader never sees a half-written file and an interrupted run loses nothing
// that was already complete.
#pragma once

#include <fstream>
#include <string>

namespace vhmmt::chain {

/// Writes `content` to `path` atomically. @throws std::runtime_error naming the path.
void writeFileAtomic(const std::string& path, const std::string& content);

/// A stream to `path` that appears under its name only on commit().
class AtomicFile {
 public:
  /// The temporary is PATH.tmp + `tmp_suffix` (a suffix of its own for writers that may race).
  explicit AtomicFile(const std::string& path, const std::string& tmp_suffix = "");
  ~AtomicFile();  ///< not committed: the temporary is removed
  std::ofstream& stream() { return out_; }
  void commit();
  const std::string& path() const { return path_; }

 private:
  std::string path_, tmp_;
  std::ofstream out_;
  bool committed_ = false;
};

}  // namespace vhmmt::chain

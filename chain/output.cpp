#include "chain/output.hpp"

#include <cstdio>
#include <filesystem>
#include <stdexcept>

namespace vhmmt::chain {

void writeFileAtomic(const std::string& path, const std::string& content) {
  AtomicFile f(path);
  f.stream() << content;
  f.commit();
}

AtomicFile::AtomicFile(const std::string& path, const std::string& tmp_suffix)
    : path_(path), tmp_(path + ".tmp" + tmp_suffix) {
  out_.open(tmp_, std::ios::binary | std::ios::trunc);
  if (!out_) throw std::runtime_error("cannot write '" + tmp_ + "'");
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    out_.close();
    std::remove(tmp_.c_str());
  }
}

void AtomicFile::commit() {
  out_.flush();
  if (!out_) throw std::runtime_error("error while writing '" + tmp_ + "'");
  out_.close();
  std::error_code ec;
  std::filesystem::rename(tmp_, path_, ec);
  if (ec) throw std::runtime_error("cannot rename '" + tmp_ + "' to '" + path_ + "': " + ec.message());
  committed_ = true;
}

}  // namespace vhmmt::chain

// Internal: a little binary writer/reader for cached phase results (same machine, same build;
// the cache file around them carries a header and a checksum, see PhaseCache).
#pragma once

#include <Eigen/Geometry>
#include <cstring>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace vhmmt::chain {

/// Appends values as raw bytes.
struct Bytes {
  std::string b;
  template <class T>
  void put(const T& v) { b.append(reinterpret_cast<const char*>(&v), sizeof(T)); }
  void putIso(const Eigen::Isometry3d& T) { for (int i = 0; i < 16; ++i) put(T.matrix().data()[i]); }
  template <class T>
  void putArray(const std::vector<T>& v) {
    put(static_cast<uint64_t>(v.size()));
    b.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
};

/// Reads what Bytes wrote, from a view of a validated cache entry. Every read is bounds-checked:
/// a short entry throws std::runtime_error ("phase cache entry is truncated").
struct ByteReader {
  std::string_view b;
  size_t pos = 0;
  void need(size_t n) const {
    if (n > b.size() - pos) throw std::runtime_error("phase cache entry is truncated");
  }
  template <class T>
  T get() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, b.data() + pos, sizeof(T));
    pos += sizeof(T);
    return v;
  }
  Eigen::Isometry3d getIso() {
    Eigen::Isometry3d T;
    for (int i = 0; i < 16; ++i) T.matrix().data()[i] = get<double>();
    return T;
  }
  void getRaw(void* dst, size_t n) {
    need(n);
    std::memcpy(dst, b.data() + pos, n);
    pos += n;
  }
  template <class T>
  std::vector<T> getArray() {
    const auto n = get<uint64_t>();
    if (n > (b.size() - pos) / sizeof(T)) throw std::runtime_error("phase cache entry is truncated");
    std::vector<T> v(n);
    getRaw(v.data(), n * sizeof(T));
    return v;
  }
  bool done() const { return pos == b.size(); }
};

}  // namespace vhmmt::chain

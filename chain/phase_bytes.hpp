// Internal: a little binary writer/reader for cached phase results (same machine, same build).
#pragma once

#include <Eigen/Geometry>
#include <cstring>
#include <stdexcept>
#include <string>

namespace vhmmt::chain {

/// Little binary writer/reader for cached results.
struct Bytes {
  std::string b;
  size_t pos = 0;
  template <class T>
  void put(const T& v) { b.append(reinterpret_cast<const char*>(&v), sizeof(T)); }
  void putIso(const Eigen::Isometry3d& T) { for (int i = 0; i < 16; ++i) put(T.matrix().data()[i]); }
  template <class T>
  T get() {
    if (pos + sizeof(T) > b.size()) throw std::runtime_error("phase cache entry is truncated");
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
};


}  // namespace vhmmt::chain

// Internal: a little binary writer/reader for cached phase results (same machine, same build;
// the cache file around them carries a header and a checksum, see PhaseCache).
#pragma once

#include <sys/mman.h>

#include <Eigen/Geometry>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace vhmmt::chain {

/// Appends values as raw bytes.
struct Bytes {
  std::string b;
  template <class T>
  void put(const T& v) { b.append(reinterpret_cast<const char*>(&v), sizeof(T)); }
  void putIso(const Eigen::Isometry3d& T) { for (int i = 0; i < 16; ++i) put(T.matrix().data()[i]); }
  /// Length, padding to 8 bytes, elements: arrays are aligned in the payload (which PhaseCache
  /// aligns in its file), so that they can be read without an extra pass.
  template <class T>
  void putArray(const std::vector<T>& v) {
    put(static_cast<uint64_t>(v.size()));
    b.append((8 - b.size() % 8) % 8, '\0');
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
    static_assert(alignof(T) <= 8 && std::is_trivially_copyable_v<T>);
    const auto n = get<uint64_t>();
    need((8 - pos % 8) % 8);
    pos += (8 - pos % 8) % 8;
    if (n > (b.size() - pos) / sizeof(T)) throw std::runtime_error("phase cache entry is truncated");
    std::vector<T> v;
    hugePages(v, n);
    if (reinterpret_cast<uintptr_t>(b.data() + pos) % alignof(T) == 0) {
      const T* p = reinterpret_cast<const T*>(b.data() + pos);
      v.assign(p, p + n);  // one copy, no zero fill
      pos += n * sizeof(T);
    } else {
      v.resize(n);
      getRaw(v.data(), n * sizeof(T));
    }
    return v;
  }
  bool done() const { return pos == b.size(); }
  /// Reserves n elements and, for a large array, asks for transparent huge pages and maps them
  /// in at once: a volume's hundreds of MB then cost a few calls, not a page fault per 4 kB.
  template <class T>
  static void hugePages(std::vector<T>& v, size_t n) {
    v.reserve(n);
    constexpr uintptr_t kHuge = uintptr_t(2) << 20;
    const uintptr_t lo = (reinterpret_cast<uintptr_t>(v.data()) + kHuge - 1) & ~(kHuge - 1);
    const uintptr_t hi = (reinterpret_cast<uintptr_t>(v.data() + n)) & ~(kHuge - 1);
    if (hi <= lo) return;
    ::madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);
#ifdef MADV_POPULATE_WRITE
    ::madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_POPULATE_WRITE);  // one call, not a fault per page
#endif
  }
};

}  // namespace vhmmt::chain

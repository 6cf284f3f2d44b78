// libFuzzer target: the LCM event-log reader (comm::LogReader) on arbitrary file bytes (the
// input is the whole file, read through fmemopen). Every event it returns must have a printable
// channel name, events and skipped regions must tile the file up to the end of the last event,
// and a second read must agree.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "comm/lcm_log.hpp"

using namespace vhmmt;

namespace {

struct Pass {
  std::vector<int64_t> eventnums;
  uint64_t good = 0, corrupt_bytes = 0, corrupt_regions = 0;
  bool operator==(const Pass& o) const {
    return eventnums == o.eventnums && good == o.good && corrupt_bytes == o.corrupt_bytes &&
           corrupt_regions == o.corrupt_regions;
  }
};

Pass readOnce(const uint8_t* data, size_t size) {
  // fmemopen needs a non-empty buffer; an empty file is one that has no bytes to map
  static const uint8_t kNone = 0;
  std::FILE* f = fmemopen(const_cast<uint8_t*>(size ? data : &kNone), size ? size : 1, "rb");
  comm::LogReader r(f, "fuzz input");
  comm::LogRecord rec;
  Pass p;
  uint64_t bytes = 0;
  while (r.next(rec)) {
    if (rec.channel.empty() || rec.channel.size() >= 1000) std::abort();
    for (char c : rec.channel)
      if (c < 0x20 || c > 0x7e) std::abort();
    bytes += 28 + rec.channel.size() + rec.data.size();
    p.eventnums.push_back(rec.eventnum);
  }
  p.good = r.goodBytes();
  p.corrupt_bytes = r.corruptBytes();
  p.corrupt_regions = r.corruptRegions();
  if (size > 0 && r.fileBytes() != size) std::abort();
  if (p.good > r.fileBytes() || bytes + p.corrupt_bytes != p.good) std::abort();
  if (r.events() != p.eventnums.size() || (p.corrupt_regions == 0) != (p.corrupt_bytes == 0)) std::abort();
  return p;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (!(readOnce(data, size) == readOnce(data, size))) std::abort();
  return 0;
}

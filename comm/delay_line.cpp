#include "comm/delay_line.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace vhmmt::comm {

namespace {
bool later(const Packet& a, const Packet& b) {  // heap comparator: min on (release, id)
  return a.release != b.release ? a.release > b.release : a.id > b.id;
}
void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("link parameters: " + what);
}
}  // namespace

double Rng::normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  double u1 = uniform();
  while (u1 <= 0.0) u1 = uniform();
  const double u2 = uniform();
  const double r = std::sqrt(-2.0 * std::log(u1));
  spare_ = r * std::sin(2.0 * M_PI * u2);
  has_spare_ = true;
  return r * std::cos(2.0 * M_PI * u2);
}

uint64_t deriveSeed(uint64_t seed, uint64_t stream) {
  uint64_t z = seed + 0x9e3779b97f4a7c15ULL * (stream + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

void LinkParams::validate() const {
  require(delay_us >= 0, "delay must be >= 0 (got " + std::to_string(delay_us) + " us)");
  require(jitter_us >= 0, "jitter must be >= 0 (got " + std::to_string(jitter_us) + " us)");
  require(std::isfinite(loss) && loss >= 0.0 && loss < 1.0, "loss must be in [0, 1) (got " + std::to_string(loss) + ")");
  require(std::isfinite(burst) && burst >= 1.0, "burst (mean loss-burst length) must be >= 1 (got " + std::to_string(burst) + ")");
  require(std::isfinite(bandwidth_bps) && bandwidth_bps >= 0.0, "bandwidth must be >= 0");
  require(std::isfinite(outage_rate_hz) && outage_rate_hz >= 0.0, "outage rate must be >= 0");
  require(std::isfinite(outage_min_s) && std::isfinite(outage_max_s) && outage_min_s >= 0.0 &&
              outage_max_s >= outage_min_s,
          "outages need 0 <= min_s <= max_s (got " + std::to_string(outage_min_s) + ", " +
              std::to_string(outage_max_s) + ")");
  for (const auto& w : outage_windows)
    require(w.second >= w.first, "outage window end before its start");
  require(std::isfinite(spike_rate_hz) && spike_rate_hz >= 0.0, "delay spike rate must be >= 0");
  require(std::isfinite(spike_duration_s) && spike_duration_s >= 0.0, "delay spike duration must be >= 0");
  require(spike_delay_us >= 0, "delay spike delay must be >= 0");
  if (ge_p >= 0.0) {
    require(ge_p <= 1.0, "gilbert_elliott.p must be in [0, 1]");
    require(ge_r > 0.0 && ge_r <= 1.0, "gilbert_elliott.r must be in (0, 1]");
    require(ge_loss_good >= 0.0 && ge_loss_good <= 1.0, "gilbert_elliott.loss_good must be in [0, 1]");
    require(ge_loss_bad >= 0.0 && ge_loss_bad <= 1.0, "gilbert_elliott.loss_bad must be in [0, 1]");
  }
}

double LinkParams::expectedLoss() const {
  if (ge_p >= 0.0) {
    const double pb = ge_p / (ge_p + ge_r);
    return (1.0 - pb) * ge_loss_good + pb * ge_loss_bad;
  }
  return loss;
}

std::string LinkParams::describe() const {
  std::ostringstream os;
  os << "delay " << delay_us / 1000.0 << " ms";
  if (jitter_us > 0)
    os << ", jitter " << (jitter_dist == JitterDist::Uniform ? "+-" : "sd ") << jitter_us / 1000.0 << " ms"
       << (reorder ? " (reordering)" : " (in order)");
  if (ge_p >= 0.0)
    os << ", Gilbert-Elliott loss p=" << ge_p << " r=" << ge_r << " lg=" << ge_loss_good << " lb=" << ge_loss_bad;
  else if (loss > 0.0)
    os << ", loss " << loss * 100.0 << " %" << (burst > 1.0 ? " in bursts of " + std::to_string(burst) : std::string());
  if (bandwidth_bps > 0.0) os << ", bandwidth " << bandwidth_bps / 1000.0 << " kbit/s";
  if (queue_limit_bytes > 0) os << ", queue " << queue_limit_bytes << " B";
  if (outage_rate_hz > 0.0)
    os << ", outages " << outage_rate_hz << "/s of " << outage_min_s << "-" << outage_max_s << " s";
  if (!outage_windows.empty()) os << ", " << outage_windows.size() << " fixed outage window(s)";
  if (spike_rate_hz > 0.0)
    os << ", delay spikes " << spike_rate_hz << "/s of +" << spike_delay_us / 1000.0 << " ms for "
       << spike_duration_s << " s";
  return os.str();
}

LinkParams LinkParams::fromConfig(const Config& c, const LinkParams& d) {
  LinkParams p = d;
  p.delay_us = fromSeconds(c.getDouble("delay_ms", d.delay_us / 1000.0, 0.0, 1e7) * 1e-3);
  p.jitter_us = fromSeconds(c.getDouble("jitter_ms", d.jitter_us / 1000.0, 0.0, 1e7) * 1e-3);
  p.jitter_dist = c.getEnum("jitter", d.jitter_dist == JitterDist::Uniform ? "uniform" : "normal",
                            {"uniform", "normal"}) == "uniform"
                      ? JitterDist::Uniform
                      : JitterDist::Normal;
  p.reorder = c.getBool("reorder", d.reorder);
  p.loss = c.getDouble("loss", d.loss, 0.0, 0.999999);
  p.burst = c.getDouble("burst", d.burst, 1.0, 1e9);
  if (c.has("gilbert_elliott")) {
    Config ge = c.child("gilbert_elliott");
    p.ge_p = ge.requireDouble("p", 0.0, 1.0);
    p.ge_r = ge.requireDouble("r", 1e-12, 1.0);
    p.ge_loss_good = ge.getDouble("loss_good", 0.0, 0.0, 1.0);
    p.ge_loss_bad = ge.getDouble("loss_bad", 1.0, 0.0, 1.0);
  }
  p.bandwidth_bps = c.getDouble("bandwidth_kbps", d.bandwidth_bps / 1000.0, 0.0, 1e9) * 1000.0;
  p.queue_limit_bytes = static_cast<uint64_t>(c.getDouble("queue_limit_kb", d.queue_limit_bytes / 1000.0, 0.0, 1e9) * 1000.0);
  if (c.has("outages")) {
    const Config o = c.child("outages");
    p.outage_rate_hz = o.getDouble("rate_hz", d.outage_rate_hz, 0.0, 1e3);
    p.outage_min_s = o.getDouble("min_s", d.outage_min_s, 0.0, 1e6);
    p.outage_max_s = o.getDouble("max_s", d.outage_max_s, 0.0, 1e6);
    if (p.outage_max_s < p.outage_min_s) o.fail("max_s", "must be >= min_s");
    p.outage_windows.clear();
    for (const Config& w : o.child("windows").elements()) {
      const std::vector<Config> se = w.elements();
      if (se.size() != 2) w.fail("", "expected [start_s, end_s]");
      const double a = se[0].asDouble(), b = se[1].asDouble();
      if (!(a >= 0 && b >= a && b < 1e9)) w.fail("", "expected 0 <= start_s <= end_s");
      p.outage_windows.emplace_back(fromSeconds(a), fromSeconds(b));
    }
  }
  if (c.has("delay_spikes")) {
    const Config sp = c.child("delay_spikes");
    p.spike_rate_hz = sp.getDouble("rate_hz", d.spike_rate_hz, 0.0, 1e3);
    p.spike_duration_s = sp.getDouble("duration_s", d.spike_duration_s, 0.0, 1e6);
    p.spike_delay_us = fromSeconds(sp.getDouble("delay_ms", d.spike_delay_us / 1000.0, 0.0, 1e7) * 1e-3);
  }
  try {
    p.validate();
  } catch (const std::invalid_argument& e) {
    c.fail("", e.what());
  }
  return p;
}

std::string DelayStats::describe() const {
  std::ostringstream os;
  os << "received " << received << " delivered " << delivered << " lost " << dropped_loss << " queue-dropped "
     << dropped_queue << " outage-dropped " << dropped_outage << " spiked " << spiked << " reordered "
     << reordered << " bytes " << bytes_out;
  if (delivered)
    os << " delay ms mean " << meanDelayUs() / 1000.0 << " min " << delay_min_us / 1000.0 << " max "
       << delay_max_us / 1000.0;
  return os.str();
}

DelayLine::DelayLine(const LinkParams& p, uint64_t seed)
    : p_(p), rng_(seed), fault_rng_(deriveSeed(seed, 0xFA017)) {
  p_.validate();
  if (p_.ge_p >= 0.0) {
    ge_p_ = p_.ge_p;
    ge_r_ = p_.ge_r;
  } else if (p_.burst > 1.0) {
    // Simple Gilbert model: no loss in good, all lost in bad. Mean burst 1/r, stationary loss p/(p+r).
    ge_r_ = 1.0 / p_.burst;
    ge_p_ = p_.loss * ge_r_ / (1.0 - p_.loss);
    p_.ge_loss_good = 0.0;
    p_.ge_loss_bad = 1.0;
  }
}

bool DelayLine::lose() {
  if (!p_.gilbertElliott()) return p_.loss > 0.0 && rng_.uniform() < p_.loss;
  // state transition first, then loss in the new state
  const double u = rng_.uniform();
  if (ge_bad_) {
    if (u < ge_r_) ge_bad_ = false;
  } else if (u < ge_p_) {
    ge_bad_ = true;
  }
  const double pl = ge_bad_ ? p_.ge_loss_bad : p_.ge_loss_good;
  return pl > 0.0 && (pl >= 1.0 || rng_.uniform() < pl);
}

utime_t DelayLine::jitter() {
  if (p_.jitter_us <= 0) return 0;
  const double j = p_.jitter_dist == JitterDist::Uniform ? (2.0 * rng_.uniform() - 1.0) * p_.jitter_us
                                                         : rng_.normal() * p_.jitter_us;
  return static_cast<utime_t>(std::llround(j));
}

bool DelayLine::push(const std::string& channel, const void* data, size_t size, utime_t arrival) {
  Packet p;
  p.channel = channel;
  p.data.assign(static_cast<const uint8_t*>(data), static_cast<const uint8_t*>(data) + size);
  p.arrival = arrival;
  return push(std::move(p));
}

double DelayLine::exponential(double rate_hz) {
  double u = fault_rng_.uniform();
  while (u <= 0.0) u = fault_rng_.uniform();
  return -std::log(u) / rate_hz;
}

bool DelayLine::inOutage(utime_t t) {
  for (const auto& w : p_.outage_windows)
    if (t >= w.first && t < w.second) return true;
  if (p_.outage_rate_hz <= 0.0) return false;
  while (t >= outage_end_) {  // draw the next outage after the last one
    outage_start_ = outage_end_ + fromSeconds(exponential(p_.outage_rate_hz));
    outage_end_ = outage_start_ +
                  fromSeconds(p_.outage_min_s + (p_.outage_max_s - p_.outage_min_s) * fault_rng_.uniform());
  }
  return t >= outage_start_;
}

utime_t DelayLine::spikeDelay(utime_t t) {
  if (p_.spike_rate_hz <= 0.0) return 0;
  while (t >= spike_end_) {
    spike_start_ = spike_end_ + fromSeconds(exponential(p_.spike_rate_hz));
    spike_end_ = spike_start_ + fromSeconds(p_.spike_duration_s);
  }
  return t >= spike_start_ ? p_.spike_delay_us : 0;
}

bool DelayLine::push(Packet p) {
  ++stats_.received;
  stats_.bytes_in += p.data.size();
  if (!faults_started_) {  // the random fault processes start at the first message
    faults_started_ = true;
    outage_end_ = spike_end_ = p.arrival;
  }
  if (inOutage(p.arrival)) {
    ++stats_.dropped_outage;
    return false;
  }
  if (lose()) {
    ++stats_.dropped_loss;
    return false;
  }
  utime_t sent = p.arrival;  // when the last bit has left the sender
  if (p_.bandwidth_bps > 0.0) {
    const utime_t start = std::max(p.arrival, busy_until_);
    if (p_.queue_limit_bytes > 0 && start > p.arrival) {
      const double backlog_bytes = (start - p.arrival) * 1e-6 * p_.bandwidth_bps / 8.0;
      if (backlog_bytes > static_cast<double>(p_.queue_limit_bytes)) {
        ++stats_.dropped_queue;
        return false;
      }
    }
    const utime_t tx = static_cast<utime_t>(std::ceil(p.data.size() * 8.0 / p_.bandwidth_bps * 1e6));
    busy_until_ = start + tx;
    sent = busy_until_;
  }
  const utime_t spike = spikeDelay(p.arrival);
  stats_.spiked += spike > 0;
  utime_t rel = sent + p_.delay_us + spike + jitter();
  rel = std::max(rel, sent);  // never before it was sent
  if (!p_.reorder) rel = std::max(rel, last_release_);
  last_release_ = std::max(last_release_, rel);
  p.release = rel;
  p.id = next_id_++;
  heap_.push_back(std::move(p));
  std::push_heap(heap_.begin(), heap_.end(), later);
  return true;
}

size_t DelayLine::release(utime_t now, const std::function<void(const Packet&)>& out) {
  size_t n = 0;
  while (!heap_.empty() && heap_.front().release <= now) {
    std::pop_heap(heap_.begin(), heap_.end(), later);
    Packet p = std::move(heap_.back());
    heap_.pop_back();
    ++stats_.delivered;
    stats_.bytes_out += p.data.size();
    const int64_t d = p.release - p.arrival;
    stats_.delay_sum_us += d;
    stats_.delay_min_us = std::min(stats_.delay_min_us, d);
    stats_.delay_max_us = std::max(stats_.delay_max_us, d);
    if (any_released_ && p.id < max_released_id_) ++stats_.reordered;
    max_released_id_ = std::max(max_released_id_, p.id);
    any_released_ = true;
    ++n;
    out(p);
  }
  return n;
}

}  // namespace vhmmt::comm

// libFuzzer target: the strict YAML reader (comm::Config) with the loaders that sit on it: the
// phantom definition (sim::PhantomSpec), the link section (comm::LinkParams) and the goal
// limits (comm::GoalLimits). Any input may be rejected with vhmmt::ConfigError; nothing else
// may escape, crash or trip a sanitizer.
#include <cstdint>
#include <string>

#include "comm/config.hpp"
#include "comm/delay_line.hpp"
#include "comm/validate.hpp"
#include "sim/phantom.hpp"

using namespace vhmmt;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  try {
    switch (data[0] % 3) {
      case 0: (void)sim::PhantomSpec::parse(text, "fuzz.yaml"); break;
      case 1: {
        const Config c = Config::parse(text, "fuzz.yaml");
        (void)comm::LinkParams::fromConfig(c.child("link"));
        (void)comm::GoalLimits::fromConfig(c.child("goal_limits"));
        for (const Config& e : c.child("list").elements()) (void)e.asDouble();
        (void)c.getVector("v", 3, {0, 0, 0});
        (void)c.getInt("i", 0);
        (void)c.getBool("b", false);
        (void)c.getEnum("e", "a", {"a", "b"});
        c.finish();
        break;
      }
      case 2: {
        const Config c = Config::parse(text, "fuzz.yaml");
        (void)c.getDouble("x", 0.0, -1.0, 1.0);
        c.requireWithin("q", c.getVector("q", 2, {0, 0}), {-1, -1}, {1, 1});
        c.requireRate("r", c.getDouble("r", 10.0, 0.0, 1e6), 1000.0);
        break;
      }
    }
  } catch (const ConfigError&) {
  }
  return 0;
}

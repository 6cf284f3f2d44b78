// Writes the seed corpora of the fuzz targets (run once by hand; the output is committed under
// tests/fuzz/corpus/): one valid message per LCM type, valid goal records for the follower.
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "comm/transport.hpp"
#include "vhmmt_msgs/contact_force_t.hpp"
#include "vhmmt_msgs/depth_frame_t.hpp"
#include "vhmmt_msgs/goal_pose_t.hpp"
#include "vhmmt_msgs/point_cloud_t.hpp"
#include "vhmmt_msgs/rgb_frame_t.hpp"
#include "vhmmt_msgs/robot_state_t.hpp"
#include "vhmmt_msgs/sweep_frame_t.hpp"
#include "vhmmt_msgs/us_frame_t.hpp"

namespace {
void put(const std::string& path, uint8_t type, int64_t now, const std::vector<uint8_t>& msg) {
  std::ofstream f(path, std::ios::binary);
  f.put(char(type));
  f.write(reinterpret_cast<const char*>(&now), 8);
  f.write(reinterpret_cast<const char*>(msg.data()), std::streamsize(msg.size()));
}
}  // namespace

int main(int argc, char** argv) {
  const std::string dir = argc > 1 ? argv[1] : "tests/fuzz/corpus";
  vhmmt_msgs::goal_pose_t g{};
  g.utime = 1000;
  g.seq = 1;
  g.position[0] = 0.4;
  g.position[2] = 0.3;
  g.orientation[1] = 1.0;
  g.mode = 4;
  put(dir + "/lcm/goal", 0, 2000, vhmmt::comm::encode(g));
  vhmmt_msgs::robot_state_t rs{};
  rs.utime = 1000;
  put(dir + "/lcm/robot_state", 1, 2000, vhmmt::comm::encode(rs));
  vhmmt_msgs::contact_force_t cf{};
  cf.utime = 1000;
  put(dir + "/lcm/contact_force", 2, 2000, vhmmt::comm::encode(cf));
  vhmmt_msgs::us_frame_t us{};
  us.utime = 1000;
  us.width = 4;
  us.height = 2;
  us.num_pixels = 8;
  us.pixels.assign(8, 100);
  put(dir + "/lcm/us_frame", 3, 2000, vhmmt::comm::encode(us));
  vhmmt_msgs::rgb_frame_t rgb{};
  rgb.utime = 1000;
  rgb.width = 2;
  rgb.height = 2;
  rgb.num_bytes = 12;
  rgb.data.assign(12, 50);
  put(dir + "/lcm/rgb_frame", 4, 2000, vhmmt::comm::encode(rgb));
  vhmmt_msgs::depth_frame_t dep{};
  dep.utime = 1000;
  dep.width = 2;
  dep.height = 2;
  dep.num_pixels = 4;
  dep.depth.assign(4, 1.0f);
  put(dir + "/lcm/depth_frame", 5, 2000, vhmmt::comm::encode(dep));
  vhmmt_msgs::point_cloud_t pc{};
  pc.utime = 1000;
  put(dir + "/lcm/point_cloud", 6, 2000, vhmmt::comm::encode(pc));
  vhmmt_msgs::sweep_frame_t sw{};
  sw.utime = 1000;
  sw.count = 2;
  sw.frame = us;
  put(dir + "/lcm/sweep_frame", 7, 2000, vhmmt::comm::encode(sw));
  // follower: two goal records near the home pose (flange down at (0.307, 0, 0.59))
  std::vector<uint8_t> rec(2, 0);
  rec[0] = 8;
  for (int i = 0; i < 2; ++i) {
    double v[7] = {0.307 + 0.002 * i, 0.0, 0.59, 0.0, 1.0, 0.0, 0.0};
    int64_t dt = 0;
    uint8_t r[64] = {};
    std::memcpy(r, v, 56);
    std::memcpy(r + 56, &dt, 8);
    rec.insert(rec.end(), r, r + 64);
  }
  std::ofstream(dir + "/follower/two_goals", std::ios::binary)
      .write(reinterpret_cast<const char*>(rec.data()), std::streamsize(rec.size()));
  std::printf("seeds written to %s\n", dir.c_str());
  return 0;
}

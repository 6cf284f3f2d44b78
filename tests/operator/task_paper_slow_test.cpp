// The paper's study in the kinematic harness: 15 sampled subjects x the five conditions (MMT 0,
// 500, 1000 ms; VH-MMT 500, 1000 ms), fixed seeds. Each condition must be completed by >= 90 % of
// the subjects. Prints the Table I/III/IV-like means and writes them to
// build/operator_study_<condition>.json (per run) for the closing note.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>

#include "tests/operator/study.hpp"

using namespace vhmmt::op;
using namespace vhmmt::op::test;

namespace {
struct MeanSd {
  std::vector<double> v;
  void add(const nlohmann::json& j) {
    if (j.is_number()) v.push_back(j.get<double>());
  }
  std::string str(int prec = 1) const {
    if (v.empty()) return "n/a";
    double m = 0, s = 0;
    for (double x : v) m += x;
    m /= v.size();
    for (double x : v) s += (x - m) * (x - m);
    s = v.size() > 1 ? std::sqrt(s / (v.size() - 1)) : 0.0;
    char b[64];
    std::snprintf(b, sizeof b, "%.*f+-%.*f", prec, m, prec, s);
    return b;
  }
};
}  // namespace

class TaskPaperStudy : public ::testing::TestWithParam<int> {};

TEST_P(TaskPaperStudy, ConditionCompletedByAtLeast90PercentOf15Subjects) {
  const int kSubjects = 15;
  nlohmann::json all = nlohmann::json::array();
  std::printf("%-15s %5s %-14s %-14s %-14s %-12s %-12s %-10s %-10s %-10s %-10s %s\n", "condition", "done",
              "finding_s", "sweeping_s", "total_s", "rmse_px", "rmse_mm", "ecc_large", "ecc_l_sd",
              "ecc_branch", "ecc_b_sd", "sim/cpu");
  {
    const Condition c = paperConditions()[size_t(GetParam())];
    int done = 0;
    MeanSd fi, sw, to, rp, rm, el, els, eb, ebs;
    double sim = 0, cpu = 0;
    for (int s = 1; s <= kSubjects; ++s) {
      const HarnessResult r = runSubject(c, std::uint64_t(s));
      const nlohmann::json& t = r.task;
      done += t.value("completed", false) ? 1 : 0;
      fi.add(t["time_finding_s"]), sw.add(t["time_sweeping_s"]), to.add(t["time_total_s"]);
      rp.add(t["lateral_rmse_px"]), rm.add(t["lateral_rmse_mm"]);
      el.add(t["ecc_large_mean"]), els.add(t["ecc_large_sd"]), eb.add(t["ecc_branch_mean"]), ebs.add(t["ecc_branch_sd"]);
      sim += r.sim_s, cpu += r.cpu_s;
      all.push_back({{"condition", c.name}, {"subject_seed", s}, {"task", t}, {"sim_s", r.sim_s}, {"cpu_s", r.cpu_s}});
    }
    std::printf("%-15s %2d/%2d %-14s %-14s %-14s %-12s %-12s %-10s %-10s %-10s %-10s %.1fx\n", c.name.c_str(), done,
                kSubjects, fi.str().c_str(), sw.str().c_str(), to.str().c_str(), rp.str().c_str(),
                rm.str(2).c_str(), el.str(2).c_str(), els.str(3).c_str(), eb.str(2).c_str(), ebs.str(3).c_str(),
                sim / cpu);
    std::fflush(stdout);
    EXPECT_GE(done, 14) << c.name;  // >= 90 % of 15
  }
  const std::string path = std::string(VHMMT_BIN_DIR) + "/../operator_study_" + std::to_string(GetParam()) + ".json";
  std::ofstream(path + ".tmp") << all.dump(1) << "\n";
  std::rename((path + ".tmp").c_str(), path.c_str());
}

INSTANTIATE_TEST_SUITE_P(PaperConditions, TaskPaperStudy, ::testing::Range(0, 5));

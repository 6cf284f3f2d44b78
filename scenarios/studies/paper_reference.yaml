# The paper's published results (Tables I, III and IV of the VH-MMT paper; 15 volunteers), for the
# side-by-side in the report of scenarios/studies/paper.yaml. Table I gives mean +- SD per
# condition and p-values of the MMT vs VH-MMT comparison at each delay; Table III gives means
# only; Table IV gives mean +- SD of the eccentricity (the paper does not say whether the SD is
# over frames or subjects; the simulation's column is the SD over subjects of each sweep's mean).
# Table II (NASA-TLX) has no simulated counterpart: no validated model predicts TLX scores, so
# the study reports objective workload proxies instead. The paper does not name its test.
source: "VH-MMT paper, Tables I, III, IV"
note: "p-values as printed; '<0.001' is stored as p: 0.001 with p_text"
conditions:
  - {condition: mmt_0, measure: time_finding_s, mean: 89, sd: 133}
  - {condition: mmt_0, measure: time_sweeping_s, mean: 99, sd: 35}
  - {condition: mmt_0, measure: time_total_s, mean: 189, sd: 148}
  - {condition: mmt_500, measure: time_finding_s, mean: 128, sd: 80}
  - {condition: mmt_500, measure: time_sweeping_s, mean: 92, sd: 29}
  - {condition: mmt_500, measure: time_total_s, mean: 220, sd: 90}
  - {condition: vhmmt_500, measure: time_finding_s, mean: 69, sd: 44}
  - {condition: vhmmt_500, measure: time_sweeping_s, mean: 94, sd: 63}
  - {condition: vhmmt_500, measure: time_total_s, mean: 163, sd: 97}
  - {condition: mmt_1000, measure: time_finding_s, mean: 102, sd: 69}
  - {condition: mmt_1000, measure: time_sweeping_s, mean: 89, sd: 57}
  - {condition: mmt_1000, measure: time_total_s, mean: 192, sd: 124}
  - {condition: vhmmt_1000, measure: time_finding_s, mean: 83, sd: 79}
  - {condition: vhmmt_1000, measure: time_sweeping_s, mean: 76, sd: 21}
  - {condition: vhmmt_1000, measure: time_total_s, mean: 159, sd: 96}
  - {condition: mmt_500, measure: lateral_rmse_px, mean: 231.4}
  - {condition: vhmmt_500, measure: lateral_rmse_px, mean: 161.0}
  - {condition: mmt_1000, measure: lateral_rmse_px, mean: 234.2}
  - {condition: vhmmt_1000, measure: lateral_rmse_px, mean: 180.7}
  - {condition: mmt_500, measure: ecc_large_mean, mean: 0.20, sd: 0.13}
  - {condition: vhmmt_500, measure: ecc_large_mean, mean: 0.12, sd: 0.09}
  - {condition: mmt_500, measure: ecc_branch_mean, mean: 0.46, sd: 0.25}
  - {condition: vhmmt_500, measure: ecc_branch_mean, mean: 0.33, sd: 0.19}
  - {condition: mmt_1000, measure: ecc_large_mean, mean: 0.24, sd: 0.17}
  - {condition: vhmmt_1000, measure: ecc_large_mean, mean: 0.20, sd: 0.13}
  - {condition: mmt_1000, measure: ecc_branch_mean, mean: 0.43, sd: 0.28}
  - {condition: vhmmt_1000, measure: ecc_branch_mean, mean: 0.41, sd: 0.23}
comparisons:
  - {comparison: "500 ms", measure: time_finding_s, p: 0.040}
  - {comparison: "500 ms", measure: time_sweeping_s, p: 0.47}
  - {comparison: "500 ms", measure: time_total_s, p: 0.027}
  - {comparison: "1000 ms", measure: time_finding_s, p: 0.013}
  - {comparison: "1000 ms", measure: time_sweeping_s, p: 0.07}
  - {comparison: "1000 ms", measure: time_total_s, p: 0.022}
  - {comparison: "500 ms", measure: lateral_rmse_px, p: 0.001, p_text: "<0.001"}
  - {comparison: "1000 ms", measure: lateral_rmse_px, p: 0.031}
  - {comparison: "500 ms", measure: ecc_large_mean, p: 0.001, p_text: "<0.001"}
  - {comparison: "500 ms", measure: ecc_branch_mean, p: 0.001, p_text: "<0.001"}
  - {comparison: "1000 ms", measure: ecc_large_mean, p: 0.001, p_text: "<0.001"}
  - {comparison: "1000 ms", measure: ecc_branch_mean, p: 0.03}

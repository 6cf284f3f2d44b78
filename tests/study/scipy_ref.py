#!/usr/bin/python3
"""Reference values from Debian's SciPy for tests/study/stats_test.cpp. Reads a JSON list of
{"x": [...], "y": [...]} from argv[1] and writes, per pair of samples, scipy.stats.ttest_rel,
scipy.stats.wilcoxon (defaults), the t interval of mean(y - x) and the noncentral-t interval of
Cohen's d_z (root of nct.cdf by brentq) to argv[2] as JSON."""
import json, sys, warnings

import numpy as np
from scipy import optimize, stats

warnings.simplefilter("ignore")


def dz_interval(dz, n, conf):
    df, t = n - 1, dz * np.sqrt(n)
    def solve(target):
        f = lambda ncp: stats.nct.cdf(t, df, ncp) - target
        lo, hi = t - 10 - abs(t), t + 10 + abs(t)
        return optimize.brentq(f, lo, hi, xtol=1e-14, rtol=1e-15, maxiter=500)
    a = (1 - conf) / 2
    return [solve(1 - a) / np.sqrt(n), solve(a) / np.sqrt(n)]


def main(src, dst):
    out = []
    for s in json.load(open(src)):
        x, y = np.array(s["x"]), np.array(s["y"])
        t = stats.ttest_rel(y, x)
        w = stats.wilcoxon(y, x)
        d = y - x
        n = len(d)
        # SciPy 1.10's t.ppf (cdflib stdtrit) is accurate to only ~1e-9 relative (checked against
        # mpmath); refine the quantile on t.sf, which is accurate to ~1e-16
        q0 = stats.t.ppf(0.975, n - 1)
        q = optimize.brentq(lambda q: stats.t.sf(q, n - 1) - 0.025, q0 - 1e-6, q0 + 1e-6, xtol=1e-16, rtol=1e-15)
        h = q * d.std(ddof=1) / np.sqrt(n)
        dz = d.mean() / d.std(ddof=1)
        out.append({"t": t.statistic, "p_t": t.pvalue, "w": float(w.statistic), "p_w": w.pvalue,
                    "ci": [d.mean() - h, d.mean() + h], "dz": dz, "dz_ci": dz_interval(dz, n, 0.95)})
    json.dump(out, open(dst, "w"))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])

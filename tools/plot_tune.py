#!/usr/bin/python3
"""Plots a `vhmmt tune` output folder: probe tracking error over time for every case
(DIR/runs/CASE/state.csv) and a bar chart of the summary metrics (DIR/results.csv).
Writes DIR/tracking.png atomically. Usage: plot_tune.py DIR"""
import csv, math, os, sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt


def main(d):
    with open(os.path.join(d, "results.csv")) as f:
        rows = list(csv.DictReader(f))
    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(15, 4.5))
    for r in rows:
        p = os.path.join(d, "runs", r["case"], "state.csv")
        if not os.path.exists(p):
            continue
        t, e, fz = [], [], []
        with open(p) as f:
            for s in csv.DictReader(f):
                t.append(float(s["time_s"]))
                # in the surface plane (the phantom is level): the force loop puts the goal below
                # the surface on purpose
                e.append(1e3 * math.dist((float(s["probe_x"]), float(s["probe_y"])),
                                         (float(s["goal_x"]), float(s["goal_y"]))))
                fz.append(float(s["force_n"]))
        ax1.plot(t, e, label=r["case"], lw=1)
        ax2.plot(t, fz, label=r["case"], lw=1)
    ax1.set_xlabel("time (s)"); ax1.set_ylabel("probe - goal in the surface plane (mm)"); ax1.set_title("tangential tracking error")
    ax2.set_xlabel("time (s)"); ax2.set_ylabel("normal force (N)"); ax2.set_title("contact force")
    ax1.legend(fontsize=7)
    names = [r["case"] for r in rows]
    x = range(len(rows))
    ax3.bar([i - 0.2 for i in x], [1e3 * float(r["tracking_rms_tangential_m"]) for r in rows], 0.4, label="tangential tracking RMS (mm)")
    ax3.bar([i + 0.2 for i in x], [1e3 * float(r["final_drift_m"]) for r in rows], 0.4, label="final tangential drift (mm)")
    ax3.set_xticks(list(x)); ax3.set_xticklabels(names, rotation=30, ha="right", fontsize=7)
    ax3.legend(fontsize=7); ax3.set_title("summary")
    fig.tight_layout()
    tmp = os.path.join(d, "tracking.png.tmp.png")
    fig.savefig(tmp, dpi=90)
    os.replace(tmp, os.path.join(d, "tracking.png"))


if __name__ == "__main__":
    main(sys.argv[1])

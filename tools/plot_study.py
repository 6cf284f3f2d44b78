#!/usr/bin/python3
"""Plots a `vhmmt study` output folder (DIR/study.json + DIR/results.csv):
DIR/report/boxplots.png (one box per condition for every measure) and, when the conditions vary
the study's plot.x key, DIR/report/vs_x.png (mean +- SD of every measure against it, one line per
plot.series value). PNGs are written atomically. Usage: plot_study.py DIR"""
import csv, json, math, os, sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt


def number(s):
    try:
        v = float(s)
        return v if math.isfinite(v) else None
    except (TypeError, ValueError):
        return None


def save(fig, path):
    tmp = path + ".tmp.png"
    fig.tight_layout()
    fig.savefig(tmp, dpi=80)
    plt.close(fig)
    os.replace(tmp, path)


def grid(n):
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3.8 * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.axis("off")
    return fig, list(axes.flat)


def boxplots(man, rows, out):
    measures, conds = man["measures"], man["conditions"]
    fig, axes = grid(len(measures))
    for ax, m in zip(axes, measures):
        data = [[v for v in (number(r[m["name"]]) for r in rows if r["condition"] == c) if v is not None] for c in conds]
        ax.boxplot([d if d else [float("nan")] for d in data], labels=conds)
        ax.set_title(m["label"], fontsize=10)
        ax.tick_params(axis="x", rotation=30, labelsize=8)
    fig.suptitle("study %s: per-condition distributions (%d cases)" % (man["name"], len(rows)))
    save(fig, os.path.join(out, "boxplots.png"))


def vs_x(man, rows, out):
    xs = {number(r["x"]) for r in rows}
    if None in xs or len(xs) < 2:
        return
    measures = man["measures"]
    series = sorted({r["series"] for r in rows})
    fig, axes = grid(len(measures))
    for ax, m in zip(axes, measures):
        for s in series:
            pts = {}
            for r in rows:
                v = number(r[m["name"]])
                if r["series"] == s and v is not None:
                    pts.setdefault(number(r["x"]), []).append(v)
            x = sorted(pts)
            mu = [sum(pts[k]) / len(pts[k]) for k in x]
            sd = [math.sqrt(sum((v - u) ** 2 for v in pts[k]) / max(1, len(pts[k]) - 1)) for k, u in zip(x, mu)]
            ax.errorbar(x, mu, yerr=sd, marker="o", capsize=3, label=s or "(default)")
        ax.set_xlabel(man["plot"]["x"])
        ax.set_title(m["label"], fontsize=10)
        ax.legend(fontsize=8)
    fig.suptitle("study %s: measures against %s (mean +- SD over subjects)" % (man["name"], man["plot"]["x"]))
    save(fig, os.path.join(out, "vs_x.png"))


def main(d):
    with open(os.path.join(d, "study.json")) as f:
        man = json.load(f)
    with open(os.path.join(d, "results.csv")) as f:
        rows = list(csv.DictReader(f))
    out = os.path.join(d, "report")
    os.makedirs(out, exist_ok=True)
    boxplots(man, rows, out)
    vs_x(man, rows, out)


if __name__ == "__main__":
    main(sys.argv[1])

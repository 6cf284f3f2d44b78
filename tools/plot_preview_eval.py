#!/usr/bin/python3
"""Raw preview NCC by the plane's orientation to the sweep frames, for several runs.

Each input is a run's preview_eval.csv (written by every teleoperation run with preview
evaluations), given as LABEL=PATH. The figure has one group of bars per orientation band of
`elevation_to_sweep_deg` (transverse like the sweep frames, oblique, longitudinal) and the
run's mean, one bar per run; the table printed to stdout has the same numbers.

  tools/plot_preview_eval.py --out docs/images/preview_eval.png \
      "plain=out/pf_plain/preview_eval.csv" "compression=out/pf_comp/preview_eval.csv"
"""
import argparse
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

BANDS = [("transverse\n(< 5 deg)", 0.0, 5.0), ("oblique\n(5-30 deg)", 5.0, 30.0),
         ("longitudinal\n(> 30 deg)", 30.0, 91.0)]


def summarise(path):
    try:
        rows = list(csv.DictReader(open(path)))
    except OSError as e:
        sys.exit(f"{path}: {e}")
    if not rows or "ncc_raw" not in rows[0]:
        sys.exit(f"{path}: no preview evaluations (a preview_eval.csv with an ncc_raw column)")
    out = []
    for _, lo, hi in BANDS:
        v = [float(r["ncc_raw"]) for r in rows if lo <= float(r["elevation_to_sweep_deg"]) < hi]
        out.append((sum(v) / len(v) if v else float("nan"), len(v)))
    allv = [float(r["ncc_raw"]) for r in rows]
    out.append((sum(allv) / len(allv), len(allv)))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="LABEL=PATH of a preview_eval.csv")
    ap.add_argument("--out", required=True, help="PNG to write")
    ap.add_argument("--aim", type=float, default=0.75, help="reference line (raw NCC)")
    a = ap.parse_args()
    runs = []
    for spec in a.runs:
        if "=" not in spec:
            sys.exit(f"'{spec}': expected LABEL=PATH")
        label, path = spec.split("=", 1)
        runs.append((label, summarise(path)))
    names = [b[0] for b in BANDS] + ["all samples"]
    print("run | " + " | ".join(n.replace("\n", " ") for n in names))
    for label, s in runs:
        print(label + " | " + " | ".join(f"{m:.3f} (n={n})" for m, n in s))
    fig, ax = plt.subplots(figsize=(9, 4))
    w = 0.8 / len(runs)
    for i, (label, s) in enumerate(runs):
        xs = [g + (i - (len(runs) - 1) / 2) * w for g in range(len(names))]
        ax.bar(xs, [m for m, _ in s], w, label=label)
    ax.axhline(a.aim, color="k", ls="--", lw=1, label=f"aim {a.aim:g}")
    ax.set_xticks(range(len(names)))
    ax.set_xticklabels(names)
    ax.set_ylabel("raw preview NCC vs the true image")
    ax.set_ylim(0.5, 0.95)
    ax.legend(fontsize=8, loc="upper center", ncol=3)
    ax.set_title("Preview fidelity by the plane's angle to the sweep frames")
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()

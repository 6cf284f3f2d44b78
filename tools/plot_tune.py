#!/usr/bin/python3
"""Plots a `vhmmt tune` output folder (DIR/table.json, DIR/results.json):
  DIR/heatmap_METRIC.png  per metric, the mean over seeds on the two heat-map factors (one panel
                          per variant and value of any other factor), each cell "mean +- CI half-width"
  DIR/pareto.png          the points' means of the two Pareto metrics with CI bars, the
                          non-dominated points marked and joined
  DIR/tracking.png        lockstep runs only: probe tracking error and force over time
                          (DIR/runs/ID/state.csv, the first seed of every point)
Every PNG is written atomically (tmp + rename). Usage: plot_tune.py DIR"""
import csv, json, math, os, sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt


def save(fig, path):
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    os.replace(tmp, path)


def fmt(v):
    return "%.4g" % v if isinstance(v, float) else str(v)


def slices(table):
    """Points grouped by (variant, values of the factors that are not on the heat-map axes)."""
    hx, hy = table["heatmap"]["x"], table["heatmap"]["y"]
    groups = {}
    for p in table["points"]:
        rest = tuple([p["variant"]] + ["%s=%s" % (k, fmt(v)) for k, v in sorted(p["params"].items()) if k not in (hx, hy)])
        groups.setdefault(rest, []).append(p)
    return groups


def heatmap(table, metric, d):
    hx, hy = table["heatmap"]["x"], table["heatmap"]["y"]
    grid = {g["key"]: g["values"] for g in table["grid"]}
    xs, ys = grid[hx], (grid[hy] if hy else [None])
    groups = slices(table)
    fig, axes = plt.subplots(1, len(groups), figsize=(1.6 + 1.9 * len(xs) * len(groups), 1.4 + 0.9 * len(ys)), squeeze=False)
    name = metric["name"]
    for ax, (rest, pts) in zip(axes[0], sorted(groups.items())):
        z = [[math.nan] * len(xs) for _ in ys]
        for p in pts:
            i, j = ys.index(p["params"].get(hy)) if hy else 0, xs.index(p["params"][hx])
            m = p["metrics"][name]
            if m["mean"] is not None:
                z[i][j] = m["mean"]
                half = "" if m["ci_hi"] is None else "\n+- %.2g" % (m["ci_hi"] - m["mean"])
                ax.text(j, i, "%.3g%s\n(n=%d)" % (m["mean"], half, m["n"]), ha="center", va="center", fontsize=7,
                        color="white", bbox=dict(facecolor="black", alpha=0.35, lw=0, pad=1))
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis" if metric["goal"] == "min" else "viridis_r")
        ax.set_xticks(range(len(xs))); ax.set_xticklabels([fmt(x) for x in xs])
        ax.set_yticks(range(len(ys))); ax.set_yticklabels([fmt(y) for y in ys] if hy else [""])
        ax.set_xlabel(hx); ax.set_ylabel(hy or "")
        ax.set_title(", ".join(rest), fontsize=8)
        fig.colorbar(im, ax=ax, fraction=0.05)
    fig.suptitle("%s (mean over seeds, %d %% CI)" % (metric["label"], round(100 * table["confidence"])), fontsize=9)
    fig.tight_layout()
    save(fig, os.path.join(d, "heatmap_%s.png" % name))


def pareto(table, d):
    px, py = table["pareto"]["x"], table["pareto"]["y"]
    labels = {m["name"]: m["label"] for m in table["metrics"]}
    fig, ax = plt.subplots(figsize=(8, 5.5))
    one_variant = len({p["variant"] for p in table["points"]}) == 1
    front = []
    for p in table["points"]:
        mx, my = p["metrics"][px], p["metrics"][py]
        if mx["mean"] is None or my["mean"] is None:
            continue
        ex = None if mx["ci_hi"] is None else [[mx["mean"] - mx["ci_lo"]], [mx["ci_hi"] - mx["mean"]]]
        ey = None if my["ci_hi"] is None else [[my["mean"] - my["ci_lo"]], [my["ci_hi"] - my["mean"]]]
        on = p.get("pareto", False)
        ax.errorbar([mx["mean"]], [my["mean"]], xerr=ex, yerr=ey, fmt="o", ms=7 if on else 5, capsize=3,
                    color="tab:red" if on else "tab:gray", alpha=1.0 if on else 0.7)
        name = p["point"].split("__", 1)[-1] if one_variant else p["point"]
        ax.annotate(name, (mx["mean"], my["mean"]), fontsize=6, xytext=(4, 4), textcoords="offset points")
        if on:
            front.append((mx["mean"], my["mean"]))
    if front:
        front.sort()
        ax.plot([f[0] for f in front], [f[1] for f in front], "-", color="tab:red", lw=1, label="non-dominated (Pareto front)")
        ax.legend(fontsize=8)
    ax.set_xlabel(labels.get(px, px)); ax.set_ylabel(labels.get(py, py))
    ax.set_title("Pareto plot: means with %d %% CI" % round(100 * table["confidence"]), fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save(fig, os.path.join(d, "pareto.png"))


def tracking(rows, d):
    """Lockstep runs: tangential tracking error and normal force over time (first seed per point)."""
    seen, runs = set(), []
    for r in rows:
        p = os.path.join(r["run_dir"], "state.csv")
        if r["point"] in seen or not os.path.exists(p):
            continue
        with open(p) as f:
            data = list(csv.DictReader(f))
        if not data or "goal_x" not in data[0]:
            continue
        seen.add(r["point"])
        runs.append((r["point"], data))
    if not runs:
        return
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.5))
    for name, data in runs:
        t = [float(s["time_s"]) for s in data]
        # in the surface plane (the phantom is level): the force loop puts the goal below the surface on purpose
        e = [1e3 * math.dist((float(s["probe_x"]), float(s["probe_y"])), (float(s["goal_x"]), float(s["goal_y"]))) for s in data]
        ax1.plot(t, e, label=name, lw=1)
        ax2.plot(t, [float(s["force_n"]) for s in data], label=name, lw=1)
    ax1.set_xlabel("time (s)"); ax1.set_ylabel("probe - goal in the surface plane (mm)"); ax1.set_title("tangential tracking error")
    ax2.set_xlabel("time (s)"); ax2.set_ylabel("normal force (N)"); ax2.set_title("contact force")
    ax1.legend(fontsize=7)
    fig.tight_layout()
    save(fig, os.path.join(d, "tracking.png"))


def main(d):
    with open(os.path.join(d, "table.json")) as f:
        table = json.load(f)
    with open(os.path.join(d, "results.json")) as f:
        rows = json.load(f)
    if table["heatmap"]["x"]:
        for m in table["metrics"]:
            heatmap(table, m, d)
    if table["pareto"]["y"]:
        pareto(table, d)
    tracking(rows, d)


if __name__ == "__main__":
    if len(sys.argv) != 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) == 2 else 2)
    main(sys.argv[1])

#!/usr/bin/python3
"""Figures for docs/ultrasound.md: speckle decorrelation curves and before/after B-mode images.

Inputs are written by the tests:
  VHMMT_US_NCC_CSV=docs/images/us_decorrelation.csv build/bin/test_sensors_ultrasound_speckle
  VHMMT_US_IMAGE_DIR=docs/images build/bin/test_sensors_ultrasound --gtest_filter=*SavesPng*
(the *_before.png images are the same views rendered by the previous model).
"""
import argparse
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

WIDTH_MM, DEPTH_MM = 38.0, 50.0  # image field of view (sim::UltrasoundConfig defaults)


def plot_curves(csv_path, out_png):
    rows = list(csv.DictReader(open(csv_path)))
    if not rows:
        sys.exit(f"{csv_path}: no rows")
    def orient(r):  # (yaw, tilt) of the plane; files before the tilted cases have no tilt column
        return (float(r["yaw_rad"]), float(r.get("tilt_rad", 0.0)))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, key, name, fwhm_key in ((axes[0], "ncc_lateral", "lateral", "fwhm_lateral_mm"),
                                    (axes[1], "ncc_elevational", "elevational", "fwhm_elevational_mm")):
        for yaw, tilt in sorted({orient(r) for r in rows}):
            sel = [r for r in rows if orient(r) == (yaw, tilt)]
            label = f"yaw {yaw:.2f} rad" + (f", beam tilt {tilt:.2f} rad" if tilt else "")
            ax.plot([float(r["displacement_mm"]) for r in sel], [float(r[key]) for r in sel], "o-", ms=3,
                    label=label)
        fwhm = float(rows[0][fwhm_key])
        ax.axvline(2 * fwhm, color="grey", ls=":", label=f"2 x FWHM = {2 * fwhm:.2f} mm")
        ax.axhline(0.2, color="grey", lw=0.5)
        ax.set_xlabel(f"{name} probe displacement (mm)")
        ax.set_title(f"{name} (15-25 mm depth)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("NCC against the undisplaced frame")
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    print("wrote", out_png)


def plot_before_after(img_dir, names, out_png):
    fig, axes = plt.subplots(len(names), 2, figsize=(6.4, 4.2 * len(names)))
    for row, name in enumerate(names):
        for col, suffix, title in ((0, "_before", "before"), (1, "", "after")):
            path = os.path.join(img_dir, name + suffix + ".png")
            ax = axes[row][col]
            ax.imshow(mpimg.imread(path), cmap="gray", vmin=0, vmax=1, extent=(-WIDTH_MM / 2, WIDTH_MM / 2, DEPTH_MM, 0),
                      interpolation="nearest")
            ax.set_title(f"{name}: {title}", fontsize=8)
            ax.set_xlabel("lateral (mm)", fontsize=8)
            ax.set_ylabel("depth (mm)", fontsize=8)
            ax.tick_params(labelsize=7)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    print("wrote", out_png)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dir", default="docs/images", help="folder with the CSV and PNGs (default docs/images)")
    a = ap.parse_args()
    plot_curves(os.path.join(a.dir, "us_decorrelation.csv"), os.path.join(a.dir, "us_decorrelation.png"))
    plot_before_after(a.dir, ["us_transverse_2N", "us_longitudinal_bifurcation_3N"],
                      os.path.join(a.dir, "us_before_after.png"))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Measures the README's figures (run by tools/figures.sh): benchmarks (Google Benchmark JSON),
scenario runs (summary.json), the drift sweep (results.json), the regression suite (check.json)
and video render costs (OUT.json of `vhmmt video`). Writes OUT/figures.json, docs/figures.json
and the README section between the figures markers."""
import argparse
import json
import os
import re
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "build", "bin")
BEGIN = "<!-- figures: written by tools/figures.sh; do not edit by hand -->"
END = "<!-- /figures -->"
UNIT_S = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}


def sh(cmd, **kw):
    print("figures: " + " ".join(cmd), file=sys.stderr)
    subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL, **kw)


def bench(name, out, filt=None):
    path = os.path.join(out, name + ".json")
    cmd = [os.path.join(BIN, name), "--benchmark_out=" + path, "--benchmark_out_format=json"]
    if filt:
        cmd.append("--benchmark_filter=" + filt)
    sh(cmd, stderr=subprocess.DEVNULL)
    return {b["run_name"]: b for b in json.load(open(path))["benchmarks"] if b.get("run_type") == "iteration"}


def cpu_ms(b):
    return b["cpu_time"] * UNIT_S[b["time_unit"]] * 1e3


def summary(scenario, out, name):
    d = os.path.join(out, name)
    sh([os.path.join(BIN, "vhmmt"), "run", "-q", scenario, "--out", d])
    return json.load(open(os.path.join(d, "summary.json")))


def no_images(out):
    """scenarios/demo.yaml with every image stream off (same motion)."""
    text = open(os.path.join(ROOT, "scenarios", "demo.yaml")).read()
    for key in ("ultrasound_hz", "rgbd_hz", "video_hz"):
        text = re.sub(r"(\n  %s: )\S+" % key, r"\g<1>0", text)
    for key in ("frames", "video"):
        text = re.sub(r"(\n  %s: )true" % key, r"\g<1>false", text)
    path = os.path.join(out, "demo_no_images.yaml")
    open(path, "w").write(text)
    return path


def video_costs(log, out):
    rows = []
    for layout, size in [("scene", "320x240"), ("scene", "640x360"), ("scene", "1280x720"), ("scene", "1920x1080"),
                         ("console", "1280x720"), ("console", "1920x1080")]:
        mp4 = os.path.join(out, "video_%s_%s.mp4" % (layout, size))
        sh([os.path.join(BIN, "vhmmt"), "video", "-q", "--from-log", log, "--layout", layout, "--size", size,
            "--fps", "10", "--out", mp4])
        rows.append(dict(json.load(open(mp4 + ".json")), layout=layout, size=size))
    return rows


def measure(out):
    f = {"load_average": os.getloadavg(), "nproc": os.cpu_count(), "date": time.strftime("%Y-%m-%d")}
    f["physics"] = bench("bench_physics", out)["BM_PhysicsAndControlOneSecondInContact/min_time:2.000"]
    f["ik"] = bench("bench_ik", out)
    f["otg"] = bench("bench_otg", out, "BM_OtgTeleop")
    f["us"] = bench("bench_ultrasound", out, "BM_UltrasoundTransverse/256/384/(0|7)$")
    f["camera"] = bench("bench_camera", out, "BM_RgbdCapture/(320/240|640/480)/1")
    f["reslice"] = bench("bench_reslice", out, "BM_Reslice/(aligned|oblique|transverse)_256x384$")
    f["haptics"] = bench("bench_haptics", out, "BM_ProxyUpdateContact")
    f["reference"] = bench("bench_reference", out)["BM_MujocoStepScene"]
    f["demo"] = summary("scenarios/demo.yaml", out, "demo")
    f["demo_no_images"] = summary(no_images(out), out, "demo_no_images")
    f["teleop"] = summary("scenarios/teleop_demo.yaml", out, "teleop")
    sh([os.path.join(BIN, "vhmmt"), "tune", "-q", "--no-plot", "scenarios/tuning/drift.yaml", "--out", os.path.join(out, "drift")])
    f["drift"] = {r["name"] if "name" in r else r["case"]: r for r in json.load(open(os.path.join(out, "drift", "results.json")))}
    rc = subprocess.run([os.path.join(BIN, "vhmmt"), "check", "-q", "scenarios/regression", "--out", os.path.join(out, "check")],
                        cwd=ROOT, stdout=subprocess.DEVNULL).returncode
    chk = json.load(open(os.path.join(out, "check", "check.json")))
    f["check_failed"] = chk["cases_failed"] if rc in (0, 1) else -1
    f["check"] = {c["case"] + "/" + m["name"]: m["now"] for c in chk["cases"] for m in c["metrics"]}
    f["video"] = video_costs(os.path.join(out, "teleop", "run.lcm"), out)
    return f


def fmt_rows(f):
    c, ph, tel, d = f["check"], f["physics"], f["teleop"], f["drift"]
    ik = {k.split("/")[0]: v for k, v in f["ik"].items()}
    cam = {k.split("/")[1]: v for k, v in f["camera"].items()}
    rs = sorted(cpu_ms(v) * 1e3 for v in f["reslice"].values())
    hp = sorted(cpu_ms(v) * 1e3 for v in f["haptics"].values())
    dr = lambda case, key: d[case][key] * 1e3
    vid = ", ".join("%s %s %.0f" % (v["layout"], v["size"], v["render_ms_per_frame"]) for v in f["video"])
    enc = ", ".join("%s %.0f" % (v["size"], v["encode_ms_per_frame"]) for v in f["video"] if v["layout"] == "scene")
    run = "build/bin/vhmmt run"
    return [
        ("one MuJoCo step of the scene (the performance check's reference)", "%.2f us CPU" % (cpu_ms(f["reference"]) * 1e3),
         "`build/bin/bench_reference`"),
        ("physics + joint impedance control, 1 s simulated in contact", "%.1f us CPU per simulated ms (%.0fx real time)"
         % (ph["us_per_sim_ms"] * 1e6, ph["realtime_factor"]), "`build/bin/bench_physics`"),  # the counter is in s per simulated ms
        ("demo scenario end to end (10 s; Algorithm 1, US 10 Hz, RGB-D 2 Hz, video 10 Hz)",
         "%.1fx real time (%.1fx without images)" % (f["demo"]["realtime_factor"], f["demo_no_images"]["realtime_factor"]),
         "`%s scenarios/demo.yaml --out out/demo` (without images: every image rate 0)" % run),
        ("teleop demo (calibration, 2-pass sweep, 16 s teleoperation at 500 ms each way)",
         "%.1fx real time; preview NCC %.2f (blurred to anatomy scale; raw %.2f), coverage %.0f %%; hand-eye error %.2f mm / %.3f deg"
         % (tel["realtime_factor"], tel["preview_ncc_mean"], tel["preview_ncc_raw_mean"], 100 * tel["preview_coverage_mean"],
            tel["handeye_error_mm"], tel["handeye_error_deg"]), "`%s scenarios/teleop_demo.yaml --out out/teleop`" % run),
        ("IK, 10,000 random poses at 1e-5, seed near goal / mid-range",
         "%.0f %% / %.0f %%; median %.1f / %.1f us, mean %.1f / %.0f us (wall)"
         % (100 * ik["BM_IkNearSeed"]["success_rate"], 100 * ik["BM_IkMidRangeSeed"]["success_rate"], ik["BM_IkNearSeed"]["median_us"],
            ik["BM_IkMidRangeSeed"]["median_us"], ik["BM_IkNearSeed"]["mean_us"], ik["BM_IkMidRangeSeed"]["mean_us"]), "`build/bin/bench_ik`"),
        ("jerk-limited OTG, 7 DoF, one teleop cycle", "%.2f us CPU" % (cpu_ms(f["otg"]["BM_OtgTeleop"]) * 1e3), "`build/bin/bench_otg`"),
        ("circle tracking, 5 cm circle, 16 waypoints, free space (regression case)",
         "RMS %.2f mm, max %.2f mm" % (c["circle_tracking/tracking_rms_m"] * 1e3, c["circle_tracking/tracking_max_m"] * 1e3),
         "`build/bin/vhmmt check scenarios/regression --only circle_tracking`"),
        ("drift experiment: free-space tracking RMS, Cartesian / Alg. 1 K_e=10 / K_e=0",
         "%.2f / %.2f / %.2f mm; tangential RMS in contact %.1f / %.1f / %.1f mm; final drift %.1f / %.1f / %.1f mm"
         % tuple([dr(k, "tracking_rms_free_m") for k in ("cartesian", "alg1_Ke10", "alg1_Ke0")]
                 + [dr(k, "tracking_rms_tangential_m") for k in ("cartesian", "alg1_Ke10", "alg1_Ke0")]
                 + [dr(k, "final_drift_m") for k in ("cartesian", "alg1_Ke10", "alg1_Ke0")]),
         "`build/bin/vhmmt tune scenarios/tuning/drift.yaml --out out/drift`"),
        ("phantom stiffness from joint torques vs configured 6000 N/m (regression probe)",
         "%.0f N/m (%.1f-%.1f N at %.2f-%.2f mm)" % (c["stiffness_curve/stiffness_fit_n_per_m"], c["stiffness_curve/force_4mm_n"],
                                                   c["stiffness_curve/force_20mm_n"], c["stiffness_curve/indentation_4mm_mm"],
                                                   c["stiffness_curve/indentation_20mm_mm"]),
         "`build/bin/vhmmt probe stiffness_curve scenarios/regression/stiffness_curve/scenario.yaml`"),
        ("vessel eccentricity vs force, 0 / 5 / 15 / 25 N", " / ".join("%.2f" % c["eccentricity_force/eccentricity_%dN" % n] for n in (0, 5, 15, 25)),
         "`build/bin/vhmmt probe eccentricity_force scenarios/regression/eccentricity_force/scenario.yaml`"),
        ("hand-eye calibration from rendered ArUco views (16 poses)",
         "%.2f mm / %.3f deg" % (c["calibration_error/handeye_error_mm"], c["calibration_error/handeye_error_deg"]),
         "`build/bin/vhmmt check scenarios/regression --only calibration_error`"),
        ("link model, 500 ms +- 20 ms jitter, 5 % loss, 10,000 messages", "mean %.1f ms (%.1f-%.1f), loss %.2f %%"
         % (c["link_delays/delay_mean_ms"], c["link_delays/delay_min_ms"], c["link_delays/delay_max_ms"], 100 * c["link_delays/loss_fraction"]),
         "`build/bin/vhmmt probe link_delay scenarios/regression/link_delays/scenario.yaml`"),
        ("ultrasound frame 256x384 (every effect on / all off)", "%.2f / %.2f ms CPU"
         % (cpu_ms(f["us"]["BM_UltrasoundTransverse/256/384/0"]), cpu_ms(f["us"]["BM_UltrasoundTransverse/256/384/7"])),
         "`build/bin/bench_ultrasound`"),
        ("RGB-D frame 320x240 / 640x480 (llvmpipe)", "%.1f / %.1f ms CPU" % (cpu_ms(cam["320"]), cpu_ms(cam["640"])), "`build/bin/bench_camera`"),
        ("reslice 256x384 from the sweep volume", "%.2f-%.2f ms CPU" % (rs[0] / 1e3, rs[-1] / 1e3), "`build/bin/bench_reslice`"),
        ("haptic proxy update at 1e5 points", "%.1f us CPU (%.1f us wide neighbourhood)" % (hp[0], hp[-1]), "`build/bin/bench_haptics`"),
        ("video render cost per frame (ms, wall; scene = MuJoCo/OSMesa, console = ExpertConsole)", vid + "; H.264 encode " + enc,
         "`build/bin/vhmmt video --from-log out/teleop/run.lcm --layout LAYOUT --size WxH`"),
    ]


def table(f):
    lines = [BEGIN, "",
             "Measured by `tools/figures.sh` on %s (%d cores, load average %.1f while measured%s; CPU times are "
             "the steadier figures). Each command reproduces its row; the regression suite (`vhmmt check`) failed "
             "%d cases in the same run." % (f["date"], f["nproc"], f["load_average"][0],
                                            ": other work shared the machine" if f["load_average"][0] > 0.5 * f["nproc"] else "",
                                            f["check_failed"]),
             "", "| figure | value | command |", "|---|---|---|"]
    lines += ["| %s | %s | %s |" % r for r in fmt_rows(f)]
    return "\n".join(lines + ["", END])


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "figures"))
    ap.add_argument("--reuse", action="store_true", help="re-render the table from OUT/figures.json (no measuring)")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "figures.json")
    f = json.load(open(path)) if args.reuse else measure(args.out)
    json.dump(f, open(path, "w"), indent=1)
    readme = os.path.join(ROOT, "README.md")
    text = open(readme).read()
    if BEGIN not in text or END not in text:
        sys.exit("figures: README.md has no %s ... %s section" % (BEGIN, END))
    head, rest = text.split(BEGIN, 1)
    tmp = readme + ".tmp"
    open(tmp, "w").write(head + table(f) + rest.split(END, 1)[1])
    os.replace(tmp, readme)
    slim = {k: v for k, v in f.items() if k in ("date", "load_average", "check_failed", "check", "video")}
    json.dump(slim, open(os.path.join(ROOT, "docs", "figures.json"), "w"), indent=1)
    print("figures: README.md section and docs/figures.json written", file=sys.stderr)


if __name__ == "__main__":
    main()

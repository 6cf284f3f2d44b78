#!/usr/bin/env python3
"""Performance regression check (CI): each hot path's CPU time as a ratio to a reference measured
in the same run -- one MuJoCo step of the project's scene (bench/bench_reference.cpp) -- against
the committed ratios in bench/perf_ratios.json. A path fails if its ratio exceeds the committed
one by more than `fail_factor` (1.6: a 2x slowdown fails, the noise of a shared machine does not).

  tools/perf_check.py                      # run the benchmarks (short), compare, exit 1 on a slowdown
  tools/perf_check.py --update             # measure and rewrite the committed ratios
  tools/perf_check.py --from-json DIR      # compare Google Benchmark JSON files DIR/<binary>.json

The reference runs before and after each benchmark program; the ratio uses their mean, and every
time is the minimum over repetitions (robust against load spikes)."""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
UNIT_S = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}


def min_cpu_s(bench_json, name):
    """Minimum CPU time (s) over the repetitions of benchmark `name` in a Google Benchmark JSON."""
    times = [b["cpu_time"] * UNIT_S[b.get("time_unit", "ns")] for b in bench_json["benchmarks"]
             if b.get("run_name", b["name"]) == name and b.get("run_type", "iteration") == "iteration"
             and "error_occurred" not in b]
    if not times:
        raise SystemExit("perf_check: benchmark '%s' missing from the output" % name)
    return min(times)


def run_bench(bin_dir, binary, names, cfg, out_dir, tag):
    out = os.path.join(out_dir, "%s.%s.json" % (binary, tag))
    filt = "^(" + "|".join(re.escape(n) for n in names) + ")$"
    cmd = [os.path.join(bin_dir, binary), "--benchmark_filter=" + filt, "--benchmark_out=" + out,
           "--benchmark_out_format=json", "--benchmark_repetitions=%d" % cfg["repetitions"],
           "--benchmark_min_time=%g" % cfg["min_time_s"]]
    r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    if r.returncode != 0:
        sys.exit("perf_check: %s failed (exit %d):\n%s" % (" ".join(cmd), r.returncode, r.stderr))
    if not os.path.exists(out) or os.path.getsize(out) == 0:
        sys.exit("perf_check: %s wrote no results: no benchmark matches %s (renamed? see --benchmark_list_tests)\n%s"
                 % (binary, filt, r.stderr))
    with open(out) as f:
        return json.load(f)


def measure(args, cfg):
    """{(binary, name): ratio} from live runs, reference before and after each program."""
    ref = cfg["reference"]
    by_bin = {}
    for p in cfg["paths"]:
        by_bin.setdefault(p["binary"], []).append(p["benchmark"])
    ratios, ref_s = {}, []
    out_dir = args.out or tempfile.mkdtemp(prefix="vhmmt_perf_")
    os.makedirs(out_dir, exist_ok=True)
    for k, (binary, names) in enumerate(sorted(by_bin.items())):
        before = min_cpu_s(run_bench(args.bin, ref["binary"], [ref["benchmark"]], cfg, out_dir, "ref%da" % k), ref["benchmark"])
        j = run_bench(args.bin, binary, names, cfg, out_dir, "run")
        after = min_cpu_s(run_bench(args.bin, ref["binary"], [ref["benchmark"]], cfg, out_dir, "ref%db" % k), ref["benchmark"])
        r = 0.5 * (before + after)
        ref_s += [before, after]
        for n in names:
            ratios[(binary, n)] = min_cpu_s(j, n) / r
        print("perf_check: %-18s done (reference %.2f / %.2f us)" % (binary, before * 1e6, after * 1e6), file=sys.stderr)
    return ratios, min(ref_s)


def from_json(args, cfg):
    """{(binary, name): ratio} from files DIR/<binary>.json (one reference file for all)."""
    ref = cfg["reference"]
    load = lambda b: json.load(open(os.path.join(args.from_json, b + ".json")))
    r = min_cpu_s(load(ref["binary"]), ref["benchmark"])
    return {(p["binary"], p["benchmark"]): min_cpu_s(load(p["binary"]), p["benchmark"]) / r for p in cfg["paths"]}, r


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default=os.path.join(ROOT, "build", "bin"), help="folder of the bench_* programs")
    ap.add_argument("--ratios", default=os.path.join(ROOT, "bench", "perf_ratios.json"), help="committed ratios")
    ap.add_argument("--from-json", help="read DIR/<binary>.json instead of running the benchmarks")
    ap.add_argument("--out", help="keep the benchmark JSON output here (and write perf.json)")
    ap.add_argument("--update", action="store_true", help="rewrite the committed ratios with the measured ones")
    args = ap.parse_args()
    with open(args.ratios) as f:
        cfg = json.load(f)
    for key in ("reference", "paths", "fail_factor", "repetitions", "min_time_s"):
        if key not in cfg:
            sys.exit("perf_check: %s: key '%s' is required" % (args.ratios, key))
    ratios, ref_s = from_json(args, cfg) if args.from_json else measure(args, cfg)
    failed, rows = 0, []
    print("%-18s %-44s %10s %10s %7s  %s" % ("binary", "benchmark", "committed", "now", "factor", "pass"))
    for p in cfg["paths"]:
        now = ratios[(p["binary"], p["benchmark"])]
        ok = p.get("ratio") is not None and now <= p["ratio"] * cfg["fail_factor"]
        factor = now / p["ratio"] if p.get("ratio") else float("nan")
        failed += not ok
        rows.append({"binary": p["binary"], "benchmark": p["benchmark"], "committed": p.get("ratio"), "now": now,
                     "factor": factor, "pass": ok})
        print("%-18s %-44s %10.4g %10.4g %7.2f  %s" % (p["binary"], p["benchmark"], p.get("ratio") or float("nan"), now,
                                                    factor, "yes" if ok else "NO"))
    if args.out:
        with open(os.path.join(args.out, "perf.json"), "w") as f:
            json.dump({"reference_cpu_s": ref_s, "paths": rows}, f, indent=2)
    if args.update:
        for p in cfg["paths"]:
            p["ratio"] = float("%.4g" % ratios[(p["binary"], p["benchmark"])])
        tmp = args.ratios + ".tmp"
        with open(tmp, "w") as f:
            json.dump(cfg, f, indent=2)
            f.write("\n")
        os.replace(tmp, args.ratios)
        print("perf_check: updated %s" % args.ratios)
        return 0
    print("perf_check: %d of %d hot paths slower than %.1fx their committed ratio (reference %.2f us CPU)"
          % (failed, len(cfg["paths"]), cfg["fail_factor"], ref_s * 1e6))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

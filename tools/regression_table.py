#!/usr/bin/env python3
"""Rewrites the marked table in scenarios/regression/README.md from the cases' golden.json files
(case, what it runs, metric, golden, tolerance), so the documented tolerances cannot drift."""
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
BEGIN = "<!-- regression-table: written by tools/figures.sh from the golden.json files -->"
END = "<!-- /regression-table -->"


def tol(m):
    parts = []
    if m.get("abs_tol"):
        parts.append("%.3g" % m["abs_tol"])
    if m.get("rel_tol"):
        parts.append("%.3g %%" % (100 * m["rel_tol"]))
    return " + ".join(parts)


def table(suite):
    rows = ["| case | runs | metric (summary path) | golden | tolerance |", "|---|---|---|---|---|"]
    for g_path in sorted(suite.glob("*/golden.json")):
        g = json.loads(g_path.read_text())
        runs = "probe `%s`" % g["probe"] if "probe" in g else "`vhmmt run`"
        for i, m in enumerate(g["metrics"]):
            gold = "-" if m.get("golden") is None else "%.6g" % m["golden"]
            case = "`%s`: %s" % (g_path.parent.name, g.get("description", "")) if i == 0 else ""
            rows.append("| %s | %s | %s (`%s`) | %s | %s |" % (case, runs if i == 0 else "", m["name"],
                                                            m.get("path", m["name"]), gold, tol(m)))
    return "\n".join(rows)


def main():
    suite = ROOT / "scenarios" / "regression"
    readme = suite / "README.md"
    text = readme.read_text()
    if BEGIN not in text or END not in text:
        sys.exit("%s: markers %s ... %s missing" % (readme, BEGIN, END))
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    readme.write_text(head + BEGIN + "\n" + table(suite) + "\n" + END + tail)


if __name__ == "__main__":
    main()

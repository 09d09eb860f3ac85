#!/usr/bin/python3
"""Compares what egk read (its kernel CSV: one row per point, id,x,y,z,value,...) and its fit summary
(--json: points, tetrahedra) with what a test writer wrote: EXPECTED.csv (x,y,z,value of every point)
and, if given, COUNTS (lines "points N" and "tetrahedra T").
  reader_compare.py KERNELS.csv SUMMARY.json EXPECTED.csv [COUNTS]
Points are matched by their coordinates (bit for bit as printed with %.17g); values within 1e-12
(relative). Exit status 1 with the first difference."""
import csv
import json
import sys


def key(point):
    return tuple(repr(float(c)) for c in point)


def main():
    kernels_path, summary_path, expected_path = sys.argv[1:4]
    summary = json.load(open(summary_path))
    with open(kernels_path) as f:
        got_rows = list(csv.DictReader(f))
    with open(expected_path) as f:
        want_rows = list(csv.DictReader(f))
    got = {key((r["x"], r["y"], r["z"])): float(r["value"]) for r in got_rows}
    want = {key((r["x"], r["y"], r["z"])): float(r["value"]) for r in want_rows}
    problems = []
    if len(got_rows) != len(want_rows):
        problems.append(f"{len(got_rows)} kernels, the writer wrote {len(want_rows)} points")
    if summary["points"] != len(want_rows):
        problems.append(f"egk read {summary['points']} points, the writer wrote {len(want_rows)}")
    if len(sys.argv) > 4:
        counts = dict(line.split() for line in open(sys.argv[4]) if line.strip())
        if summary["points"] != int(counts["points"]):
            problems.append(f"points {summary['points']} != {counts['points']}")
        if summary["tetrahedra"] != int(counts["tetrahedra"]):
            problems.append(f"tetrahedra {summary['tetrahedra']} != {counts['tetrahedra']}")
        if summary["topology"] != "cells":
            problems.append(f"topology {summary['topology']}, not cells")
    for point, value in want.items():
        if point not in got:
            problems.append(f"no kernel at {point}")
        elif abs(got[point] - value) > 1e-12 * max(1.0, abs(value)):
            problems.append(f"value {got[point]!r} at {point}, the writer wrote {value!r}")
    if problems:
        print("\n".join(problems[:10]))
        return 1
    print(f"{len(want)} points, {summary['tetrahedra']} tetrahedra: as written")
    return 0


if __name__ == "__main__":
    sys.exit(main())

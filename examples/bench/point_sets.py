#!/usr/bin/python3
"""Compact kernels on scattered points: the point-set table of docs/evaluation.md.

Four kinds of point set, generated here with fixed seeds (uniform in the unit cube; six dense clusters,
sigma 0.03, in a sparse uniform background holding a fifth of the points; a layer dense near z = 0,
z = u^3; uniform with x stretched 100x), the wave field sin(4u) cos(3v) + w^2 in box units as values.
For each, `egk fit` with default flags, then:
  - the largest semi-axis against d8 (the distance to the 8th nearest neighbour, brute force up to
    20,000 points; above that the library's own count, egk_fit_stats.oversized);
  - how far each kernel's 0.25 ellipsoid leaves the points' bounding box, in median nearest-neighbour
    spacings (brute force, or the library's median_spacing above 20,000 points): the 99.9th percentile
    and the largest;
  - `egk eval --field wave --json`: RMS error at 100,000 held-out points inside the hull against linear
    interpolation in the same Delaunay tetrahedra, and eq. 10 S and the largest weight (N = 64);
  - `egk fit --no-compact` (the paper's guides) for comparison.

  examples/bench/point_sets.py [--egk build/bin/egk] [--sizes 5000,100000]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

KINDS = ("uniform", "clusters", "layer", "stretched")
BRUTE_FORCE_LIMIT = 20000


def make_points(kind, n, seed=7):
    rng = np.random.default_rng(seed)
    p = rng.random((n, 3))
    if kind == "clusters":
        centres = 0.15 + 0.7 * rng.random((6, 3))
        k = n - n // 5
        p[n // 5:] = centres[rng.integers(0, 6, k)] + 0.03 * rng.standard_normal((k, 3))
    elif kind == "layer":
        p[:, 2] = p[:, 2] ** 3
    elif kind == "stretched":
        p[:, 0] *= 100.0
    return p


def wave(p):
    lo, hi = p.min(0), p.max(0)
    u = (p - lo) / (hi - lo)
    return np.sin(4 * u[:, 0]) * np.cos(3 * u[:, 1]) + u[:, 2] ** 2


def neighbour_distances(p):
    """Brute force: distance to the nearest and to the 8th nearest other point."""
    sq = (p ** 2).sum(1)
    nearest, eighth = np.empty(len(p)), np.empty(len(p))
    for s in range(0, len(p), 1000):
        d2 = np.maximum(sq[s:s + 1000, None] + sq[None, :] - 2 * p[s:s + 1000] @ p.T, 0.0)
        part = np.sort(np.partition(d2, 8, axis=1)[:, :9], axis=1)  # column 0: the point itself
        nearest[s:s + 1000], eighth[s:s + 1000] = np.sqrt(part[:, 1]), np.sqrt(part[:, 8])
    return nearest, eighth


def read_kernels(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    k = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    col = {h: i for i, h in enumerate(header)}
    axes = k[:, [col["a"], col["b"], col["c"]]]
    rotation = k[:, [col[f"r{i}{j}"] for i in range(3) for j in range(3)]].reshape(-1, 3, 3)
    return k[:, [col["x"], col["y"], col["z"]]], axes, rotation


def exits(points, centres, axes, rotation, spacing):
    # The ellipsoid's half-width along world axis i: |row i of R diag(axes)|.
    half = np.sqrt(((rotation * axes[:, None, :]) ** 2).sum(2))
    lo, hi = points.min(0), points.max(0)
    beyond = np.maximum(np.maximum(lo - (centres - half), centres + half - hi), 0.0).max(1)
    return beyond / spacing


def run(command):
    return subprocess.run(command, check=True, capture_output=True, text=True).stdout


def row(egk, kind, n, work, compact):
    points = make_points(kind, n)
    data = os.path.join(work, f"{kind}_{n}.csv")
    if not os.path.exists(data):
        np.savetxt(data, np.column_stack([points, wave(points)]), delimiter=",", header="x,y,z,value",
                   comments="", fmt="%.17g")
    flags = [] if compact else ["--no-compact"]
    kernels = os.path.join(work, f"{kind}_{n}_{int(compact)}_kernels.csv")
    fit = json.loads(run([egk, "fit", data, "-o", kernels, "--json"] + flags))
    centres, axes, rotation = read_kernels(kernels)
    if n <= BRUTE_FORCE_LIMIT:
        nearest, eighth = neighbour_distances(points)
        spacing = np.sort(nearest)[n // 2]
        ratio = axes[:, 0] / eighth
        oversized, worst = int((ratio > 3.0).sum()), f"{ratio.max():.3g}"
    else:
        spacing, oversized, worst = fit["median_spacing"], fit["oversized"], "-"
    out = exits(points, centres, axes, rotation, spacing)
    ev = json.loads(run([egk, "eval", data, "--field", "wave", "--json"] + flags))
    rms = ev["rms_error"]
    return (f"| {kind} | {n:,} | {'default' if compact else '--no-compact'} | {oversized} | {worst} | "
            f"{np.quantile(out, 0.999):.3g} / {out.max():.3g} | {rms['ensemble']:.4g} | {rms['linear']:.4g} | "
            f"{rms['ensemble'] / rms['linear']:.2f}x | {ev['S']:.3f} | {ev['max_weight']:.2f} | "
            f"{fit['seconds']['total']:.2f} |")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--egk", default="build/bin/egk")
    parser.add_argument("--sizes", default="5000,100000")
    args = parser.parse_args()
    print("| point set | points | fit | kernels > 3 d8 | worst axis / d8 | exit beyond the box, spacings "
          "(99.9 % / max) | wave RMS | linear RMS | ratio | S | max weight | fit s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as work:
        for n in (int(s) for s in args.sizes.split(",")):
            for kind in KINDS:
                for compact in (True, False):
                    print(row(args.egk, kind, n, work, compact))
                    sys.stdout.flush()


if __name__ == "__main__":
    main()

#!/usr/bin/python3
"""The peers of egk on one task: Blunt Fin's 40,960 points carrying the analytic "wave" field,
resampled to the same N^3 grid over the points' box, timed and scored side by side.

Run by examples/bench/peers.sh after `egk_bench --mode peers` wrote OUT/points.bin, OUT/egk_density.bin,
OUT/inside.bin and its JSON line (OUT/egk.json). Uses VTK for Debian's python3 (python3-paraview) and python3-scipy, which belong
to /usr/bin/python3. Error: RMS and max of (interpolated - exact) over the grid points inside the mesh
(egk's inside test: the curvilinear grid's tetrahedra), the same points for every method.
"""
import json
import statistics
import sys
import time

import numpy as np

out = sys.argv[1]
repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 3
meta = json.load(open(f"{out}/egk.json"))
dims = meta["dims"]
origin, spacing = np.array(meta["origin"]), np.array(meta["spacing"])
lo, hi = np.array(meta["box_lo"]), np.array(meta["box_hi"])
points = np.fromfile(f"{out}/points.bin").reshape(-1, 4)
xyz, f = points[:, :3].copy(), points[:, 3].copy()
total = dims[0] * dims[1] * dims[2]
inside = np.fromfile(f"{out}/inside.bin") != 0.0
# grid points, i fastest
k, j, i = np.meshgrid(np.arange(dims[2]), np.arange(dims[1]), np.arange(dims[0]), indexing="ij")
grid = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1) * spacing + origin


def wave(p):
    u = (p - lo) / (hi - lo)
    return np.sin(2.0 * np.pi * (u[:, 0] + 0.5 * u[:, 1])) * np.cos(np.pi * u[:, 2])


exact = wave(grid)


def score(values):
    error = values[inside] - exact[inside]
    bad = ~np.isfinite(error)
    error[bad] = exact[inside][bad]  # a method that gives nothing (NaN) there is charged the whole value
    return float(np.sqrt(np.mean(error ** 2))), float(np.max(np.abs(error)))


def timed(run):
    """Median of `repeats` runs; a method slower than 60 s is run once."""
    seconds, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = run()
        seconds.append(time.perf_counter() - start)
        if seconds[-1] > 60.0:
            break
    return statistics.median(seconds), result


rows = []
egk_density = np.fromfile(f"{out}/egk_density.bin")
egk_seconds = meta["seconds_fit"] + meta["seconds_resample"]
rows.append(("egk (fit + resample, default pipeline, %d threads)" % meta["threads"], egk_seconds, *score(egk_density)))

import vtk  # noqa: E402
from vtk.util import numpy_support  # noqa: E402

source = vtk.vtkPolyData()
vtk_points = vtk.vtkPoints()
vtk_points.SetData(numpy_support.numpy_to_vtk(xyz, deep=True))
source.SetPoints(vtk_points)
array = numpy_support.numpy_to_vtk(f, deep=True)
array.SetName("f")
source.GetPointData().AddArray(array)
target = vtk.vtkImageData()
target.SetDimensions(*dims)
target.SetOrigin(*origin)
target.SetSpacing(*spacing)
# The typical spacing: median distance to the nearest other point.
locator = vtk.vtkStaticPointLocator()
locator.SetDataSet(source)
locator.BuildLocator()
ids = vtk.vtkIdList()
nearest = []
for p in range(0, len(xyz), 7):
    locator.FindClosestNPoints(2, xyz[p], ids)
    nearest.append(np.linalg.norm(xyz[ids.GetId(1)] - xyz[p]))
h = float(np.median(nearest))


def vtk_run(make_filter):
    def run():
        point_locator = vtk.vtkStaticPointLocator()  # built inside the timed run, as egk builds its mesh
        interpolator = make_filter()
        interpolator.SetInputData(target)
        interpolator.SetSourceData(source)
        interpolator.SetLocator(point_locator)
        interpolator.Update()
        values = interpolator.GetOutput().GetPointData().GetArray("f")
        return numpy_support.vtk_to_numpy(values).astype(float)
    return run


def point_interpolator(kernel):
    def make():
        interpolator = vtk.vtkPointInterpolator()
        interpolator.SetKernel(kernel)
        interpolator.SetNullPointsStrategyToNullValue()
        interpolator.SetNullValue(float("nan"))
        return interpolator
    return make


gaussian = vtk.vtkGaussianKernel()
gaussian.SetKernelFootprintToNClosest()
gaussian.SetNumberOfPoints(8)
gaussian.SetSharpness(2.0)
ellipsoidal = vtk.vtkEllipsoidalGaussianKernel()
ellipsoidal.SetKernelFootprintToNClosest()
ellipsoidal.SetNumberOfPoints(8)
ellipsoidal.SetSharpness(2.0)
ellipsoidal.UseNormalsOff()  # the points carry no normals
ellipsoidal.UseScalarsOff()


def sph():
    interpolator = vtk.vtkSPHInterpolator()
    kernel = vtk.vtkSPHQuinticKernel()
    kernel.SetSpatialStep(h)
    interpolator.SetKernel(kernel)
    interpolator.SetNullPointsStrategyToNullValue()
    interpolator.SetNullValue(float("nan"))
    return interpolator


for name, run in [
    ("VTK vtkPointInterpolator + vtkGaussianKernel (8 closest, sharpness 2)", vtk_run(point_interpolator(gaussian))),
    ("VTK vtkPointInterpolator + vtkEllipsoidalGaussianKernel (8 closest)", vtk_run(point_interpolator(ellipsoidal))),
    ("VTK vtkSPHInterpolator (quintic kernel, spatial step h)", vtk_run(sph)),
]:
    seconds, values = timed(run)
    rows.append((name, seconds, *score(values)))
    print(f"{name}: {seconds:.3f} s, RMS {rows[-1][2]:.4f}", file=sys.stderr)

from scipy.interpolate import LinearNDInterpolator  # noqa: E402


def scipy_run():
    # Queried at the inside grid points only: on all grid points (most outside the convex hull) SciPy 1.10
    # did not finish in 10 minutes here.
    values = np.full(total, np.nan)
    values[inside] = LinearNDInterpolator(xyz, f)(grid[inside])
    return values


# SciPy takes minutes per run; EGK_PEERS_SKIP_SCIPY=1 leaves its row out (e.g. to re-time egk and VTK).
import os  # noqa: E402

if os.environ.get("EGK_PEERS_SKIP_SCIPY") != "1":
    seconds, values = timed(scipy_run)
    rows.append(("SciPy LinearNDInterpolator (Delaunay, linear; inside points only)", seconds, *score(values)))

print(f"Blunt Fin, {len(xyz)} points, wave field, {dims[0]}x{dims[1]}x{dims[2]} grid, {int(inside.sum())} grid "
      f"points inside the mesh; typical spacing h = {h:.4g}; median of {repeats} runs")
print()
print("| method | median s | egk faster by | RMS error | max error |")
print("|---|---|---|---|---|")
for name, seconds, rms, worst in rows:
    print(f"| {name} | {seconds:.3f} | {seconds / egk_seconds:.1f}x | {rms:.4f} | {worst:.3f} |")

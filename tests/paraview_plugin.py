# Run by tests/paraview_plugin_check.sh: xvfb-run pvbatch tests/paraview_plugin.py PLUGIN.xml PACKAGE_FOLDER \
#     XYZ Q KERNELS.csv OUT_DIR
# ParaView loads the egk plugin as a user does (LoadPlugin), builds Blunt Fin as a vtkStructuredGrid with its
# density (read here with numpy), applies its two filters and checks:
#   - "Elliptical Gaussian Kernels": one point per input point at the kernel centres of the CLI's kernel CSV for the same input,
#     with the semi-axes' largest as `size`, and `kernel` tensors whose eigenvalues are the semi-axes;
#   - "Elliptical Gaussian Kernels (resampled)": an image of Resolution^3 points whose density lies in the values' range;
#   - an unstructured grid (ParaView's Tetrahedralize of the same grid) fits too, one kernel per point;
#   - a render of the kernels shows them (pixels other than the background).
import os
import sys

import numpy as np
from paraview import servermanager
from paraview.simple import (
    CreateView,
    LoadPlugin,
    SaveScreenshot,
    Show,
    Tetrahedralize,
    TrivialProducer,
    UpdatePipeline,
)
from vtkmodules.util import numpy_support
from vtkmodules.vtkCommonCore import vtkPoints
from vtkmodules.vtkCommonDataModel import vtkStructuredGrid
from vtkmodules.vtkIOImage import vtkPNGReader

plugin, package, xyz, q, csv_path, out = sys.argv[1:7]
failed = 0


def check(ok, what):
    global failed
    print(("ok: " if ok else "FAIL: ") + what, flush=True)
    failed += 0 if ok else 1


def plot3d_grid(xyz_path, q_path):
    """Blunt Fin (PLOT3D whole, single grid, float32; big endian as NASA wrote it, or little) as a
    vtkStructuredGrid with the q file's density."""
    order = ">" if np.fromfile(xyz_path, dtype=">i4", count=1)[0] < 100000 else "<"
    header = np.fromfile(xyz_path, dtype=order + "i4", count=3)
    n = int(np.prod(header))
    coordinates = np.fromfile(xyz_path, dtype=order + "f4", count=3 * n, offset=12).reshape(3, n)
    qheader = np.fromfile(q_path, dtype=order + "i4", count=3)
    assert (qheader == header).all(), (qheader, header)
    density = np.fromfile(q_path, dtype=order + "f4", count=n, offset=12 + 16)  # after fsmach, alpha, re, time
    grid = vtkStructuredGrid()
    grid.SetDimensions(*[int(d) for d in header])
    points = vtkPoints()
    points.SetData(numpy_support.numpy_to_vtk(np.ascontiguousarray(coordinates.T.astype(np.float64)), deep=1))
    grid.SetPoints(points)
    values = numpy_support.numpy_to_vtk(density.astype(np.float64), deep=1)
    values.SetName("density")
    grid.GetPointData().SetScalars(values)
    return grid, n


LoadPlugin(plugin, ns=globals())  # defines EllipticalGaussianKernels here, as in the Python shell
grid, n = plot3d_grid(xyz, q)
bf_grid_source = TrivialProducer()
bf_grid_source.GetClientSideObject().SetOutput(grid)
kernels = EllipticalGaussianKernels(Input=bf_grid_source)
kernels.PackageFolder = package
UpdatePipeline(proxy=kernels)
ensemble = kernels.GetClientSideObject().GetOutputDataObject(0)
resampled = EllipticalGaussianKernelsResampled(Input=bf_grid_source)
resampled.PackageFolder = package
resampled.Resolution = 32
UpdatePipeline(proxy=resampled)
image = resampled.GetClientSideObject().GetOutputDataObject(0)

# The CLI's kernels for the same input (csv: id, x, y, z, value, a, b, c, ...).
rows = np.loadtxt(csv_path, delimiter=",", skiprows=1)
check(ensemble.GetNumberOfPoints() == n == len(rows), f"port 0 has {ensemble.GetNumberOfPoints()} points for {n} input points")
centres = numpy_support.vtk_to_numpy(ensemble.GetPoints().GetData())
scale = np.abs(rows[:, 1:4]).max()
check(np.abs(centres - rows[:, 1:4]).max() <= 1e-12 * scale, "centres = the CLI's kernel centres")
size = numpy_support.vtk_to_numpy(ensemble.GetPointData().GetArray("size"))
check(np.abs(size - rows[:, 5:8].max(axis=1)).max() <= 1e-12 * rows[:, 5:8].max(), "size = the largest semi-axis")
tensors = numpy_support.vtk_to_numpy(ensemble.GetPointData().GetArray("kernel")).reshape(-1, 3, 3)
eigen = np.sort(np.linalg.eigvalsh(tensors[::97]), axis=1)[:, ::-1]
check(np.abs(eigen - rows[::97, 5:8]).max() <= 1e-9 * rows[:, 5:8].max(), "kernel tensor eigenvalues = semi-axes")
for name in ("value", "amplitude", "coefficient", "gradient"):
    check(ensemble.GetPointData().GetArray(name) is not None, f"port 0 has the array {name}")

check(image.IsA("vtkImageData") and tuple(image.GetDimensions()) == (32, 32, 32),
      f"the resampled filter gives a 32^3 image: {image.GetClassName()} {image.GetDimensions()}")
density = numpy_support.vtk_to_numpy(image.GetPointData().GetArray("density"))
inside = numpy_support.vtk_to_numpy(image.GetPointData().GetArray("inside")) > 0.5
values = numpy_support.vtk_to_numpy(grid.GetPointData().GetArray("density"))
spread = values.max() - values.min()
check(inside.sum() > 0 and np.isfinite(density).all(), f"{inside.sum()} image points inside the mesh")
check(density[inside].min() >= values.min() - 0.05 * spread and density[inside].max() <= values.max() + 0.05 * spread,
      "resampled density within the values' range")

tets = Tetrahedralize(Input=bf_grid_source)
unstructured = EllipticalGaussianKernels(Input=tets)
unstructured.PackageFolder = package
UpdatePipeline(proxy=unstructured)
points = unstructured.GetClientSideObject().GetOutputDataObject(0).GetNumberOfPoints()
check(points == n, f"the tetrahedralized grid gives {points} kernels")

# A point cloud (poly data of vertices with a scalar): egk triangulates the points itself.
from vtkmodules.vtkCommonDataModel import vtkPolyData  # noqa: E402

rng = np.random.default_rng(7)
cloud_points = rng.random((500, 3))
cloud = vtkPolyData()
cloud_vtk_points = vtkPoints()
cloud_vtk_points.SetData(numpy_support.numpy_to_vtk(cloud_points, deep=1))
cloud.SetPoints(cloud_vtk_points)
cloud_values = numpy_support.numpy_to_vtk(np.sin(3 * cloud_points[:, 0]), deep=1)
cloud_values.SetName("wave")
cloud.GetPointData().AddArray(cloud_values)
cloud_source = TrivialProducer()
cloud_source.GetClientSideObject().SetOutput(cloud)
cloud_kernels = EllipticalGaussianKernels(Input=cloud_source)
cloud_kernels.PackageFolder = package
cloud_kernels.ScalarArray = "wave"
UpdatePipeline(proxy=cloud_kernels)
cloud_out = cloud_kernels.GetClientSideObject().GetOutputDataObject(0)
cloud_got = numpy_support.vtk_to_numpy(cloud_out.GetPointData().GetArray("value"))
check(cloud_out.GetNumberOfPoints() == 500 and np.abs(cloud_got - np.sin(3 * cloud_points[:, 0])).max() == 0,
      f"a point cloud of 500 points gives {cloud_out.GetNumberOfPoints()} kernels with its values")

view = CreateView("RenderView")
view.ViewSize = [320, 240]
view.UseColorPaletteForBackground = 0
view.Background = [0, 0, 0]
view.OrientationAxesVisibility = 0
display = Show(resampled, view)
display.SetRepresentationType("Outline")
display = Show(kernels, view)
display.ColorArrayName = ["POINTS", "value"]
view.ResetCamera()
png = out + "/paraview_plugin.png"
SaveScreenshot(png, view, ImageResolution=[320, 240])
reader = vtkPNGReader()
reader.SetFileName(png)
reader.Update()
pixels = numpy_support.vtk_to_numpy(reader.GetOutput().GetPointData().GetScalars())
lit = int((pixels[:, :3].max(axis=1) > 10).sum())
check(lit > 0.05 * len(pixels), f"the render shows the kernels: {lit} of {len(pixels)} pixels")
print(f"paraview_plugin: {0 if failed else 1} passed, {failed} failed", flush=True)
# os._exit, not sys.exit: pvbatch 5.11 fails on an X error (GLXBadContext) while closing the display
# after SystemExit (as in tests/paraview_check.py).
os._exit(1 if failed else 0)

# The script of the ParaView plugin's two filters (ParaView 5.11; the build embeds it in
# egk_paraview_plugin.xml, which Tools > Manage Plugins > Load New or LoadPlugin loads):
#   "Elliptical Gaussian Kernels": a structured grid, an unstructured grid, image or rectilinear data or a
#     point cloud (poly data) with a point scalar in; one kernel per point, fitted by the egk Python
#     package, out as points with the arrays value, amplitude, coefficient, gradient, kernel (the tensor
#     R diag(a, b, c) R^T: Tensor Glyph at Scale Factor 2 draws the ellipsoids) and size (the largest
#     semi-axis: Point Gaussian's scale array), as egk's vtu/vtk exporters write them;
#   "Elliptical Gaussian Kernels (resampled)": the same fit, out as the field resampled on an image
#     (egk_evaluate): density, weight and inside.
# The filters are vtkPythonProgrammableFilter proxies with this script, not VTKPythonAlgorithmBase
# classes: Debian's ParaView 5.11 cannot load decorated Python plugins under Python 3.11 (its
# paraview.detail.pythonalgorithm imports inspect.getargspec, which Python 3.11 removed). The filters'
# properties arrive as the script's globals (ScalarArray, Method, Ghosts, Resolution, PackageFolder).
# The egk package must be importable by ParaView's Python (cmake --install, PYTHONPATH, or the
# PackageFolder property): docs/paraview.md.
import sys

import numpy as np
from vtkmodules.util import numpy_support
from vtkmodules.vtkCommonDataModel import (
    vtkCellArray,
    vtkDataSet,
    vtkImageData,
    vtkPointSet,
    vtkPolyData,
    vtkStructuredGrid,
    vtkUnstructuredGrid,
)
from vtkmodules.vtkFiltersGeneral import vtkDataSetTriangleFilter

METHODS = ("default", "lm", "praxis", "pca", "isotropic")


def import_egk(folder):
    if folder and folder not in sys.path:
        sys.path.insert(0, folder)
    import egk  # noqa: E402  (found only at run time)

    return egk


def points_of(dataset):
    """(n, 3) float64 points of any vtkDataSet."""
    if isinstance(dataset, vtkPointSet) and dataset.GetPoints() is not None:
        return numpy_support.vtk_to_numpy(dataset.GetPoints().GetData()).astype(np.float64)
    return np.array([dataset.GetPoint(i) for i in range(dataset.GetNumberOfPoints())], dtype=np.float64)


def scalars_of(dataset, name):
    """The point array `name` (first component), else the active scalars, else the first point array."""
    data = dataset.GetPointData()
    array = data.GetArray(name) if name else None
    if name and array is None:
        raise ValueError(f"the input has no point array '{name}'")
    if array is None:
        array = data.GetScalars()
    if array is None and data.GetNumberOfArrays() > 0:
        array = data.GetArray(0)
    if array is None:
        return None, ""
    values = numpy_support.vtk_to_numpy(array).astype(np.float64)
    return (values if values.ndim == 1 else values[:, 0]), array.GetName() or ""


def tetrahedra_of(dataset):
    """An unstructured grid's volume cells as (m, 4) tetrahedra (VTK's own split), or None."""
    split = vtkDataSetTriangleFilter()
    split.TetrahedraOnlyOn()
    split.SetInputData(dataset)
    split.Update()
    tets = split.GetOutput()
    if tets.GetNumberOfPoints() != dataset.GetNumberOfPoints():
        raise ValueError("VTK's tetrahedra split added points; give the filter a tetrahedral mesh")
    if tets.GetNumberOfCells() == 0:
        return None
    connectivity = numpy_support.vtk_to_numpy(tets.GetCells().GetConnectivityArray())
    return connectivity.astype(np.int64).reshape(-1, 4)


def fit_input(egk, dataset, array_name, options):
    points = points_of(dataset)
    values, _ = scalars_of(dataset, array_name)
    cells = dims = None
    if isinstance(dataset, (vtkStructuredGrid, vtkImageData)) or dataset.IsA("vtkRectilinearGrid"):
        dims = [0, 0, 0]
        dataset.GetDimensions(dims)  # VTK's point order is i fastest, as egk's structured grids
    elif isinstance(dataset, vtkUnstructuredGrid):
        cells = tetrahedra_of(dataset)
    return egk.fit(points, values=values, cells=cells, dims=dims, **options)


def kernel_points(ensemble):
    """The ensemble as vtkPolyData: one vertex per kernel and the egk vtk exporter's arrays."""
    centers, axes, rotations = ensemble.centers, ensemble.axes, ensemble.rotations
    output = vtkPolyData()
    points = numpy_support.numpy_to_vtk(centers, deep=1)
    from vtkmodules.vtkCommonCore import vtkPoints

    vtk_points = vtkPoints()
    vtk_points.SetData(points)
    output.SetPoints(vtk_points)
    vertices = vtkCellArray()
    count = len(centers)
    offsets = numpy_support.numpy_to_vtkIdTypeArray(np.arange(count + 1, dtype=np.int64), deep=1)
    connectivity = numpy_support.numpy_to_vtkIdTypeArray(np.arange(count, dtype=np.int64), deep=1)
    vertices.SetData(offsets, connectivity)
    output.SetVerts(vertices)
    # kernel = R diag(a, b, c) R^T maps the unit sphere onto the 0.25 iso-ellipsoid
    tensors = np.einsum("kij,kj,klj->kil", rotations, axes, rotations).reshape(count, 9)
    arrays = {
        "value": ensemble.values,
        "amplitude": ensemble.amplitudes,
        "coefficient": ensemble.coefficients,
        "gradient": ensemble.gradients,
        "kernel": tensors,
        "size": axes.max(axis=1),
    }
    for name, array in arrays.items():
        vtk_array = numpy_support.numpy_to_vtk(np.ascontiguousarray(array), deep=1)
        vtk_array.SetName(name)
        output.GetPointData().AddArray(vtk_array)
    output.GetPointData().SetActiveScalars("value")
    output.GetPointData().SetActiveTensors("kernel")
    return output


def resampled_image(ensemble, resolution):
    volume = ensemble.evaluate(grid=resolution, fields=["density", "weight", "inside"])
    image = vtkImageData()
    image.SetDimensions(*volume.dims)
    image.SetOrigin(*volume.origin)
    image.SetSpacing(*volume.spacing)
    for name in ("density", "weight", "inside"):
        # VTK's image point order is i fastest: the [i, j, k] array flattened in Fortran order
        vtk_array = numpy_support.numpy_to_vtk(np.ravel(volume[name], order="F"), deep=1)
        vtk_array.SetName(name)
        image.GetPointData().AddArray(vtk_array)
    image.GetPointData().SetActiveScalars("density")
    return image


def fit_for_filter(dataset, scalar_array, method, ghosts, package_folder):
    egk = import_egk(package_folder)
    options = {"ghosts": bool(ghosts)}
    if METHODS[method] != "default":
        options["method"] = METHODS[method]
    return fit_input(egk, dataset, scalar_array, options)


def whole_extent(algorithm, resolution):
    """RequestInformation of the resampled filter: the image's extent (its origin and spacing follow the
    data, set with the image in RequestData)."""
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline

    info = algorithm.GetOutputInformation(0)
    info.Set(vtkStreamingDemandDrivenPipeline.WHOLE_EXTENT(), 0, resolution - 1, 0, resolution - 1, 0, resolution - 1)


def request_data(algorithm, resampled, scalar_array, method, ghosts, resolution, package_folder):
    ensemble = fit_for_filter(algorithm.GetInput(), scalar_array, method, ghosts, package_folder)
    made = resampled_image(ensemble, resolution) if resampled else kernel_points(ensemble)
    algorithm.GetOutput().ShallowCopy(made)

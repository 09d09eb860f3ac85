#!/usr/bin/python3
"""Multi-block PLOT3D and legacy VTK cells / cell data through the egk program.

readers_plot3d.py CASE EGK DATA_DIR TMP_DIR. The files are written here (numpy; VTK's own
vtkUnstructuredGridWriter for the VTK cases) and every expectation is computed here from what was
written, independently of egk. Exit 77 = skipped (the Blunt Fin data or python3-vtk is missing)."""
import json
import os
import subprocess
import sys

import numpy as np

CASE, EGK, DATA, TMP = sys.argv[1:5]
os.makedirs(TMP, exist_ok=True)


def path(name):
    return os.path.join(TMP, name)


def egk(*args):
    run = subprocess.run([EGK, *map(str, args)], capture_output=True, text=True)
    if run.returncode != 0:
        sys.exit(f"egk {' '.join(map(str, args))} failed ({run.returncode}):\n{run.stdout}{run.stderr}")
    return run.stdout


def fit_json(*args):
    return json.loads(egk("fit", *args, "--json"))


def kernels(csv):
    """The kernel CSV as a dict of columns."""
    with open(csv) as f:
        header = f.readline().strip().split(",")
    table = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    return {name: table[:, k] for k, name in enumerate(header)}


def check(condition, message):
    if not condition:
        sys.exit("FAIL: " + message)
    print("ok:", message)


# ---- PLOT3D writers -----------------------------------------------------------------------------


def blunt_fin():
    """Blunt Fin's grid (x, y, z arrays of shape (nz, ny, nx)) and q file (4 reals, 5 arrays)."""
    xyz_path, q_path = os.path.join(DATA, "bluntfinxyz.bin"), os.path.join(DATA, "bluntfinq.bin")
    if not (os.path.exists(xyz_path) and os.path.exists(q_path)):
        print("skipped: no Blunt Fin data in", DATA)
        sys.exit(77)
    nx, ny, nz = np.fromfile(xyz_path, ">i4", 3)
    n = nx * ny * nz
    xyz = np.fromfile(xyz_path, ">f4", 3 * n, offset=12).reshape(3, nz, ny, nx)
    q = np.fromfile(q_path, ">f4", 4 + 5 * n, offset=12)
    return xyz_path, q_path, xyz, q[:4], q[4:].reshape(5, nz, ny, nx)


def record(body, endian):
    """A Fortran unformatted sequential record: its byte count before and after."""
    marker = np.array([len(body)], endian + "i4").tobytes()
    return marker + body + marker


def write_plot3d(name, blocks, endian, real, fortran, counted=True, iblank=None):
    """blocks: arrays of shape (3, nz, ny, nx); iblank: per block an int array (nz, ny, nx) or None."""
    ints = lambda values: np.array(values, endian + "i4").tobytes()
    reals = lambda a: np.ascontiguousarray(a, endian + real).tobytes()
    dims = ints([d for b in blocks for d in (b.shape[3], b.shape[2], b.shape[1])])
    bodies = []
    for k, b in enumerate(blocks):
        body = reals(b)
        if iblank is not None:
            body += ints(iblank[k].ravel())
        bodies.append(body)
    frame = (lambda body: record(body, endian)) if fortran else (lambda body: body)
    out = (frame(ints([len(blocks)])) if counted else b"") + frame(dims) + b"".join(map(frame, bodies))
    with open(path(name), "wb") as f:
        f.write(out)
    return path(name)


def write_q(name, blocks, scalars, endian, real, fortran, counted=True):
    """blocks: q arrays of shape (5, nz, ny, nx); scalars: fsmach, alpha, re, time."""
    ints = lambda values: np.array(values, endian + "i4").tobytes()
    reals = lambda a: np.ascontiguousarray(a, endian + real).tobytes()
    dims = ints([d for b in blocks for d in (b.shape[3], b.shape[2], b.shape[1])])
    if fortran:
        out = (record(ints([len(blocks)]), endian) if counted else b"") + record(dims, endian)
        for b in blocks:
            out += record(reals(scalars), endian) + record(reals(b), endian)
    else:
        out = (ints([len(blocks)]) if counted else b"") + dims
        for b in blocks:
            out += reals(scalars) + reals(b)
    with open(path(name), "wb") as f:
        f.write(out)
    return path(name)


def same_bytes(a, b):
    with open(a, "rb") as fa, open(b, "rb") as fb:
        return fa.read() == fb.read()


def case_plot3d_one_block():
    """One block with a block count, whole and Fortran records, both byte orders: bit-identical kernels."""
    xyz_path, q_path, xyz, scalars, q = blunt_fin()
    egk("fit", xyz_path, "--q", q_path, "-o", path("original.csv"))
    variants = [(">", "f4", False), ("<", "f4", False), (">", "f4", True), ("<", "f4", True), ("<", "f8", True)]
    for endian, real, fortran in variants:
        label = f"{'Fortran' if fortran else 'whole'} {'big' if endian == '>' else 'little'}-endian {real}"
        tag = f"{'fortran' if fortran else 'whole'}_{'be' if endian == '>' else 'le'}_{real}"
        grid = write_plot3d(f"one_{tag}.xyz", [xyz], endian, real, fortran)
        solution = write_q(f"one_{tag}.q", [q], scalars, endian, real, fortran)
        stats = fit_json(grid, "--q", solution, "-o", path(f"one_{tag}.csv"))
        check(same_bytes(path("original.csv"), path(f"one_{tag}.csv")),
              f"1 block, count 1, {label}: kernels bit-identical to the original's "
              f"({stat(stats, 'points')} points)")
    # a Fortran file without the block-count record
    grid = write_plot3d("one_nocount.xyz", [xyz], ">", "f4", True, counted=False)
    solution = write_q("one_nocount.q", [q], scalars, ">", "f4", True, counted=False)
    egk("fit", grid, "--q", solution, "-o", path("one_nocount.csv"))
    check(same_bytes(path("original.csv"), path("one_nocount.csv")),
          "1 block, Fortran records without a count record: kernels bit-identical")


def stat(stats, name):
    return stats["stats"][name] if "stats" in stats else stats[name]


def case_plot3d_two_blocks():
    """Blunt Fin split along k into 2 blocks sharing the plane k = 15."""
    _, _, xyz, scalars, q = blunt_fin()
    _, nz, ny, nx = xyz.shape
    cells = (nx - 1) * (ny - 1) * (nz - 1)
    blocks, qblocks = [xyz[:, :16], xyz[:, 15:]], [q[:, :16], q[:, 15:]]
    for endian, real, fortran in [("<", "f8", False), (">", "f4", True)]:
        tag = f"{'fortran' if fortran else 'whole'}_{'be' if endian == '>' else 'le'}_{real}"
        grid = write_plot3d(f"two_{tag}.xyz", blocks, endian, real, fortran)
        solution = write_q(f"two_{tag}.q", qblocks, scalars, endian, real, fortran)
        csv = path(f"two_{tag}.csv")
        stats = fit_json(grid, "--q", solution, "--variable", "energy", "-o", csv)
        k = kernels(csv)
        check(len(k["x"]) == nx * ny * nz, f"2 blocks ({tag}): {len(k['x'])} kernels = the original's "
              f"{nx * ny * nz} points (the shared plane once)")
        check(stat(stats, "tetrahedra") == 5 * cells,
              f"2 blocks ({tag}): {stat(stats, 'tetrahedra')} tetrahedra = 5 x {cells} cells")
        # block 1's points in order, then block 2's without its first plane, each with its energy
        expected = np.concatenate([blocks[0].reshape(3, -1), blocks[1][:, 1:].reshape(3, -1)], axis=1)
        energy = np.concatenate([qblocks[0][4].ravel(), qblocks[1][4, 1:].ravel()])
        centres = np.stack([k["x"], k["y"], k["z"]])
        check(np.array_equal(centres, expected.astype(np.float64)), f"2 blocks ({tag}): kernel centres")
        check(np.array_equal(k["value"], energy.astype(np.float64)), f"2 blocks ({tag}): kernel values")


def case_plot3d_iblank():
    """Blunt Fin with IBLANK zeros: blanked points get no kernel, cells with a blanked corner are left out."""
    _, _, xyz, scalars, q = blunt_fin()
    _, nz, ny, nx = xyz.shape
    iblank = np.ones((nz, ny, nx), np.int32)
    iblank[10:14, 5:9, 20:26] = 0  # a hole inside the grid (away from its collapsed edge at k = 0)
    iblank[20, 3, 7] = 0
    iblank[25, 10, 30] = -1  # a fringe point (IBLANK < 0) is kept
    grid = write_plot3d("blank.xyz", [xyz], ">", "f4", False, iblank=[iblank])
    solution = write_q("blank.q", [q], scalars, ">", "f4", False)
    csv = path("blank.csv")
    stats = fit_json(grid, "--q", solution, "--topology", "cells", "-o", csv)
    k = kernels(csv)
    kept = iblank.ravel() != 0
    check(len(k["x"]) == kept.sum(), f"IBLANK: {len(k['x'])} kernels = {kept.sum()} unblanked points")
    centres = np.stack([k["x"], k["y"], k["z"]])
    check(np.array_equal(centres, xyz.reshape(3, -1)[:, kept].astype(np.float64)),
          "IBLANK: the kernels are the unblanked points, in order")
    check(np.array_equal(k["value"], q[0].ravel()[kept].astype(np.float64)), "IBLANK: their densities")
    corner_blanked = np.zeros((nz - 1, ny - 1, nx - 1), bool)
    for dk in (0, 1):
        for dj in (0, 1):
            for di in (0, 1):
                corner_blanked |= iblank[dk:nz - 1 + dk, dj:ny - 1 + dj, di:nx - 1 + di] == 0
    cells = int((~corner_blanked).sum())
    check(stat(stats, "tetrahedra") == 5 * cells,
          f"IBLANK: {stat(stats, 'tetrahedra')} tetrahedra = 5 x {cells} cells without a blanked corner")


# ---- legacy VTK -----------------------------------------------------------------------------------


def vtk_module():
    try:
        import vtk  # noqa: F401
        from vtkmodules.util import numpy_support  # noqa: F401
    except ImportError:
        print("skipped: python3-vtk9 is not installed")
        sys.exit(77)
    import vtk
    return vtk


def affine_lattice(nx, ny, nz):
    """Points of an nx x ny x nz lattice with uneven spacing, sheared: every cell a parallelepiped."""
    xs = np.cumsum(np.r_[0.0, 0.5 + np.arange(nx - 1) * 0.25])
    ys = np.cumsum(np.r_[0.0, 1.0 + np.arange(ny - 1) * 0.5])
    zs = np.cumsum(np.r_[0.0, 0.75 + np.arange(nz - 1) * 0.125])
    z, y, x = np.meshgrid(zs, ys, xs, indexing="ij")
    grid = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    shear = np.array([[1.0, 0.2, 0.1], [0.0, 1.0, 0.3], [0.0, 0.0, 1.0]])
    return grid @ shear.T


def hexahedra(nx, ny, nz):
    """VTK hexahedron corners (0-3 bottom, counter-clockwise; 4-7 above) of the lattice's cells."""
    index = lambda i, j, k: i + nx * (j + ny * k)
    cells = []
    for k in range(nz - 1):
        for j in range(ny - 1):
            for i in range(nx - 1):
                bottom = [index(i, j, k), index(i + 1, j, k), index(i + 1, j + 1, k), index(i, j + 1, k)]
                cells.append(bottom + [c + nx * ny for c in bottom])
    return np.array(cells)


def write_grid(vtk, name, points, cells, cell_type, cell_scalars=None, point_scalars=None, field=None):
    grid = vtk.vtkUnstructuredGrid()
    pts = vtk.vtkPoints()
    pts.SetDataTypeToDouble()
    for p in points:
        pts.InsertNextPoint(*p)
    grid.SetPoints(pts)
    for c in cells:
        ids = vtk.vtkIdList()
        for v in c:
            ids.InsertNextId(int(v))
        grid.InsertNextCell(cell_type, ids)

    def array(name, values):
        a = vtk.vtkDoubleArray()
        a.SetName(name)
        for v in values:
            a.InsertNextValue(float(v))
        return a

    if cell_scalars is not None:
        grid.GetCellData().SetScalars(array("pressure", cell_scalars))
    if field is not None:
        grid.GetCellData().AddArray(array(field[0], field[1]))
    if point_scalars is not None:
        grid.GetPointData().SetScalars(array("temperature", point_scalars))
    writer = vtk.vtkUnstructuredGridWriter()
    writer.SetFileName(path(name))
    writer.SetInputData(grid)
    writer.SetFileTypeToASCII()
    writer.Write()
    return path(name)


def read_with_vtk(vtk, file, points=False):
    """VTK's own point and cell counts of the file; or its points and cell arrays, as written (the
    ASCII writer rounds to 11 digits)."""
    reader = vtk.vtkUnstructuredGridReader()
    reader.SetFileName(file)
    reader.ReadAllScalarsOn()
    reader.ReadAllFieldsOn()
    reader.Update()
    out = reader.GetOutput()
    if points:
        data = out.GetCellData()
        arrays = {data.GetArrayName(a): np.array([data.GetArray(a).GetValue(c) for c in range(out.GetNumberOfCells())])
                  for a in range(data.GetNumberOfArrays())}
        return np.array([out.GetPoint(i) for i in range(out.GetNumberOfPoints())]), arrays
    return out.GetNumberOfPoints(), out.GetNumberOfCells()


def case_vtk_hex20():
    """A FEM writer's 20-node hexahedra written as type 12: read by their 8 corners, every node a point."""
    vtk = vtk_module()
    nx, ny, nz = 4, 3, 3
    corners = affine_lattice(nx, ny, nz)
    hexes = hexahedra(nx, ny, nz)
    # the 12 mid-edge nodes of each hexahedron (VTK's quadratic hexahedron order), shared between cells
    edges = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7)]
    midpoint = {}
    points = list(corners)
    cells = []
    for h in hexes:
        nodes = list(h)
        for a, b in edges:
            key = (min(h[a], h[b]), max(h[a], h[b]))
            if key not in midpoint:
                midpoint[key] = len(points)
                points.append(0.5 * (corners[h[a]] + corners[h[b]]))
            nodes.append(midpoint[key])
        cells.append(nodes)
    points = np.array(points)
    values = points @ np.array([1.0, -2.0, 0.5])
    for cell_type, label in [(12, "20 nodes as type 12"), (25, "quadratic hexahedra (type 25)")]:
        file = write_grid(vtk, f"hex20_{cell_type}.vtk", points, cells, cell_type, point_scalars=values)
        vtk_points, vtk_cells = read_with_vtk(vtk, file)
        csv = path(f"hex20_{cell_type}.csv")
        stats = fit_json(file, "--topology", "cells", "-o", csv)
        k = kernels(csv)
        check(vtk_points == len(points) and vtk_cells == len(cells), f"{label}: VTK reads {vtk_points} points, "
              f"{vtk_cells} cells")
        check(len(k["x"]) == vtk_points, f"{label}: egk reads {len(k['x'])} points, as VTK")
        check(stat(stats, "tetrahedra") == 5 * vtk_cells,
              f"{label}: {stat(stats, 'tetrahedra')} tetrahedra = 5 x VTK's {vtk_cells} cells")
        check(np.allclose(np.stack([k["x"], k["y"], k["z"]], 1), points, rtol=0, atol=1e-12),
              f"{label}: every node is a kernel centre")


def tetra_mesh():
    """A jittered lattice split into tetrahedra (each hexahedron into 6 around its diagonal 0-6)."""
    nx, ny, nz = 6, 5, 5
    rng = np.random.default_rng(3)
    points = affine_lattice(nx, ny, nz) + rng.uniform(-0.08, 0.08, (nx * ny * nz, 3))
    tets = []
    for h in hexahedra(nx, ny, nz):
        for a, b in [(1, 2), (2, 3), (3, 7), (7, 4), (4, 5), (5, 1)]:
            tets.append([h[0], h[6], h[a], h[b]])
    return points, np.array(tets)


def quadratic_tetra(points, tets):
    """Mid-edge nodes (VTK's order: edges 01, 12, 20, 03, 13, 23) shared between neighbours."""
    edges = [(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)]
    midpoint, out, cells = {}, list(points), []
    for t in tets:
        nodes = list(t)
        for a, b in edges:
            key = (min(t[a], t[b]), max(t[a], t[b]))
            if key not in midpoint:
                midpoint[key] = len(out)
                out.append(0.5 * (points[t[a]] + points[t[b]]))
            nodes.append(midpoint[key])
        cells.append(nodes)
    return np.array(out), cells


def eval_rms(file, *flags):
    report = json.loads(egk("eval", file, "--field", "ramp", "--json", *flags))
    errors = report["rms_error"]
    return errors["ensemble"] if isinstance(errors, dict) else errors


def case_vtk_quadratic_tetra():
    """Quadratic tetrahedra: split by their corners, the mid-edge nodes kept as points (in no
    tetrahedron); the fit runs and a linear field reconstructs as well as on the linear mesh."""
    vtk = vtk_module()
    points, tets = tetra_mesh()
    quad_points, cells = quadratic_tetra(points, tets)
    values = quad_points @ np.array([1.0, 2.0, 3.0])
    linear = write_grid(vtk, "tet4.vtk", points, tets, 10, point_scalars=values[: len(points)])
    quadratic = write_grid(vtk, "tet10.vtk", quad_points, cells, 24, point_scalars=values)
    vtk_points, vtk_cells = read_with_vtk(vtk, quadratic)
    for topology in ("cells", "auto"):
        csv = path(f"tet10_{topology}.csv")
        stats = fit_json(quadratic, "--topology", topology, "-o", csv)
        k = kernels(csv)
        check(len(k["x"]) == vtk_points, f"quadratic tetra ({topology}): {len(k['x'])} kernels = VTK's "
              f"{vtk_points} points")
        check(stat(stats, "tetrahedra") == vtk_cells,
              f"quadratic tetra ({topology}): {stat(stats, 'tetrahedra')} tetrahedra = VTK's {vtk_cells} cells")
        axes = np.stack([k[c] for c in ("a", "b", "c")], 1) if "a" in k else None
        if axes is not None:
            check(np.all(np.isfinite(axes)) and np.all(axes > 0), f"quadratic tetra ({topology}): finite axes")
        if topology == "cells":
            middle = len(quad_points) - len(points)
            check(stat(stats, "degenerate") == middle,
                  f"quadratic tetra (cells): the {middle} mid-edge nodes, in no tetrahedron, get the flagged "
                  f"fallback sphere ({stat(stats, 'degenerate')} degenerate kernels)")
    # a linear field: exact on the linear mesh and under Delaunay; the mid-edge fallbacks cost accuracy
    span = np.ptp(quad_points @ np.array([1.0, 2.0, 3.0]))
    rms_linear, rms_cells = eval_rms(linear), eval_rms(quadratic)
    rms_delaunay = eval_rms(quadratic, "--topology", "delaunay")
    print(f"ramp RMS (field span {span:.3g}): linear tetra mesh {rms_linear:.3g}, quadratic with cells "
          f"{rms_cells:.3g}, quadratic with Delaunay {rms_delaunay:.3g}")
    check(rms_linear < 1e-12 * span and rms_delaunay < 1e-12 * span,
          "ramp reconstructs exactly on the linear mesh and on the quadratic nodes under Delaunay")
    check(rms_cells < 1e-3 * span, f"quadratic tetra (cells): ramp RMS {rms_cells:.3g} < 1e-3 of its span")


def tet_volume(p, t):
    return abs(np.linalg.det(np.stack([p[t[1]] - p[t[0]], p[t[2]] - p[t[0]], p[t[3]] - p[t[0]]]))) / 6.0


def hex_volume(p, h):
    """A parallelepiped's volume: |det| of its three edges at corner 0."""
    return abs(np.linalg.det(np.stack([p[h[1]] - p[h[0]], p[h[3]] - p[h[0]], p[h[4]] - p[h[0]]])))


def expected_average(n, cells, volumes, cell_values):
    weighted, weight = np.zeros(n), np.zeros(n)
    for c, nodes in enumerate(cells):
        for v in set(nodes):
            weighted[v] += volumes[c] * cell_values[c]
            weight[v] += volumes[c]
    return weighted / weight


def case_vtk_cell_data():
    """CELL_DATA under average (volume-weighted mean of a point's cells) and centers (a point per cell)."""
    vtk = vtk_module()
    nx, ny, nz = 5, 4, 4
    points = affine_lattice(nx, ny, nz)
    hexes = hexahedra(nx, ny, nz)
    volumes = np.array([hex_volume(points, h) for h in hexes])
    check(np.ptp(volumes) > 0.5 * volumes.mean(), "cell data: the cells' volumes differ")
    pressure = np.sin(np.arange(len(hexes)) * 1.7) * 10.0
    other = np.cos(np.arange(len(hexes)))
    # one unused point at the end: no cell lists it (dropped under average)
    with_orphan = np.vstack([points, [[100.0, 100.0, 100.0]]])
    file = write_grid(vtk, "cells.vtk", with_orphan, hexes, 12, cell_scalars=pressure, field=("other", other))
    points, arrays = read_with_vtk(vtk, file, points=True)
    points, pressure, other = points[:-1], arrays["pressure"], arrays["other"]
    volumes = np.array([hex_volume(points, h) for h in hexes])

    csv = path("cells_average.csv")
    egk("fit", file, "-o", csv)
    k = kernels(csv)
    expected = expected_average(len(points), hexes, volumes, pressure)
    check(len(k["x"]) == len(points), f"cell data average: {len(k['x'])} kernels, the orphan point dropped")
    check(np.allclose(k["value"], expected, rtol=1e-12, atol=1e-12),
          f"cell data average: values = numpy's volume-weighted means (max diff "
          f"{np.abs(k['value'] - expected).max():.2g})")

    egk("fit", file, "--variable", "other", "--cell-data", "average", "-o", path("cells_other.csv"))
    k = kernels(path("cells_other.csv"))
    check(np.allclose(k["value"], expected_average(len(points), hexes, volumes, other), rtol=1e-12, atol=1e-12),
          "cell data average of a named FIELD array")

    egk("fit", file, "--cell-data", "centers", "-o", path("cells_centers.csv"))
    k = kernels(path("cells_centers.csv"))
    centres = points[hexes].mean(axis=1)
    check(len(k["x"]) == len(hexes), f"cell data centers: {len(k['x'])} kernels = {len(hexes)} cells")
    check(np.allclose(np.stack([k["x"], k["y"], k["z"]], 1), centres, rtol=0, atol=1e-12),
          "cell data centers: kernel centres = the cells' corner means")
    check(np.array_equal(k["value"], pressure), "cell data centers: kernel values = the cell values")

    # the same cells as a STRUCTURED_GRID (VTK's cell order: i fastest)
    structured = vtk.vtkStructuredGrid()
    structured.SetDimensions(nx, ny, nz)
    pts = vtk.vtkPoints()
    pts.SetDataTypeToDouble()
    for p in points:
        pts.InsertNextPoint(*p)
    structured.SetPoints(pts)
    array = vtk.vtkDoubleArray()
    array.SetName("pressure")
    for v in pressure:
        array.InsertNextValue(float(v))
    structured.GetCellData().SetScalars(array)
    writer = vtk.vtkStructuredGridWriter()
    writer.SetFileName(path("structured_cells.vtk"))
    writer.SetInputData(structured)
    writer.Write()
    stats = fit_json(path("structured_cells.vtk"), "-o", path("structured_cells.csv"))
    k = kernels(path("structured_cells.csv"))
    check(stat(stats, "topology") == "cells" and stat(stats, "tetrahedra") == 5 * len(hexes),
          "cell data average on a STRUCTURED_GRID keeps its cells")
    check(np.allclose(k["value"], expected_average(len(points), hexes, volumes, pressure), rtol=1e-12, atol=1e-12),
          "cell data average on a STRUCTURED_GRID: numpy's volume-weighted means")

    # mixed cells: tetrahedra have their own volumes; a point field refuses centers
    pts, tets = tetra_mesh()
    tet_values = np.arange(len(tets), dtype=float) % 7
    file = write_grid(vtk, "tet_cells.vtk", pts, tets, 10, cell_scalars=tet_values,
                      point_scalars=np.zeros(len(pts)))
    pts, arrays = read_with_vtk(vtk, file, points=True)
    tet_values = arrays["pressure"]
    egk("fit", file, "--variable", "pressure", "-o", path("tet_cells.csv"))
    k = kernels(path("tet_cells.csv"))
    expected = expected_average(len(pts), tets, [tet_volume(pts, t) for t in tets], tet_values)
    check(np.allclose(k["value"], expected, rtol=1e-12, atol=1e-12),
          "cell data average on tetrahedra, named beside a point field")
    run = subprocess.run([EGK, "fit", file, "--cell-data", "centers", "-o", path("refused.csv")],
                         capture_output=True, text=True)
    check(run.returncode != 0 and "not on cells" in run.stderr,
          "cell data centers on a point field is refused: " + run.stderr.strip().splitlines()[-1][:120])


CASES = {name[5:]: f for name, f in globals().items() if name.startswith("case_")}
if CASE not in CASES:
    sys.exit(f"unknown case {CASE}: {sorted(CASES)}")
CASES[CASE]()

#!/usr/bin/python3
"""The vtk_xml reader against files written by VTK itself (Debian's, the vtkmodules of python3-paraview).

    vtk_xml_check.py EGK WORK variants    every writer variant, options, numeric types, structured, parallel
    vtk_xml_check.py EGK WORK bluntfin DATA   Blunt Fin as .vts: the kernels equal the PLOT3D original's
    vtk_xml_check.py EGK WORK seeds DIR   writes the fuzz seed corpus (tests/fuzz/corpus/vtu) into DIR

Each file is fitted with `egk fit FILE --json -o K.csv`; the points and values of the kernel CSV and the
point and tetrahedron counts of the summary are compared with what this script gave the writer (the
expected tetrahedra and cell-field averages are computed here from the cells' types and exact volumes).
Exit status 1 on any mismatch, 77 when the datasets are missing (bluntfin).
"""
import filecmp
import json
import os
import subprocess
import sys

import numpy as np
import vtk
from vtk.util import numpy_support

EGK, WORK, MODE = sys.argv[1], sys.argv[2], sys.argv[3]
failures = []


def check(condition, what):
    print(("ok   " if condition else "FAIL ") + what)
    if not condition:
        failures.append(what)
    return condition


def fit(path, *flags, whole_rows=False):
    """egk fit PATH FLAGS: (summary, rows of x y z value, or whole kernel rows) or (None, stderr) if it
    failed."""
    out = os.path.join(WORK, "kernels.csv")
    if os.path.exists(out):
        os.remove(out)
    run = subprocess.run([EGK, "fit", path, "--json", "-o", out, *flags], capture_output=True, text=True)
    if run.returncode != 0:
        return None, run.stderr
    rows = np.loadtxt(out, delimiter=",", skiprows=1, ndmin=2)
    return json.loads(run.stdout), rows[:, 1:] if whole_rows else rows[:, 1:5]


def refused(path, fragment, *flags):
    summary, message = fit(path, *flags)
    return check(summary is None and fragment in message,
                 "%s %s refused: %s" % (os.path.basename(path), " ".join(flags),
                                        message.strip() if summary is None else "it was read"))


# ---- the unstructured test mesh ----------------------------------------------------------------------------

X, Y, Z = [0.0, 1.0, 2.5, 3.25], [0.0, 1.5, 2.0], [0.0, 1.0, 3.0]
TETS_OF = {10: 1, 11: 5, 12: 5, 13: 3, 14: 2, 24: 1, 25: 5, 72: 5, 5: 0, 1: 0}


def lattice(i, j, k):
    return i + 4 * (j + 3 * k)


def make_mesh():
    """Points, cells [(type, ids, volume)], on a 4 x 3 x 3 lattice of boxes (exact volumes) and extra nodes."""
    points = [(x, y, z) for z in Z for y in Y for x in X]
    cells = []

    def extra(a, b):  # a mid-edge node of a quadratic cell
        points.append(tuple((np.array(points[a]) + np.array(points[b])) / 2))
        return len(points) - 1

    for k in range(2):
        for j in range(2):
            for i in range(3):
                c = [lattice(i + di, j + dj, k + dk) for dk in (0, 1) for dj in (0, 1) for di in (0, 1)]
                hexa = [c[0], c[1], c[3], c[2], c[4], c[5], c[7], c[6]]
                box = (X[i + 1] - X[i]) * (Y[j + 1] - Y[j]) * (Z[k + 1] - Z[k])
                n = len(cells)
                if n == 1:
                    cells.append((11, c, box))  # voxel: corner order di + 2 dj + 4 dk
                elif n == 2:  # two wedges, triangles at z = k and k + 1
                    cells.append((13, [c[0], c[1], c[2], c[4], c[5], c[6]], box / 2))
                    cells.append((13, [c[1], c[3], c[2], c[5], c[7], c[6]], box / 2))
                elif n == 4:  # a pyramid on the bottom face, apex above corner 0, and a tetrahedron
                    cells.append((14, [c[0], c[1], c[3], c[2], c[4]], box / 3))
                    cells.append((10, [c[0], c[1], c[2], c[4]], box / 6))
                elif n == 7:  # quadratic tetrahedron: 4 corners, then the mid-edge nodes
                    t = [c[1], c[3], c[2], c[7]]
                    mids = [extra(t[a], t[b]) for a, b in ((0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3))]
                    cells.append((24, t + mids, box / 6))
                elif n == 9:  # quadratic hexahedron: 8 corners, 12 mid-edge nodes
                    edges = ((0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5),
                             (2, 6), (3, 7))
                    cells.append((25, hexa + [extra(hexa[a], hexa[b]) for a, b in edges], box))
                elif n == 11:
                    cells.append((72, hexa, box))  # Lagrange hexahedron of order 1
                else:
                    cells.append((12, hexa, box))
    cells.append((5, [lattice(0, 0, 0), lattice(1, 0, 0), lattice(0, 1, 0)], 0.0))  # triangle: points only
    cells.append((1, [lattice(3, 2, 2)], 0.0))  # vertex
    return np.array(points), cells


def unstructured_grid(points, cells, fields):
    grid = vtk.vtkUnstructuredGrid()
    vtk_points = vtk.vtkPoints()
    vtk_points.SetData(numpy_support.numpy_to_vtk(points, deep=1))
    grid.SetPoints(vtk_points)
    for cell_type, ids, _ in cells:
        id_list = vtk.vtkIdList()
        for i in ids:
            id_list.InsertNextId(int(i))
        grid.InsertNextCell(cell_type, id_list)
    add_fields(grid, fields)
    return grid


def add_fields(grid, fields):
    """fields: [(where, name, values, vtk type or None)], point arrays in order; 'temperature' active."""
    for where, name, values, vtk_type in fields:
        array = numpy_support.numpy_to_vtk(values, deep=1, array_type=vtk_type)
        array.SetName(name)
        (grid.GetPointData() if where == "point" else grid.GetCellData()).AddArray(array)
    if grid.GetPointData().HasArray("temperature"):
        grid.GetPointData().SetActiveScalars("temperature")


def write_two_pieces(writer, port, path, **options):
    """A parallel writer (vtkXMLP*Writer) fed by port writes path as 2 pieces; returns path."""
    writer.SetInputConnection(port)
    writer.SetNumberOfPieces(2)
    writer.SetStartPiece(0)
    writer.SetEndPiece(1)
    configure(writer, path, **options)
    if not writer.Write():
        raise RuntimeError("VTK could not write " + path)
    return path


def configure(writer, path, data_mode="appended", encode=False, compressor=None, header=64, big=False, block=None,
              id32=False):
    writer.SetFileName(path)
    {"ascii": writer.SetDataModeToAscii, "binary": writer.SetDataModeToBinary,
     "appended": writer.SetDataModeToAppended}[data_mode]()
    writer.SetEncodeAppendedData(encode)
    {None: writer.SetCompressorTypeToNone, "zlib": writer.SetCompressorTypeToZLib,
     "lz4": writer.SetCompressorTypeToLZ4, "lzma": writer.SetCompressorTypeToLZMA}[compressor]()
    writer.SetHeaderTypeToUInt32() if header == 32 else writer.SetHeaderTypeToUInt64()
    if big:
        writer.SetByteOrderToBigEndian()
    if block:
        writer.SetBlockSize(block)
    if id32 and hasattr(writer, "SetIdTypeToInt32"):
        writer.SetIdTypeToInt32()


def write(writer, data, path, **variant):
    writer.SetInputData(data)
    configure(writer, path, **variant)
    if not writer.Write():
        raise RuntimeError("VTK could not write " + path)
    return path


def text_of(path):
    with open(path, "rb") as file:
        return file.read().decode("latin-1")


def expected_average(point_count, cells, cell_values):
    """The volume-weighted mean of the values of the cells each point is a node of (plain mean where all
    its cells are flat)."""
    weighted, weight, plain, touching = (np.zeros(point_count) for _ in range(4))
    for (_, ids, volume), value in zip(cells, cell_values):
        for i in ids:
            weighted[i] += volume * value
            weight[i] += volume
            plain[i] += value
            touching[i] += 1
    assert touching.min() > 0, "every test point is a node of a cell"
    return np.where(weight > 0, weighted / np.where(weight > 0, weight, 1), plain / np.maximum(touching, 1))


def same(a, b, tolerance=0.0):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= tolerance * np.maximum(1.0, np.abs(b))))


def compare(name, path, points, values, tets, *flags, tolerance=0.0, sort=False):
    summary, rows = fit(path, *flags)
    label = "%s%s" % (name, (" " + " ".join(flags)) if flags else "")
    if not check(summary is not None, label + ": read" + ("" if summary is not None else ": " + rows.strip())):
        return
    got_points, got_values = rows[:, :3], rows[:, 3]
    if sort:  # pieces joined: compare as sets of (x, y, z, value)
        order, expected = np.lexsort(got_points.T[::-1]), np.lexsort(np.asarray(points).T[::-1])
        got_points, got_values = got_points[order], got_values[order]
        points, values = np.asarray(points)[expected], np.asarray(values)[expected]
    check(summary["points"] == len(points) and same(got_points, points, tolerance),
          "%s: %d points as written (read %d)" % (label, len(points), summary["points"]))
    check(same(got_values, values, tolerance), "%s: %d values as written" % (label, len(values)))
    if tets is None:  # a point set: egk triangulates it
        check(summary["topology"] == "delaunay", "%s: a point set (topology %s)" % (label, summary["topology"]))
    else:
        check(summary["tetrahedra"] == tets and summary["topology"] == "cells",
              "%s: %d tetrahedra (read %d, topology %s)" % (label, tets, summary["tetrahedra"], summary["topology"]))


# ---- variants ----------------------------------------------------------------------------------------------

def mesh_fields(points, cells):
    x, y, z = points.T
    return [("point", "second", 100.0 - x * y, None),
            ("point", "temperature", x + 2 * y + 3 * z * z, None),
            ("point", "velocity", np.column_stack([np.sin(x) + z, y, z]), None),
            ("cell", "cellvalue", 10.0 + 1.5 * np.arange(len(cells)) ** 1.3, None)]


VARIANTS = [
    ("ascii", dict(data_mode="ascii"), 'format="ascii"'),
    ("binary", dict(data_mode="binary"), 'format="binary"'),
    ("appended raw", dict(), 'encoding="raw"'),
    ("appended base64", dict(encode=True), 'encoding="base64"'),
    ("zlib appended", dict(compressor="zlib"), 'compressor="vtkZLibDataCompressor"'),
    ("zlib binary", dict(data_mode="binary", compressor="zlib"), 'compressor="vtkZLibDataCompressor"'),
    ("zlib base64 64-byte blocks", dict(compressor="zlib", encode=True, block=64), 'encoding="base64"'),
    ("lz4 appended", dict(compressor="lz4"), 'compressor="vtkLZ4DataCompressor"'),
    ("lz4 binary 64-byte blocks", dict(data_mode="binary", compressor="lz4", block=64), 'format="binary"'),
    ("lzma appended", dict(compressor="lzma"), 'compressor="vtkLZMADataCompressor"'),
    ("lzma binary", dict(data_mode="binary", compressor="lzma"), 'compressor="vtkLZMADataCompressor"'),
    ("UInt32 header", dict(header=32, compressor="zlib", block=96), 'header_type="UInt32"'),
    ("UInt64 header", dict(header=64, compressor="zlib", block=96), 'header_type="UInt64"'),
    ("UInt32 uncompressed", dict(header=32), 'header_type="UInt32"'),
    ("big endian", dict(big=True), 'byte_order="BigEndian"'),
    ("big endian zlib base64", dict(big=True, compressor="zlib", encode=True, block=80), 'byte_order="BigEndian"'),
    ("Int32 ids", dict(id32=True, data_mode="binary"), 'format="binary"'),
]


def check_unstructured():
    points, cells = make_mesh()
    fields = mesh_fields(points, cells)
    grid = unstructured_grid(points, cells, fields)
    tets = sum(TETS_OF[t] for t, _, _ in cells)
    temperature = fields[1][2]
    for name, variant, marker in VARIANTS:
        path = write(vtk.vtkXMLUnstructuredGridWriter(), grid, os.path.join(WORK, name.replace(" ", "_") + ".vtu"),
                     **variant)
        check(marker in text_of(path), "%s: the writer wrote %s" % (name, marker))
        compare(".vtu " + name, path, points, temperature, tets)

    path = os.path.join(WORK, "zlib_appended.vtu")
    cell_values = fields[3][2]
    compare(".vtu", path, points, fields[0][2], tets, "--variable", "0")
    compare(".vtu", path, points, fields[2][2][:, 0], tets, "--variable", "velocity")
    average = expected_average(len(points), cells, cell_values)
    compare(".vtu", path, points, average, tets, "--variable", "cellvalue", tolerance=1e-12)
    centers = np.array([points[ids].mean(axis=0) for _, ids, _ in cells])
    compare(".vtu", path, centers, cell_values, None, "--variable", "cellvalue", "--cell-data", "centers",
            tolerance=1e-12)
    refused(path, "is at the points", "--cell-data", "centers")
    refused(path, "holds one time step", "--step", "1")
    refused(path, "no point or cell array named or numbered 'nosuch'", "--variable", "nosuch")

    cells_only = unstructured_grid(points, cells, [fields[3]])
    path = write(vtk.vtkXMLUnstructuredGridWriter(), cells_only, os.path.join(WORK, "cells_only.vtu"),
                 compressor="lz4")
    compare(".vtu of a cell field only", path, points, average, tets, tolerance=1e-12)
    return points, cells, fields, tets


NUMERIC = [("Int8", vtk.VTK_SIGNED_CHAR, True), ("UInt8", vtk.VTK_UNSIGNED_CHAR, False),
           ("Int16", vtk.VTK_SHORT, True), ("UInt16", vtk.VTK_UNSIGNED_SHORT, False),
           ("Int32", vtk.VTK_INT, True), ("UInt32", vtk.VTK_UNSIGNED_INT, False),
           ("Int64", vtk.VTK_LONG_LONG, True), ("UInt64", vtk.VTK_UNSIGNED_LONG_LONG, False),
           ("Float32", vtk.VTK_FLOAT, True), ("Float64", vtk.VTK_DOUBLE, True)]


def check_numeric_types(points, cells):
    """One point array of each type VTK writes; each read by name, in ascii and big-endian binary."""
    n = len(points)
    fields = []
    for name, vtk_type, signed in NUMERIC:
        values = (np.arange(n) % 7 - (3 if signed else 0)) * (1 if "Int8" in name else 37)
        if name.startswith("Float"):
            values = values / 8.0
        fields.append(("point", name, values.astype(numpy_support.get_numpy_array_type(vtk_type)), vtk_type))
    grid = unstructured_grid(points, cells, fields)
    tets = sum(TETS_OF[t] for t, _, _ in cells)
    for mode, variant in (("ascii", dict(data_mode="ascii")), ("binary", dict(data_mode="binary", big=True))):
        path = write(vtk.vtkXMLUnstructuredGridWriter(), grid, os.path.join(WORK, "types_%s.vtu" % mode), **variant)
        for name, vtk_type, _ in NUMERIC:
            check('type="%s" Name="%s"' % (name, name) in open(path, "rb").read().decode("latin-1"),
                  "%s: VTK wrote a %s array" % (mode, name))
            compare("%s .vtu %s" % (mode, name), path, points, [f[2] for f in fields if f[1] == name][0], tets,
                    "--variable", name)


# ---- structured kinds -------------------------------------------------------------------------------------

def structured_fields(points, cell_count):
    x, y, z = points.T
    return [("point", "temperature", x * x - y + 0.5 * z, None),
            ("cell", "cellvalue", 3.0 + np.arange(cell_count) * 0.75, None)]


def check_structured():
    nx, ny, nz = 5, 4, 3
    cell_tets = 5 * (nx - 1) * (ny - 1) * (nz - 1)
    rng = np.random.default_rng(7)
    grid_points = np.array([(i + 0.2 * rng.random(), j * 1.5 + 0.2 * rng.random(), k * 0.7 + 0.1 * rng.random())
                            for k in range(nz) for j in range(ny) for i in range(nx)])
    grid = vtk.vtkStructuredGrid()
    grid.SetDimensions(nx, ny, nz)
    vtk_points = vtk.vtkPoints()
    vtk_points.SetData(numpy_support.numpy_to_vtk(grid_points, deep=1))
    grid.SetPoints(vtk_points)
    fields = structured_fields(grid_points, grid.GetNumberOfCells())
    add_fields(grid, fields)
    path = write(vtk.vtkXMLStructuredGridWriter(), grid, os.path.join(WORK, "grid.vts"), compressor="zlib")
    compare(".vts", path, grid_points, fields[0][2], cell_tets)
    path = write(vtk.vtkXMLStructuredGridWriter(), grid, os.path.join(WORK, "grid_ascii.vts"), data_mode="ascii")
    compare(".vts ascii", path, grid_points, fields[0][2], cell_tets)

    reader = vtk.vtkXMLStructuredGridReader()  # streams the sub-extents the parallel writer asks for
    reader.SetFileName(path)
    path = write_two_pieces(vtk.vtkXMLPStructuredGridWriter(), reader.GetOutputPort(), os.path.join(WORK, "grid.pvts"), compressor="lz4")
    extents = [line.split('"')[1] for line in open(path) if "<Piece Extent" in line]
    check(len(extents) == 2 and extents[0] != extents[1], ".pvts: VTK wrote 2 pieces of extents %s" % extents)
    compare(".pvts of 2 pieces", path, grid_points, fields[0][2], cell_tets, sort=True)

    check_piece_parity()

    # rectilinear: boxes, so the cell field's volume weights are exact
    axes = [np.array([0.0, 1.0, 3.0, 3.5, 5.0]), np.array([0.0, 2.0, 2.5, 4.0]), np.array([-1.0, 0.0, 1.5])]
    rectilinear = vtk.vtkRectilinearGrid()
    rectilinear.SetDimensions(*(len(a) for a in axes))
    for a, setter in enumerate((rectilinear.SetXCoordinates, rectilinear.SetYCoordinates,
                                rectilinear.SetZCoordinates)):
        setter(numpy_support.numpy_to_vtk(axes[a], deep=1))
    box_points = np.array([(x, y, z) for z in axes[2] for y in axes[1] for x in axes[0]])
    fields = structured_fields(box_points, rectilinear.GetNumberOfCells())
    add_fields(rectilinear, fields)
    path = write(vtk.vtkXMLRectilinearGridWriter(), rectilinear, os.path.join(WORK, "grid.vtr"), compressor="lzma")
    compare(".vtr", path, box_points, fields[0][2], cell_tets)
    box_cells = []
    for k in range(nz - 1):
        for j in range(ny - 1):
            for i in range(nx - 1):
                ids = [i + di + nx * (j + dj + ny * (k + dk)) for dk in (0, 1) for dj in (0, 1) for di in (0, 1)]
                volume = (axes[0][i + 1] - axes[0][i]) * (axes[1][j + 1] - axes[1][j]) * (axes[2][k + 1] - axes[2][k])
                box_cells.append((12, ids, volume))
    compare(".vtr", path, box_points, expected_average(len(box_points), box_cells, fields[1][2]), cell_tets,
            "--variable", "cellvalue", tolerance=1e-12)
    centers = np.array([box_points[ids].mean(axis=0) for _, ids, _ in box_cells])
    compare(".vtr", path, centers, fields[1][2], None, "--cell-data", "centers", "--variable", "cellvalue",
            tolerance=1e-12)

    # image data: an extent that does not start at 0, spacing, origin and a rotation
    image = vtk.vtkImageData()
    image.SetExtent(2, 6, 1, 4, 0, 2)
    image.SetOrigin(0.5, -1.0, 2.0)
    image.SetSpacing(0.5, 0.25, 2.0)
    image.SetDirectionMatrix(0, -1, 0, 1, 0, 0, 0, 0, 1)
    direction, origin, spacing = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]]), np.array([0.5, -1, 2]), \
        np.array([0.5, 0.25, 2])
    image_points = np.array([origin + direction @ (np.array([i, j, k]) * spacing)
                             for k in range(0, 3) for j in range(1, 5) for i in range(2, 7)])
    vtk_points = np.array([image.GetPoint(p) for p in range(image.GetNumberOfPoints())])
    check(same(vtk_points, image_points, 1e-12), ".vti: VTK's own points are origin + D (index x spacing)")
    fields = structured_fields(image_points, image.GetNumberOfCells())
    add_fields(image, fields)
    path = write(vtk.vtkXMLImageDataWriter(), image, os.path.join(WORK, "image.vti"), encode=True)
    check("Direction=" in text_of(path), ".vti: VTK wrote a Direction")
    compare(".vti", path, image_points, fields[0][2], cell_tets, tolerance=1e-12)


def check_piece_parity():
    """A .pvts whose second piece starts at an odd index meshes as the whole grid: the same tetrahedra, so
    the same kernels as the single .vts (rows compared sorted by point, within rounding)."""
    nx, ny, nz = 4, 3, 3
    rng = np.random.default_rng(11)
    grid_points = np.array([(i + 0.3 * rng.random(), j + 0.3 * rng.random(), k + 0.3 * rng.random())
                            for k in range(nz) for j in range(ny) for i in range(nx)])
    grid = vtk.vtkStructuredGrid()
    grid.SetDimensions(nx, ny, nz)
    vtk_points = vtk.vtkPoints()
    vtk_points.SetData(numpy_support.numpy_to_vtk(grid_points, deep=1))
    grid.SetPoints(vtk_points)
    add_fields(grid, structured_fields(grid_points, grid.GetNumberOfCells())[:1])
    whole = write(vtk.vtkXMLStructuredGridWriter(), grid, os.path.join(WORK, "parity.vts"))
    reader = vtk.vtkXMLStructuredGridReader()
    reader.SetFileName(whole)
    path = write_two_pieces(vtk.vtkXMLPStructuredGridWriter(), reader.GetOutputPort(), os.path.join(WORK, "parity.pvts"))
    starts = [int(line.split('"')[1].split()[0]) for line in open(path) if "<Piece Extent" in line]
    check(len(starts) == 2 and starts[1] % 2 == 1, ".pvts: the second piece starts at the odd i = %s" % starts[1:])
    (single, single_rows), (joined, joined_rows) = fit(whole, whole_rows=True), fit(path, whole_rows=True)
    if check(single is not None and joined is not None, ".pvts and .vts of the odd split read"):
        single_rows = single_rows[np.lexsort(single_rows[:, 2::-1].T)]
        joined_rows = joined_rows[np.lexsort(joined_rows[:, 2::-1].T)]
        check(single["tetrahedra"] == joined["tetrahedra"] and same(joined_rows, single_rows, 1e-9),
              ".pvts of an odd split: the same %d tetrahedra and kernels as the whole .vts (largest difference %.3g)"
              % (joined["tetrahedra"], np.abs(joined_rows - single_rows).max()))


def check_parallel(points, cells, fields, tets):
    grid = unstructured_grid(points, cells, fields)
    piece = vtk.vtkExtractUnstructuredGridPiece()
    piece.SetInputData(grid)
    path = write_two_pieces(vtk.vtkXMLPUnstructuredGridWriter(), piece.GetOutputPort(), os.path.join(WORK, "mesh.pvtu"), compressor="zlib")
    # What the pieces hold, read back by VTK: their points (shared ones once), cells and values.
    all_points, all_values, piece_tets, piece_cells = [], [], 0, 0
    sources = [line.split('"')[1] for line in open(path) if "<Piece Source" in line]
    check(len(sources) == 2, ".pvtu: VTK named 2 piece files %s" % sources)
    for source in sources:
        reader = vtk.vtkXMLUnstructuredGridReader()
        reader.SetFileName(os.path.join(WORK, source))
        reader.Update()
        part = reader.GetOutput()
        all_points.append(numpy_support.vtk_to_numpy(part.GetPoints().GetData()))
        all_values.append(numpy_support.vtk_to_numpy(part.GetPointData().GetArray("temperature")))
        piece_tets += sum(TETS_OF[part.GetCellType(c)] for c in range(part.GetNumberOfCells()))
        piece_cells += part.GetNumberOfCells()
    check(all(len(p) > 0 for p in all_points) and piece_cells == len(cells),
          ".pvtu: VTK wrote 2 pieces of %d and %d points, %d cells in all" % (len(all_points[0]),
                                                                             len(all_points[1]), piece_cells))
    joined = np.concatenate(all_points)
    unique, first = np.unique(joined, axis=0, return_index=True)
    check(len(unique) < len(joined), ".pvtu: the pieces share %d points" % (len(joined) - len(unique)))
    compare(".pvtu of 2 pieces", path, joined[first], np.concatenate(all_values)[first], piece_tets, sort=True)
    os.remove(os.path.join(WORK, sources[1]))
    refused(path, "Piece 1: cannot open")


# ---- Blunt Fin -------------------------------------------------------------------------------------------

def plot3d_blocks(path, arrays, extra_reals):
    """A PLOT3D whole single-grid file (float32, either byte order): dims and `arrays` blocks of n reals."""
    raw = open(path, "rb").read()
    for order in (">", "<"):
        dims = np.frombuffer(raw[:12], dtype=order + "i4")
        n = int(np.prod(dims.astype(np.int64)))
        if n > 0 and 12 + 4 * (extra_reals + arrays * n) <= len(raw) < 12 + 4 * (extra_reals + (arrays + 1) * n):
            reals = np.frombuffer(raw[12 + 4 * extra_reals:12 + 4 * (extra_reals + arrays * n)], dtype=order + "f4")
            return [int(d) for d in dims], reals.reshape(arrays, n)
    raise RuntimeError(path + " is not a PLOT3D float32 file")


def check_bluntfin(data):
    xyz, q = os.path.join(data, "bluntfinxyz.bin"), os.path.join(data, "bluntfinq.bin")
    if not (os.path.exists(xyz) and os.path.exists(q)):
        print("skip: no " + xyz)
        sys.exit(77)
    dims, coordinates = plot3d_blocks(xyz, 3, 0)
    q_dims, solution = plot3d_blocks(q, 5, 4)
    check(q_dims == dims, "Blunt Fin: q file of the grid's dimensions %s" % dims)
    grid = vtk.vtkStructuredGrid()
    grid.SetDimensions(*dims)
    vtk_points = vtk.vtkPoints()
    vtk_points.SetData(numpy_support.numpy_to_vtk(np.ascontiguousarray(coordinates.T.astype(np.float32)), deep=1))
    grid.SetPoints(vtk_points)
    add_fields(grid, [("point", "density", solution[0].astype(np.float32), vtk.VTK_FLOAT)])
    grid.GetPointData().SetActiveScalars("density")
    original = os.path.join(WORK, "plot3d.csv")
    run = subprocess.run([EGK, "fit", xyz, "--q", q, "-o", original], capture_output=True, text=True)
    check(run.returncode == 0, "Blunt Fin: egk fit of the PLOT3D files " + run.stderr.strip())
    for name, variant in (("appended raw", dict()), ("zlib", dict(compressor="zlib")),
                          ("ascii", dict(data_mode="ascii"))):
        path = write(vtk.vtkXMLStructuredGridWriter(), grid, os.path.join(WORK, "bluntfin.vts"), **variant)
        kernels = os.path.join(WORK, "vts.csv")
        run = subprocess.run([EGK, "fit", path, "-o", kernels], capture_output=True, text=True)
        check(run.returncode == 0 and filecmp.cmp(kernels, original, shallow=False),
              "Blunt Fin .vts (%s, %d x %d x %d): the kernel CSV is byte for byte the PLOT3D original's (%d bytes) %s"
              % (name, *dims, os.path.getsize(original), run.stderr.strip()))


# ---- fuzz seeds ------------------------------------------------------------------------------------------

def write_seeds(folder):
    points = np.array([(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1)], float)
    cells = [(10, [0, 1, 2, 3], 1 / 6), (14, [0, 1, 4, 2, 3], 0.0)]
    fields = [("point", "temperature", points[:, 0] + points[:, 2], None), ("cell", "c", np.array([1.0, 2.0]), None)]
    grid = unstructured_grid(points, cells, fields)
    for name, variant in (("ascii", dict(data_mode="ascii")), ("binary", dict(data_mode="binary", header=32)),
                          ("raw", dict()), ("zlib", dict(compressor="zlib", block=32)),
                          ("lz4_base64", dict(compressor="lz4", encode=True, block=32)),
                          ("lzma_big", dict(compressor="lzma", big=True))):
        write(vtk.vtkXMLUnstructuredGridWriter(), grid, os.path.join(folder, name + ".vtu"), **variant)
    image = vtk.vtkImageData()
    image.SetExtent(0, 2, 0, 1, 0, 1)
    image.SetSpacing(1, 2, 3)
    add_fields(image, [("point", "temperature", np.arange(12.0), None)])
    write(vtk.vtkXMLImageDataWriter(), image, os.path.join(folder, "image.vti"), data_mode="ascii")
    structured = vtk.vtkStructuredGrid()
    structured.SetDimensions(2, 2, 2)
    vtk_points = vtk.vtkPoints()
    vtk_points.SetData(numpy_support.numpy_to_vtk(np.array([(i, j, k + 0.5 * i) for k in range(2) for j in range(2)
                                                            for i in range(2)], float), deep=1))
    structured.SetPoints(vtk_points)
    add_fields(structured, [("cell", "c", np.array([4.0]), None)])
    write(vtk.vtkXMLStructuredGridWriter(), structured, os.path.join(folder, "grid.vts"), data_mode="binary",
          compressor="zlib")
    rectilinear = vtk.vtkRectilinearGrid()
    rectilinear.SetDimensions(2, 3, 2)
    for setter, axis in ((rectilinear.SetXCoordinates, [0.0, 1.0]), (rectilinear.SetYCoordinates, [0.0, 1.0, 3.0]),
                         (rectilinear.SetZCoordinates, [-1.0, 1.0])):
        setter(numpy_support.numpy_to_vtk(np.array(axis), deep=1))
    add_fields(rectilinear, [("point", "temperature", np.arange(12.0) * 0.5, None)])
    write(vtk.vtkXMLRectilinearGridWriter(), rectilinear, os.path.join(folder, "grid.vtr"), encode=True)
    for name in sorted(os.listdir(folder)):
        size = os.path.getsize(os.path.join(folder, name))
        check(size < 4096, "seed %s: %d bytes" % (name, size))


os.makedirs(WORK, exist_ok=True)
if MODE == "variants":
    mesh = check_unstructured()
    check_numeric_types(mesh[0], mesh[1])
    check_structured()
    check_parallel(*mesh)
elif MODE == "bluntfin":
    check_bluntfin(sys.argv[4])
elif MODE == "seeds":
    write_seeds(sys.argv[4])
print("%d failures" % len(failures))
sys.exit(1 if failures else 0)

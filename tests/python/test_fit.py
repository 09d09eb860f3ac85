"""read / fit / export / load_kernels against what the egk program writes for the same input."""

import csv
import os
import subprocess

import numpy as np
import pytest

import egk
from conftest import random_cloud, structured_grid


def read_kernel_csv(path):
    with open(path, newline="") as file:
        rows = list(csv.reader(file))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    return {name: body[:, k] for k, name in enumerate(header)}


def assert_kernels_equal(ensemble, table):
    """The Ensemble's arrays equal a kernel CSV's columns (%.17g: doubles round-trip exactly)."""
    columns = lambda *names: np.stack([table[n] for n in names], axis=1)
    assert len(ensemble) == len(table["id"])
    np.testing.assert_array_equal(ensemble.centers, columns("x", "y", "z"))
    np.testing.assert_array_equal(ensemble.values, table["value"])
    np.testing.assert_array_equal(ensemble.axes, columns("a", "b", "c"))
    rotation = columns(*["r%d%d" % (r, c) for r in range(3) for c in range(3)]).reshape(-1, 3, 3)
    np.testing.assert_array_equal(ensemble.rotations, rotation)
    np.testing.assert_array_equal(ensemble.energies, table["energy"])
    np.testing.assert_array_equal(ensemble.flags, table["flags"].astype(np.uint32))
    np.testing.assert_array_equal(ensemble.amplitudes, table["amplitude"])
    np.testing.assert_array_equal(ensemble.coefficients, table["coefficient"])
    np.testing.assert_array_equal(ensemble.gradients, columns("gx", "gy", "gz"))


def test_three_line_example(bluntfin_paths, tmp_path):
    """The documented three lines: read, fit, export a vdb (OpenVDB's magic number, 0x56444220 LE)."""
    xyz, q = bluntfin_paths
    e = egk.fit(egk.read(xyz, q=q))
    assert len(e) == 40 * 32 * 32
    e.export(str(tmp_path / "bf.vdb"))
    with open(tmp_path / "bf.vdb", "rb") as file:
        assert file.read(4) == b" BDV"
    assert os.path.getsize(tmp_path / "bf.vdb") > 100000


def test_kernels_equal_the_cli_csv(bluntfin, bluntfin_paths, cli, tmp_path):
    xyz, q = bluntfin_paths
    out = tmp_path / "cli.csv"
    subprocess.run([cli, "fit", xyz, "--q", q, "-o", str(out)], check=True, stdout=subprocess.DEVNULL)
    assert_kernels_equal(bluntfin, read_kernel_csv(out))


def test_fit_options_equal_the_cli_flags(cloud, cli, tmp_path):
    """Keywords act as the flags of the same name: a point cloud fitted by egk fit with flags and by
    egk.fit with the keywords, from the same CSV file."""
    points, values = cloud
    path = tmp_path / "cloud.csv"
    with open(path, "w") as file:
        file.write("x,y,z,value\n")
        for p, v in zip(points, values):
            file.write("%.17g,%.17g,%.17g,%.17g\n" % (p[0], p[1], p[2], v))
    out = tmp_path / "k.csv"
    flags = ["--method", "lm", "--no-ghosts", "--no-compact", "--terms", "first-order", "--restarts", "1",
             "--far-factor", "3", "--axis-bound", "2.5", "--threads", "1"]
    subprocess.run([cli, "fit", str(path), "-o", str(out)] + flags, check=True, stdout=subprocess.DEVNULL)
    ensemble = egk.fit(egk.read(str(path)), method="lm", ghosts=False, compact=False, terms="first-order",
                       restarts=1, far_factor=3, axis_bound=2.5, threads=1)
    assert_kernels_equal(ensemble, read_kernel_csv(out))
    stats = ensemble.stats
    assert stats["method"] == "lm" and stats["terms"] == "first-order" and stats["ghosts"] == 0
    # and the arrays themselves as the Dataset: the same kernels
    from_arrays = egk.fit(points, values, method="lm", ghosts=False, compact=False, terms="first_order",
                          restarts=1, far_factor=3, axis_bound=2.5, threads=1)
    np.testing.assert_array_equal(from_arrays.kernels, ensemble.kernels)


def test_csv_round_trip(bluntfin, bluntfin_paths, tmp_path):
    xyz, q = bluntfin_paths
    bluntfin.export(str(tmp_path / "k.csv"))
    table = read_kernel_csv(tmp_path / "k.csv")
    assert_kernels_equal(bluntfin, table)
    loaded = egk.load_kernels(egk.read(xyz, q=q), str(tmp_path / "k.csv"))
    for name in ("centers", "axes", "rotations", "values", "amplitudes", "coefficients", "gradients"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(bluntfin, name))


def test_stats(bluntfin):
    stats = bluntfin.stats
    assert stats["points"] == len(bluntfin) == 40960
    assert stats["topology"] == "cells" and stats["method"] == "pca" and stats["terms"] == "interpolating"
    assert stats["refined"] == 1
    # the boundary count: distinct points (not DUPLICATE, 1) whose kernel is flagged BOUNDARY (16)
    flags = bluntfin.flags
    assert stats["boundary"] == int(np.count_nonzero((flags & 16 != 0) & (flags & 1 == 0)))
    assert stats["unique_points"] == len(flags) - int(np.count_nonzero(flags & 1))
    assert stats["seconds_total"] > 0


def test_kernel_arrays_are_consistent(bluntfin):
    """Q = R diag(1/a^2) R^T for every kernel (egk.h), R orthonormal, a >= b >= c."""
    R, a, Q = bluntfin.rotations, bluntfin.axes, bluntfin.quadrics
    expected = np.einsum("kij,kj,klj->kil", R, 1.0 / a**2, R)
    np.testing.assert_allclose(Q, expected, rtol=1e-9, atol=1e-9 * np.abs(Q).max())
    np.testing.assert_allclose(np.einsum("kji,kjl->kil", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-9)
    assert (a[:, 0] >= a[:, 1]).all() and (a[:, 1] >= a[:, 2]).all()
    assert bluntfin.centers.flags["C_CONTIGUOUS"] and bluntfin.centers.shape == (40960, 3)


def test_dataset_borrows_arrays():
    points, values, dims = structured_grid()
    dataset = egk.Dataset(points, values, dims=dims)
    assert dataset.points is points and dataset.values is values  # no copy: egk borrows them
    assert len(dataset) == len(points) and dataset.has_values and dataset.has_cells
    ensemble = egk.fit(dataset, topology="cells")
    np.testing.assert_array_equal(ensemble.centers, points)
    np.testing.assert_array_equal(ensemble.values, values)
    assert ensemble.stats["topology"] == "cells"
    # a list of lists is converted (a copy the Dataset keeps alive)
    copied = egk.Dataset(points.tolist())
    assert copied.points is not points and not copied.has_values


def test_explicit_tetrahedra():
    """Cells given as tetrahedra: a cells fit uses exactly those, one kernel per point at the point."""
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
    cells = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])
    ensemble = egk.fit(points, np.arange(5.0), cells=cells, topology="cells")
    np.testing.assert_array_equal(ensemble.centers, points)
    assert ensemble.stats["tetrahedra"] == 2


def test_faithful_and_explicit_keywords(cloud):
    points, values = cloud
    ensemble = egk.fit(points, values, faithful=True, method="pca", threads=1)
    stats = ensemble.stats
    assert stats["method"] == "pca" and stats["energy"] == "paper" and stats["terms"] == "plain"
    assert stats["refined"] == 0 and stats["ghosts"] == 0
    np.testing.assert_array_equal(ensemble.amplitudes, 1.0)
    np.testing.assert_array_equal(ensemble.coefficients, values)


def test_refine_keywords_run_a_refinement(cloud):
    """outside_weight (egk fit --outside-weight) refines with that weight: the amplitudes equal those of
    an explicit refine() of an unrefined fit with the same option."""
    points, values = cloud
    weighted = egk.fit(points, values, outside_weight=0.5, threads=1)
    plain = egk.fit(points, values, refine=False, threads=1)
    stats = plain.refine(outside_weight=0.5, threads=1)
    assert stats["samples"] > 0 and stats["rms_after"] <= stats["rms_before"]
    np.testing.assert_array_equal(weighted.amplitudes, plain.amplitudes)
    assert not np.array_equal(weighted.amplitudes, egk.fit(points, values, threads=1).amplitudes)


def test_read_options(bluntfin_paths):
    xyz, q = bluntfin_paths
    density = egk.fit(egk.read(xyz, q=q), method="isotropic", threads=1)
    energy = egk.fit(egk.read(xyz, q=q, variable="energy", input_format="plot3d"), method="isotropic", threads=1)
    by_index = egk.fit(egk.read(xyz, q=q, variable=4), method="isotropic", threads=1)
    assert not np.array_equal(density.values, energy.values)
    np.testing.assert_array_equal(energy.values, by_index.values)
    no_values = egk.read(xyz)
    assert not no_values.has_values and len(no_values) == 40960
    with pytest.raises(egk.Error):
        egk.read(xyz, q=q, step=1)  # PLOT3D holds one step
    with pytest.raises(egk.Error):
        egk.read(xyz, q=q, cell_data="centers")  # its field is at the points


def test_plugins_and_version(cli):
    names = {(p["kind"], p["name"]) for p in egk.plugins()}
    listed = subprocess.run([cli, "plugins"], check=True, capture_output=True, text=True).stdout
    for line in listed.splitlines()[1:]:
        words = line.split()
        if words and words[0] in ("reader", "exporter"):
            assert (words[0], words[1]) in names
    assert ("reader", "plot3d") in names and ("exporter", "vdb") in names
    plot3d = next(p for p in egk.plugins() if p["name"] == "plot3d")
    assert "bin" in plot3d["extensions"] and os.path.exists(plot3d["path"])
    printed = subprocess.run([cli, "--version"], check=True, capture_output=True, text=True).stdout.split()
    assert printed[-1] == egk.version
    major, minor, patch = (int(p) for p in egk.version.split("."))
    assert egk.version_number == major * 10000 + minor * 100 + patch


def test_export_keywords(bluntfin, tmp_path):
    """Thinning keywords: every=4 writes a quarter of the kernels (ply: one vertex per kernel)."""
    bluntfin.export(str(tmp_path / "all.ply"))
    bluntfin.export(str(tmp_path / "some.ply"), every=4)
    bluntfin.export(str(tmp_path / "box.ply"), region=((-100, -100, -100), (100, 100, 100)))
    bluntfin.export(str(tmp_path / "k.txt"), format="csv")

    def vertices(path):
        with open(path, "rb") as file:
            for line in file:
                if line.startswith(b"element vertex"):
                    return int(line.split()[-1])
        raise AssertionError("no vertex count in %s" % path)

    count = len(bluntfin) - int(np.count_nonzero(bluntfin.flags & 1))  # twins are written once
    assert vertices(tmp_path / "all.ply") == count
    assert vertices(tmp_path / "some.ply") == (count + 3) // 4
    assert vertices(tmp_path / "box.ply") == count
    assert_kernels_equal(bluntfin, read_kernel_csv(tmp_path / "k.txt"))


def test_random_cloud_is_delaunay():
    points, values = random_cloud(200)
    ensemble = egk.fit(points, values, threads=1)
    assert ensemble.stats["topology"] == "delaunay" and len(ensemble) == 200

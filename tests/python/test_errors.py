"""Errors carry egk's status and message; unknown keywords are refused; progress and cancellation."""

import os

import numpy as np
import pytest

import egk
from conftest import random_cloud


def test_missing_file_is_an_io_error(tmp_path):
    missing = str(tmp_path / "nothing.bin")
    with pytest.raises(egk.IOError) as caught:
        egk.read(missing)
    error = caught.value
    assert error.status == egk.Status.IO and error.status.value == 9 and error.status.name == "IO"
    assert missing in error.message and "EGK_ERROR_IO (9)" in str(error)
    assert isinstance(error, egk.Error) and isinstance(error, OSError)


def test_status_of_bad_inputs(tmp_path):
    with pytest.raises(egk.TooFewPointsError) as caught:
        egk.fit(np.eye(3))
    assert caught.value.status == egk.Status.TOO_FEW_POINTS == 4 and caught.value.function == "egk_fit"
    flat = np.c_[np.random.default_rng(1).random((20, 2)), np.zeros(20)]
    with pytest.raises(egk.DegenerateError):
        egk.fit(flat, topology="delaunay")
    with pytest.raises(egk.NonfiniteError):
        egk.fit(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, np.inf]]))
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"\x01\x02\x03")
    with pytest.raises(egk.FormatError):
        egk.read(str(bad), input_format="plot3d")
    with pytest.raises(egk.NotFoundError):
        egk.read(str(bad), input_format="no-such-reader")


def test_option_ranges_are_the_librarys(cloud):
    points, values = cloud
    with pytest.raises(egk.InvalidArgumentError) as caught:
        egk.fit(points, values, far_factor=-1)
    assert "far_factor" in caught.value.message and caught.value.function == "egk_fit_options_check"
    ensemble = egk.fit(points, values, threads=1)
    with pytest.raises(egk.InvalidArgumentError):
        ensemble.export(os.devnull, format="glb", sphere="1x8")  # rings 2..64


def test_keywords_are_checked(cloud, tmp_path):
    points, values = cloud
    with pytest.raises(TypeError, match="'no_such_option'"):
        egk.fit(points, values, no_such_option=1)
    with pytest.raises(TypeError, match="'voxel_size'.*Ensemble.export"):
        egk.fit(points, values, voxel_size=0.1)
    with pytest.raises(TypeError, match="'no_ghosts'.*ghosts=False"):
        egk.fit(points, values, no_ghosts=True)
    # refinement's keywords without refinement would not act: refused, as the CLI refuses them
    with pytest.raises(ValueError, match="cutoff acts only with refinement"):
        egk.fit(points, values, refine=False, cutoff=0.5)
    with pytest.raises(ValueError, match="outside_weight acts only with refinement"):
        egk.fit(points, values, faithful=True, outside_weight=3)
    with pytest.raises(ValueError, match="method"):
        egk.fit(points, values, method="newton")
    with pytest.raises(ValueError, match="threads"):
        egk.fit(points, values, threads=-1)  # would wrap to 2^32 - 1 in an unsigned field
    with pytest.raises(TypeError, match="far_factor"):
        egk.fit(points, values, far_factor="2")
    ensemble = egk.fit(points, values, threads=1)
    with pytest.raises(TypeError, match="'method'.*egk.fit"):
        ensemble.export(str(tmp_path / "k.csv"), method="lm")
    with pytest.raises(TypeError, match="'colorbar'"):
        ensemble.render(colorbar=True)
    with pytest.raises(TypeError, match="'voxels'"):
        ensemble.evaluate(voxels=3)
    assert not (tmp_path / "k.csv").exists()


def test_progress_is_called_in_phase_order(cloud):
    points, values = cloud
    calls = []
    egk.fit(points, values, threads=1, progress=lambda phase, fraction: calls.append((phase, fraction)))
    phases = [phase for phase, _ in calls]
    assert set(phases) == {"triangulate", "guides", "fit"}
    order = {"triangulate": 0, "guides": 1, "fit": 2}
    assert [order[p] for p in phases] == sorted(order[p] for p in phases)
    assert all(0.0 <= f <= 1.0 for _, f in calls)


def test_progress_cancels(cloud, tmp_path):
    points, values = cloud
    seen = []

    def cancel_in_fit(phase, fraction):
        seen.append(phase)
        return phase == "fit"

    with pytest.raises(egk.CancelledError) as caught:
        egk.fit(points, values, threads=1, progress=cancel_in_fit)
    assert caught.value.status == egk.Status.CANCELLED == 7
    assert seen.count("fit") == 1  # no call after the one that cancelled

    ensemble = egk.fit(points, values, threads=1)
    out = tmp_path / "cancelled.vdb"
    with pytest.raises(egk.CancelledError):
        ensemble.export(str(out), progress=lambda phase, fraction: True)
    assert not out.exists()
    exports = []
    ensemble.export(str(out), progress=lambda phase, fraction: exports.append((phase, fraction)))
    assert out.exists() and exports[0] == ("export", 0.0) and exports[-1] == ("export", 1.0)


def test_exception_in_progress_is_raised_after_the_call(cloud):
    points, values = cloud
    calls = []

    def broken(phase, fraction):
        calls.append(phase)
        raise ZeroDivisionError("in the callback")

    with pytest.raises(ZeroDivisionError, match="in the callback"):
        egk.fit(points, values, threads=1, progress=broken)
    assert len(calls) == 1  # the exception cancelled the fit
    # and the package is still usable
    assert len(egk.fit(points, values, threads=1)) == len(points)


def test_progress_must_be_callable(cloud):
    points, values = cloud
    with pytest.raises(TypeError, match="progress"):
        egk.fit(points, values, progress=3)


def test_warm_start(cloud):
    points, values = cloud
    cold = egk.fit(points, values, method="lm", threads=1)
    moved = points + 0.001 * np.random.default_rng(5).standard_normal(points.shape)
    warm = egk.fit(moved, values, method="lm", warm_start=cold, threads=1)
    again = egk.fit(moved, values, method="lm", threads=1)
    assert warm.stats["iterations"] < again.stats["iterations"]
    with pytest.raises(TypeError):
        egk.fit(moved, values, warm_start="cold")
    with pytest.raises(egk.InvalidArgumentError):
        egk.fit(random_cloud(50)[0], warm_start=cold)  # another number of points

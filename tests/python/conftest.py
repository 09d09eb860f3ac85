"""Fixtures of the Python package's tests (tests/python.cmake runs them with PYTHONPATH=build/python,
EGK_CLI = the egk program, EGK_DATA_DIR = the paper's datasets, EGK_INCLUDE_DIR = egk.h's folder and
--basetemp under the test's binary folder)."""

import os

import numpy as np
import pytest

import egk


def _env(name):
    value = os.environ.get(name)
    assert value, "%s is not set (run through ctest, tests/python.cmake)" % name
    return value


@pytest.fixture(scope="session")
def cli():
    return _env("EGK_CLI")


@pytest.fixture(scope="session")
def include_dir():
    return _env("EGK_INCLUDE_DIR")


@pytest.fixture(scope="session")
def bluntfin_paths():
    data = _env("EGK_DATA_DIR")
    xyz, q = os.path.join(data, "bluntfinxyz.bin"), os.path.join(data, "bluntfinq.bin")
    assert os.path.exists(xyz) and os.path.exists(q), "Blunt Fin not found in %s" % data
    return xyz, q


@pytest.fixture(scope="session")
def bluntfin(bluntfin_paths):
    """The Blunt Fin fitted with the defaults, once per pytest run."""
    xyz, q = bluntfin_paths
    return egk.fit(egk.read(xyz, q=q))


def random_cloud(count=300, seed=7):
    """Points in the unit cube and a smooth field on them."""
    rng = np.random.default_rng(seed)
    points = rng.random((count, 3))
    values = np.sin(3 * points[:, 0]) + points[:, 1] * points[:, 2]
    return points, values


@pytest.fixture
def cloud():
    return random_cloud()


def structured_grid(nx=6, ny=5, nz=4):
    """A sheared structured grid, i fastest (PLOT3D order), with a field on it."""
    i, j, k = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    x = i + 0.3 * j
    y = j + 0.1 * k * k
    z = k + 0.2 * i
    points = np.stack([a.ravel(order="F") for a in (x, y, z)], axis=1).astype(float)
    values = points[:, 0] - 2 * points[:, 2]
    return points, values, (nx, ny, nz)

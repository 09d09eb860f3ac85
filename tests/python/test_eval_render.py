"""evaluate / sample / render / update_values against independent computations: the reconstruction
contract of egk.h in numpy, the kernels' closed-form integrals, and a fresh fit."""

import numpy as np
import pytest

import egk
from conftest import random_cloud

SKIPPED = 1 | 64  # EGK_KERNEL_DUPLICATE, EGK_KERNEL_GHOST_POINT take no part in the field


def contract(ensemble, x, cutoff=1e-3):
    """egk.h's reconstruction contract, in numpy from the kernel arrays alone: (field, weight)."""
    keep = (ensemble.flags & SKIPPED) == 0
    centers, Q = ensemble.centers[keep], ensemble.quadrics[keep]
    amplitude, coefficient = ensemble.amplitudes[keep], ensemble.coefficients[keep]
    gradient, values = ensemble.gradients[keep], ensemble.values[keep]
    d = x[:, None, :] - centers[None, :, :]  # (points, kernels, 3)
    q = np.einsum("pki,kij,pkj->pk", d, Q, d)
    g = 0.25**q
    w = np.where(g < cutoff, 0.0, amplitude[None, :] * g)
    weight = w.sum(axis=1)
    numerator = (w * (coefficient[None, :] + np.einsum("pki,ki->pk", d, gradient))).sum(axis=1)
    lo, hi = values.min(), values.max()
    with np.errstate(invalid="ignore", divide="ignore"):
        field = np.clip(numerator / weight, lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    return np.where(weight > 0, field, 0.0), weight


@pytest.fixture(scope="module")
def unrefined():
    points, values = random_cloud(300)
    return egk.fit(points, values, refine=False, threads=1)


def test_sample_equals_the_contract(unrefined):
    x = np.random.default_rng(3).uniform(-0.1, 1.1, (500, 3))
    values, weights = unrefined.sample(x, weights=True)
    field, weight = contract(unrefined, x)
    np.testing.assert_allclose(weights, weight, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(values, field, rtol=1e-9, atol=1e-9)
    assert (weight > 0).sum() > 400  # most points inside the kernels' reach


def test_evaluate_equals_sample(bluntfin):
    volume = bluntfin.evaluate(grid=12)
    assert volume.dims == (12, 12, 12) and volume.density.shape == (12, 12, 12)
    x, y, z = volume.coordinates()
    grid = np.stack(np.meshgrid(x, y, z, indexing="ij"), axis=-1).reshape(-1, 3)
    values, weights = bluntfin.sample(grid, weights=True)
    np.testing.assert_allclose(volume.weight.reshape(-1), weights, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(volume.density.reshape(-1), values, rtol=1e-9,
                               atol=1e-9 * np.ptp(bluntfin.values))
    # value_sum / weight is the density where the weight counts (egk.h: weight > 1e-9, then clamped)
    inside = volume.inside.astype(bool)
    assert set(np.unique(volume.inside)) <= {0.0, 1.0} and inside.any() and not inside.all()
    assert np.isfinite(volume.linear[inside]).all()
    stats = volume.stats
    assert stats["inside_points"] == int(inside.sum()) and 0 < stats["S"] < 1


def test_evaluate_grid_keywords(unrefined):
    box = ((0.1, 0.2, 0.3), (0.9, 0.8, 0.7))
    by_resolution = unrefined.evaluate(bounds=box, resolution=(5, 4, 3), fields=["density"])
    assert by_resolution.dims == (5, 4, 3) and list(by_resolution.fields) == ["density"]
    np.testing.assert_allclose(by_resolution.origin, box[0])
    np.testing.assert_allclose([c[-1] for c in by_resolution.coordinates()], box[1])
    by_spacing = unrefined.evaluate(bounds=box, spacing=0.2, fields=["density"])
    assert by_spacing.dims == (5, 4, 3)
    explicit = unrefined.evaluate(dims=(5, 4, 3), origin=box[0], spacing=(0.2, 0.2, 0.2), density_only=True)
    np.testing.assert_array_equal(explicit.density, by_spacing.density)
    assert set(explicit.fields) == {"density", "weight", "value_sum"}
    x, y, z = explicit.coordinates()
    grid = np.stack(np.meshgrid(x, y, z, indexing="ij"), axis=-1).reshape(-1, 3)
    field, _ = contract(unrefined, grid)
    np.testing.assert_allclose(explicit.density.reshape(-1), field, rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError):
        unrefined.evaluate(grid=8, dims=(2, 2, 2))
    with pytest.raises(ValueError):
        unrefined.evaluate(fields=["densities"])


def test_update_values_equals_a_fresh_fit():
    """egk_ensemble_set_values gives the kernels a fresh fit with the new values has (the shapes do not
    depend on the values)."""
    points, values = random_cloud(300)
    ensemble = egk.fit(points, values, threads=1)
    new_values = 2 * points[:, 0] - points[:, 2] ** 2
    ensemble.centers  # read before the update: the arrays must be read again after it
    ensemble.update_values(new_values)
    fresh = egk.fit(points, new_values, threads=1)
    np.testing.assert_array_equal(ensemble.values, new_values)
    for name in ("axes", "rotations", "amplitudes"):
        np.testing.assert_array_equal(getattr(ensemble, name), getattr(fresh, name))
    np.testing.assert_allclose(ensemble.coefficients, fresh.coefficients, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ensemble.gradients, fresh.gradients, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError):
        ensemble.update_values(new_values[:-1])
    with pytest.raises(egk.NonfiniteError):
        ensemble.update_values(np.full(len(points), np.nan))


def test_xray_integrates_the_kernels(unrefined):
    """X-ray pixels are line integrals: their sum times the pixel area is the kernels' volume integral,
    amplitude (pi / ln 4)^(3/2) a b c each, and with the coefficient as factor for the value channel
    (the gradient term integrates to 0)."""
    size = dict(size="160x160", zoom=0.6, clip=False)
    weight, info = unrefined.render(channel="weight", info=True, **size)
    value = unrefined.render(channel="value", **size)
    assert weight.shape == (160, 160) and weight.dtype == np.float64 and info["width"] == 160
    keep = (unrefined.flags & SKIPPED) == 0
    volumes = (np.pi / np.log(4)) ** 1.5 * np.prod(unrefined.axes[keep], axis=1) * unrefined.amplitudes[keep]
    area = info["pixel_size"] ** 2
    assert weight.sum() * area == pytest.approx(volumes.sum(), rel=0.02)
    assert value.sum() * area == pytest.approx((volumes * unrefined.coefficients[keep]).sum(), rel=0.02)
    assert weight[0, 0] == 0 and weight[80, 80] > 0  # the border lies outside the zoomed-out cloud


def test_render_images(unrefined):
    xray = unrefined.render(size=(64, 48))
    assert xray.shape == (48, 64, 4) and xray.dtype == np.uint8 and (xray[:, :, 3] == 255).all()
    composite = unrefined.render(mode="composite", size="40x30", sheets=16, tf="grey", background=(1, 0, 0))
    assert composite.shape == (30, 40, 4)
    assert tuple(composite[0, 0, :3]) == (255, 0, 0)  # the background shows at a corner
    assert composite[15, 20, 3] > 0  # the volume is opaque in the middle
    normalised = unrefined.render(size="32x32", channel="normalised", azimuth=90, elevation=0, perspective=30)
    assert normalised.shape == (32, 32) and np.isfinite(normalised).all()
    with pytest.raises(ValueError):
        unrefined.render(mode="composite", channel="weight")
    with pytest.raises(egk.InvalidArgumentError):
        unrefined.render(size="0x10")

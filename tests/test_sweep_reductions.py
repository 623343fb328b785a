"""The sweep's reductions: the error maps reduced over modes pose by pose against a flat
reduction of the public per-pose functions and the SVD, the bitmask reductions in blocks."""

import numpy as np
import pytest

import jaxik
import jaxik._workspace as W

# 13 x 11 cells, 7 alphas, 300-pose chunks: one compiled sweep shape for the file.
KW = dict(x=(-1, 2, 13), y=(-1, 2, 11), alpha=(-3, 3, 7), chunk_poses=300)


def _flat_reduction(robot, ws):
    """The error maps from the public per-pose functions: every mode's RMS positioning error
    and condition number stacked (nx, ny, na * 8), then one argmin / min over (alpha, mode)."""
    X, Y, A = np.meshgrid(ws.x, ws.y, ws.alpha, indexing="ij")
    sol = jaxik.ik(robot, X, Y, A)
    valid = np.asarray(sol.valid)
    q = np.where(valid[..., None], np.asarray(sol.q), 0.0)
    at = (X[..., None], Y[..., None], A[..., None])
    err = np.where(valid, np.asarray(jaxik.positioning_error(robot, q, *at)), np.inf).reshape(X.shape[:2] + (-1,))
    cond = np.where(valid, np.asarray(jaxik.singularity(robot, q, *at).cond), np.inf).reshape(X.shape[:2] + (-1,))
    k = np.argmin(err, -1)
    best = np.take_along_axis(err, k[..., None], -1)[..., 0]
    found = np.isfinite(best)
    return best, np.where(found, ws.alpha[k // 8], np.nan), np.where(found, k % 8, -1), cond.min(-1)


@pytest.mark.slow
def test_error_maps_equal_a_flat_reduction():
    """Reduced over the modes pose by pose, then over alpha (no (c, na, nm) stacks): the same
    maps as a flat reduction of the public functions, the condition number as the SVD's."""
    robot = jaxik.Manipulator.symmetric(crank=0.9, coupler=1.1)
    ws = jaxik.sweep(robot, **KW)
    best, alpha, mode, cond = _flat_reduction(robot, ws)
    assert np.isfinite(best).any() and not np.isfinite(best).all()
    np.testing.assert_allclose(ws.best_error, best, rtol=1e-12)
    np.testing.assert_array_equal(ws.best_alpha, alpha)
    np.testing.assert_array_equal(ws.best_mode, mode)
    np.testing.assert_allclose(ws.best_cond, cond, rtol=1e-6)


def test_bitmask_reductions_in_blocks(monkeypatch):
    """summary, maximal, dexterous and constant_orientation, block by block (3 x rows a block
    here), equal the whole-array NumPy reductions."""
    rng = np.random.default_rng(3)
    ws = jaxik.Workspace(jaxik.Manipulator.paper(), np.arange(7.0), np.arange(5.0), np.linspace(0, 1, 4),
                         np.array([1, 4, 6], np.int8), rng.integers(0, 8, (7, 5, 4)).astype(np.uint8),
                         *[np.zeros(s) for s in ((7, 5, 3), (7, 5, 3, 3), (7, 5, 3, 3), (7, 5), (7, 5))],
                         np.full((7, 5), -1, np.int8), np.zeros((7, 5)))
    ws.reachable[:, :, 1] |= 1  # some cell dexterous in mode 1
    monkeypatch.setattr(W, "BLOCK_POSES", 3 * 5 * 4)
    assert [b.stop for b in ws._row_blocks()] == [3, 6, 7]
    r = ws.reachable
    for k, m in enumerate(ws.modes):
        bit = (r >> k) & 1 == 1
        assert np.array_equal(ws.maximal(m), bit.any(2)) and np.array_equal(ws.dexterous(m), bit.all(2))
        assert np.array_equal(ws.constant_orientation(2, m), bit[:, :, 2])
        assert ws.summary()["reachable_per_mode"][int(m)] == pytest.approx(bit.mean(), abs=1e-15)
    assert np.array_equal(ws.maximal(), (r != 0).any(2)) and np.array_equal(ws.dexterous(), (r != 0).all(2))
    assert ws.dexterous(1).any() and not ws.dexterous(1).all()
    assert ws.summary()["reachable_any"] == pytest.approx((r != 0).mean(), abs=1e-15)


@pytest.mark.slow
def test_float32_error_maps_in_any_unit():
    """The float32 sweep's best error and condition number equal float64's for a robot in
    units of 1e4 and 2e-4, where the RMS error's squares (length^10) and the condition number's
    fourth powers of M^T M would leave float32's range unless scaled."""
    robot = jaxik.Manipulator(base=[[0.1, -0.05], [1.1, 0.1], [0.4, 0.95]], crank=[0.8, 0.9, 1.0],
                              coupler=[1.0, 0.85, 0.95], platform=[[-0.25, -0.1], [0.2, -0.15], [0.05, 0.3]])
    ref = jaxik.sweep(robot, **KW)
    assert np.isfinite(ref.best_error).sum() > 20
    for unit in (1e4, 2e-4):
        r = jaxik.Manipulator(base=robot.base * unit, crank=robot.crank * unit, coupler=robot.coupler * unit,
                              platform=robot.platform * unit)
        kw = dict(KW, x=tuple(v * unit if i < 2 else v for i, v in enumerate(KW["x"])),
                  y=tuple(v * unit if i < 2 else v for i, v in enumerate(KW["y"])))
        ws = jaxik.sweep(r, dtype=np.float32, **kw)
        both = np.isfinite(ref.best_error) & np.isfinite(ws.best_error)
        assert both.sum() >= np.isfinite(ref.best_error).sum() - 2  # cells on the reach edge may flip
        np.testing.assert_allclose(ws.best_error[both] / unit, ref.best_error[both], rtol=1e-3)
        np.testing.assert_allclose(ws.best_cond[both], ref.best_cond[both], rtol=1e-3)

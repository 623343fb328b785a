"""Issue 22, the sweep at scale: the pruned least condition number against every
configuration's closed form and the SVD, the bitmask reductions in blocks."""

import numpy as np
import pytest

import jaxik
import jaxik._workspace as W

# The compiled shape of test_maps_match_pointwise_ik (13 x 11 cells, 7 alphas, 300-pose chunks).
KW = dict(x=(-1, 2, 13), y=(-1, 2, 11), alpha=(-3, 3, 7), chunk_poses=300)


def _sweep_with(monkeypatch, robot, cond_batch):
    run = W._reduce_chunks
    monkeypatch.setattr(W, "_reduce_chunks", lambda *a: run(*a, cond_batch=cond_batch))
    try:
        return jaxik.sweep(robot, **KW)
    finally:
        monkeypatch.setattr(W, "_reduce_chunks", run)


def test_pruned_condition_equals_every_configuration(monkeypatch):
    """The default (candidates by bounds, one pass) and three candidates per pass (many
    passes) give the same maps; their least condition number equals the minimum of the
    closed form over every configuration (what the sweep computed before) to rounding, and
    the SVD's of jaxik.singularity to its accuracy."""
    import jax.numpy as jnp

    from jaxik._jacobians import condition_every_mode
    from jaxik._legs import branch_rows, leg_geometry

    robot = jaxik.Manipulator.symmetric(crank=0.9, coupler=1.1)
    pruned = jaxik.sweep(robot, **KW)
    passes = _sweep_with(monkeypatch, robot, 3)
    for name in jaxik.Workspace._ARRAYS:
        assert np.array_equal(getattr(pruned, name), getattr(passes, name), equal_nan=True), name
    X, Y, A = np.meshgrid(pruned.x, pruned.y, pruned.alpha, indexing="ij")
    legs, _ = leg_geometry(robot, jnp.asarray(X), jnp.asarray(Y), jnp.asarray(A))
    every = np.asarray(condition_every_mode(*branch_rows(legs), pruned.length))       # (13, 11, 7, 8)
    sol = jaxik.ik(robot, X, Y, A)
    valid = np.asarray(sol.valid)
    least = np.where(valid, every, np.inf).reshape(13, 11, -1).min(-1)
    found = np.isfinite(least)
    assert found.any() and not found.all()
    np.testing.assert_allclose(pruned.best_cond, least, rtol=1e-12)
    qq = np.where(valid[..., None], np.asarray(sol.q), 0.0)
    cond = np.where(valid, jaxik.singularity(robot, qq, X[..., None], Y[..., None], A[..., None]).cond, np.inf)
    np.testing.assert_allclose(pruned.best_cond, cond.reshape(13, 11, -1).min(-1), rtol=1e-6)


def test_condition_bounds_hold_and_are_tight_somewhere(rng):
    """lo <= cond^2 <= hi against the SVD on random configurations of a random robot, every
    mode; both bounds are reached to 1% on some configurations (not vacuous)."""
    import jax.numpy as jnp

    from jaxik._jacobians import characteristic_length, condition_bounds_every_mode
    from jaxik._legs import LegTerms, branch_rows, leg_geometry

    robot = jaxik.Manipulator(base=rng.uniform(-1, 1, (3, 2)) * [1, 0.8] + [[0, 0], [1.2, 0], [0.5, 1.1]],
                              crank=rng.uniform(0.7, 1.1, 3), coupler=rng.uniform(0.8, 1.2, 3),
                              platform=rng.uniform(-0.3, 0.3, (3, 2)))
    n = 4000
    x, y, al = rng.uniform(-0.5, 1.5, n), rng.uniform(-0.5, 1.5, n), rng.uniform(-np.pi, np.pi, n)
    length = float(characteristic_length(robot))
    legs, _ = leg_geometry(robot, jnp.asarray(x), jnp.asarray(y), jnp.asarray(al))
    rows, b = branch_rows(legs)
    lo, hi = (np.stack(v, -1) for v in condition_bounds_every_mode(rows, b, length))
    sol = jaxik.ik(robot, x, y, al)
    ok = np.array(sol.valid)
    qq = np.where(ok[..., None], np.asarray(sol.q), 0.0)
    c2 = np.asarray(jaxik.singularity(robot, qq, x[:, None], y[:, None], al[:, None], length=length).cond) ** 2
    ok &= c2 < 1e8
    assert ok.mean() > 0.2
    assert np.all(lo[ok] <= c2[ok] * (1 + 1e-9)) and np.all(c2[ok] <= hi[ok] * (1 + 1e-9))
    assert np.max(lo[ok] / c2[ok]) > 0.99 and np.min(hi[ok] / c2[ok]) < 1.01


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

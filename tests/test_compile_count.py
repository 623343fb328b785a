"""Batch-size buckets: the public batched functions pad a flat batch to a few sizes, so that new
batch lengths reuse a compiled kernel; the results are those of the unpadded call (the same
function under the caller's jit, which sees the exact shapes and pads nothing)."""

import contextlib

import jax
import jax.monitoring
import jax.numpy as jnp
import numpy as np
import pytest

import jaxik
from jaxik import _buckets, _fk, _ik

#: Ten batch shapes of 1 to 16 poses: three buckets (1, 8 and 16).
SHAPES = [(), (1,), (3,), (2, 3), (7,), (9,), (3, 4), (13,), (15,), (2, 1, 8)]


@contextlib.contextmanager
def compiles():
    """The names of the XLA computations compiled inside the block (one entry per compile,
    whether or not the persistent cache then had it)."""
    names = []

    def on_duration(event, seconds, fun_name=None, **kwargs):
        if event.endswith("backend_compile_duration"):
            names.append(fun_name)

    jax.monitoring.register_event_duration_secs_listener(on_duration)
    try:
        yield names
    finally:
        jax.monitoring.unregister_event_duration_listener(on_duration)


def _robot():
    return jaxik.Manipulator(base=[[0.0, 0.0], [1.1, 0.05], [0.45, 0.95]], crank=[0.9, 1.05, 0.95],
                             coupler=[1.0, 0.85, 1.1], platform=[[-0.3, 0.02], [0.16, -0.27], [0.12, 0.25]])


def _poses(rng, shape, dtype=np.float64):
    return tuple(np.asarray(v, dtype) for v in (rng.uniform(0.1, 0.9, shape), rng.uniform(0.1, 0.8, shape),
                                                rng.uniform(-3, 3, shape)))


def test_bucket_sizes_cover_every_length_with_bounded_padding():
    sizes = [_buckets.bucket_size(n) for n in range(_buckets.PAD_LIMIT + 3)]
    n = np.arange(len(sizes))
    assert np.all(np.diff(sizes) >= 0) and np.all(sizes >= n)
    assert sizes[:2] == [0, 1] and set(sizes[2:_buckets.MIN_BUCKET + 1]) == {_buckets.MIN_BUCKET}
    big = n > _buckets.POW2_LIMIT
    assert np.all(np.asarray(sizes)[big] <= 1.25 * n[big] + 1)       # at most a quarter more
    assert sizes[-2:] == [_buckets.PAD_LIMIT + 1, _buckets.PAD_LIMIT + 2]  # large batches: exact
    assert len(set(sizes)) < 40                                          # few kernels in all


def test_ten_batch_sizes_compile_three_ik_kernels():
    robot, rng = _robot(), np.random.default_rng(0)
    _ik._ik.clear_cache()
    with compiles() as names:
        for shape in SHAPES:
            sol = jaxik.ik(robot, *_poses(rng, shape))
            assert sol.q.shape == shape + (8, 3) and sol.valid.shape == shape + (8,)
    assert names.count("jit(_ik)") == 3, names
    assert len(names) == 3, names  # nothing else compiles per shape either


def test_ten_batch_sizes_compile_two_fk_kernels():
    robot, rng = _robot(), np.random.default_rng(1)
    _fk._fk.clear_cache()
    shapes = [s for s in SHAPES if int(np.prod(s)) <= 8] + [(4, 2), (5,), (6,), (2, 2, 2), (2,)]  # 1 and 8
    with compiles() as names:
        for shape in shapes:
            q = rng.uniform(-np.pi, np.pi, shape + (3,))
            assert jaxik.fk(robot, q).pose.shape == shape + (6, 3)
    assert len(shapes) == 10 and names.count("jit(_fk)") == 2, names


def test_ten_batch_sizes_compile_one_position_kernel():
    """ik_position solves blocks of batch_size points; cutting them back compiles nothing."""
    robot, rng = _robot(), np.random.default_rng(4)
    with compiles() as names:
        for shape in SHAPES:
            x, y, _ = _poses(rng, shape)
            sol = jaxik.ik_position(robot, x, y, method="crank")
            assert sol.q.shape == shape + (3,) and sol.rule.shape == shape
    assert names.count("jit(solve_block)") <= 1 and len(names) - names.count("jit(solve_block)") <= 1, names
    x, y, _ = _poses(rng, (3, 5))
    _assert_same(jaxik.ik_position(robot, x, y, method="crank"),
                 jax.jit(lambda x, y: jaxik.ik_position(robot, x, y, method="crank"))(x, y))


def _assert_same(got, want, rounding=0.0):
    """Equal shapes and dtypes, values bitwise (rounding=0) or within rounding x the array's
    largest magnitude."""
    for g, w in zip(jax.tree.leaves(got), jax.tree.leaves(want), strict=True):
        assert g.shape == w.shape and g.dtype == w.dtype
        g, w = np.asarray(g), np.asarray(w)
        if rounding and w.dtype.kind == "f":
            np.testing.assert_array_equal(np.isnan(g), np.isnan(w))
            np.testing.assert_allclose(g, w, rtol=rounding, atol=rounding * np.nanmax(np.abs(w)))
        else:
            np.testing.assert_array_equal(g, w)


def _batch(dtype, seed=2):
    robot, rng = _robot(), np.random.default_rng(seed)
    x, y, a = _poses(rng, (3, 5), dtype)
    sol = jaxik.ik(robot, x, y, a)
    return robot, np.where(np.asarray(sol.valid)[..., None], np.asarray(sol.q), 0.0)[:, :, 0], x, y, a


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_padded_results_equal_the_unpadded_call(dtype):
    """Bitwise (the padding repeats the last pose, so no batch-wide choice such as the sin/cos
    branch changes), but for the torques, whose linear solves XLA fuses differently per shape:
    to rounding times their conditioning."""
    robot, q, x, y, a = _batch(dtype)
    w = np.asarray([1.0, -0.5, 0.2], dtype)
    checks = [
        (lambda x, y, a: jaxik.ik(robot, x, y, a, reasons=True, elbow=True), (x, y, a), 0),
        (lambda q, x, y, a: jaxik.closure_residual(robot, q, x, y, a), (q, x, y, a), 0),
        (lambda q, x, y, a: jaxik.jacobians(robot, q, x, y, a), (q, x, y, a), 0),
        (lambda q, x, y, a: jaxik.forward_jacobian(robot, q, x, y, a), (q, x, y, a), 0),
        (lambda q, x, y, a: jaxik.singularity(robot, q, x, y, a), (q, x, y, a), 0),
        (lambda q, x, y, a: jaxik.positioning_error(robot, q, x, y, a), (q, x, y, a), 0),
        (lambda q, x, y, a: jaxik.joint_torques(robot, q, x, y, a, w), (q, x, y, a), 0),
        (lambda x, y, a: jaxik.pose_torques(robot, x, y, a, w), (x, y, a), 1e-12 if dtype == np.float64 else 1e-4),
    ]
    for f, args, rounding in checks:
        got = f(*args)
        assert all(v.shape[:2] == (3, 5) for v in jax.tree.leaves(got))
        _assert_same(got, jax.jit(f)(*args), rounding)


@pytest.mark.slow
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_padded_fk_equals_the_unpadded_call(dtype):
    """The root finder's iteration count is the batch's: repeating a point keeps it. Six poses,
    padded to the bucket of 8 that the ten-sizes test compiles too."""
    robot, q, _, _, _ = _batch(dtype)
    q = q[:2, :3]
    f = lambda q: jaxik.fk(robot, q)
    _assert_same(f(q), jax.jit(f)(q), 0 if dtype == np.float64 else 1e-6)


def test_no_padding_under_a_trace_and_gradients_match_finite_differences():
    robot, rng = _robot(), np.random.default_rng(3)
    x, y, a = _poses(rng, (5,))
    jaxpr = str(jax.make_jaxpr(lambda x: jaxik.ik(robot, x, y, a).q)(x))
    assert "f64[5]" in jaxpr and "f64[8]" not in jaxpr
    valid = np.asarray(jaxik.ik(robot, x, y, a).valid)
    loss = lambda x: jnp.sum(jnp.where(valid[..., None], jnp.sin(jaxik.ik(robot, x, y, a).q), 0.0))
    g = np.asarray(jax.grad(loss)(x))
    h = 1e-6
    fd = [(float(loss(x + h * e)) - float(loss(x - h * e))) / (2 * h) for e in np.eye(5)]
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-8)

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxik

GOOD = dict(base=[[0, 0], [1, 0], [0.5, 0.8]], crank=[1, 1, 1], coupler=[1, 1, 1],
            platform=[[-0.3, 0], [0.15, -0.26], [0.15, 0.26]])


@pytest.mark.parametrize("change, msg", [
    (dict(base=[[0, 0], [1, 0]]), r"base must have shape \(3, 2\)"),
    (dict(crank=[1, 1]), r"crank must have shape \(3,\)"),
    (dict(platform=np.zeros((3, 3))), "platform must have shape"),
    (dict(crank=[1, 0, 1]), "crank lengths must be positive"),
    (dict(coupler=[1, -1, 1]), "coupler lengths must be positive"),
    (dict(coupler=[1, np.nan, 1]), "coupler has non-finite"),
    (dict(base=[[0, 0], [0, 0], [0.5, 0.8]]), "base points 0 and 1 coincide"),
    (dict(base="abc"), "base must be a real array"),
    (dict(joint_limits=[[1, 0], [0, 1], [0, 1]]), "joint_limits"),
    (dict(joint_limits=[[0, 7], [0, 1], [0, 1]]), "joint_limits"),
])
def test_invalid_geometry_raises(change, msg):
    with pytest.raises(ValueError, match=msg):
        jaxik.Manipulator(**{**GOOD, **change})


def test_symmetric_validation():
    with pytest.raises(ValueError, match="base_side"):
        jaxik.Manipulator.symmetric(base_side=-1)
    with pytest.raises(ValueError, match="platform_radius"):
        jaxik.Manipulator.symmetric(platform_radius=0)


def test_paper_layout_matches_conventions():
    r = jaxik.Manipulator.paper()
    np.testing.assert_allclose(r.base, [[0, 0], [1, 0], [0.5, np.sqrt(3) / 2]], atol=1e-15)
    np.testing.assert_allclose(r.crank, 1) and np.testing.assert_allclose(r.coupler, 1)
    # alpha is the direction from vertex a to S; the platform side is sqrt(3) l3.
    a = np.asarray(jaxik.platform_vertices(r, 0.0, 0.0, 0.4))
    np.testing.assert_allclose(-a[0], 0.3 * np.array([np.cos(0.4), np.sin(0.4)]), atol=1e-15)
    for i, j in ((0, 1), (1, 2), (0, 2)):
        np.testing.assert_allclose(np.linalg.norm(a[i] - a[j]), np.sqrt(3) * 0.3, atol=1e-15)
    # At alpha = pi/6 the platform is homothetic to the base: b - a parallel to M - O.
    a = np.asarray(jaxik.platform_vertices(r, 0.2, 0.1, np.pi / 6))
    d = a[1] - a[0]
    assert abs(d[1]) < 1e-15 and d[0] > 0


def test_scalar_lengths_broadcast_and_pytree_roundtrip():
    r = jaxik.Manipulator(GOOD["base"], 1.0, 0.8, GOOD["platform"])
    np.testing.assert_array_equal(r.coupler, [0.8, 0.8, 0.8])
    leaves, tree = jax.tree.flatten(r)
    assert len(leaves) == 4  # joint_limits None contributes no leaf
    r2 = jax.tree.unflatten(tree, leaves)
    assert isinstance(r2, jaxik.Manipulator)
    assert jaxik.Manipulator(**r.to_dict()).to_dict() == r.to_dict()


def test_gradient_flows_into_link_lengths():
    def f(r):
        return jnp.sum(jaxik.ik(r, 0.5, 0.3, 0.2, mode=0).q)

    g = jax.grad(f)(jaxik.Manipulator.paper())
    assert isinstance(g, jaxik.Manipulator)
    assert np.all(np.isfinite(g.crank)) and np.any(g.crank != 0)


def test_construction_inside_jit_checks_shapes():
    @jax.jit
    def f(l1):
        r = jaxik.Manipulator(GOOD["base"], l1, jnp.ones(3), GOOD["platform"])
        return jaxik.ik(r, 0.5, 0.3, 0.2, mode=0).q

    assert f(jnp.ones(3)).shape == (3,)
    with pytest.raises(ValueError, match="crank must have shape"):
        f(jnp.ones(2))


def test_elbows_shape():
    r = jaxik.Manipulator.paper()
    A = jaxik.elbows(r, np.zeros((4, 3)))
    assert A.shape == (4, 3, 2)
    np.testing.assert_allclose(A[0], np.asarray(r.base) + [[1, 0]] * 3, atol=1e-15)


def test_platform_vertices_of_integer_and_mixed_inputs():
    """Integer poses are floats (an integer alpha once truncated the platform to zeros), and
    the vertices sit at |p_i| from S in float32 as in float64."""
    r = jaxik.Manipulator.paper()
    want = np.asarray(jaxik.platform_vertices(r, 0.0, 0.0, 0.0))
    for args in ((0, 0, 0), (0.0, 0.0, 0), (0, 0, 0.0)):
        np.testing.assert_allclose(jaxik.platform_vertices(r, *args), want, rtol=0, atol=1e-15)
    assert np.abs(want).max() > 0.1
    f32 = jaxik.platform_vertices(r, np.float32(0.3), np.float32(0.2), np.float32(0.5))
    assert f32.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(np.asarray(f32, float) - [0.3, 0.2], axis=-1),
                               np.linalg.norm(r.platform, axis=-1), rtol=1e-6)

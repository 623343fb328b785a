"""Input rules shared by every public function (CONVENTIONS.md "How the public API takes its
arguments"): refused dtypes and modes raise ValueError before any work; lists act like numpy."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxik

ROBOT = jaxik.Manipulator.paper()
Q = np.array([-1.1234781432, 0.9109618645, 3.0115624031])


@pytest.mark.parametrize("dtype", [np.float16, jnp.bfloat16, np.complex64, np.complex128])
def test_unsupported_dtypes_are_refused_by_name(dtype):
    x = np.asarray([0.5, 0.6]).astype(dtype)
    calls = {
        "ik": lambda: jaxik.ik(ROBOT, x, 0.3, 0.2),
        "fk": lambda: jaxik.fk(ROBOT, np.asarray(Q).astype(dtype)),
        "fk_track": lambda: jaxik.fk_track(ROBOT, np.asarray(Q).astype(dtype), [0.5, 0.3, 0.2]),
        "jacobians": lambda: jaxik.jacobians(ROBOT, Q, x, 0.3, 0.2),
        "ik_position": lambda: jaxik.ik_position(ROBOT, x, 0.3),
        "ik_path": lambda: jaxik.ik_path(ROBOT, np.zeros((4, 3)).astype(dtype), 0),
        "position_path": lambda: jaxik.position_path(ROBOT, x, np.asarray([0.3, 0.3])),
        "calibrate": lambda: jaxik.calibrate(ROBOT, np.zeros((10, 3)).astype(dtype), np.zeros((10, 3))),
    }
    for name, call in calls.items():
        with pytest.raises(ValueError, match=f"{name}: .*(float32 or float64)"):
            call()


@pytest.mark.parametrize("mode", [(1.5, 1, 1), (1, 1, 0), (2, -1, 1), ("+", "-", "+"), (True, 1, 1), 8, -1, 1.0])
def test_modes_other_than_an_index_or_signs_are_refused(mode):
    with pytest.raises(ValueError, match="mode"):
        jaxik.ik(ROBOT, 0.5, 0.3, 0.2, mode=mode)


@pytest.mark.slow
def test_sign_triples_of_any_numeric_type_select_their_mode():
    for m, signs in enumerate(jaxik.MODES):
        for form in (tuple(int(s) for s in signs), np.asarray(signs, float), list(signs)):
            a = jaxik.ik(ROBOT, 0.5, 0.3, 0.2, mode=form).q
            b = jaxik.ik(ROBOT, 0.5, 0.3, 0.2).q[m]
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_python_lists_act_like_numpy_arrays():
    xs, ys, al = [0.5, 0.6, 0.45], [0.3, 0.3, 0.35], [0.2, 0.2, -0.1]
    a = jaxik.ik(ROBOT, xs, ys, al)
    b = jaxik.ik(ROBOT, np.asarray(xs), np.asarray(ys), np.asarray(al))
    np.testing.assert_array_equal(np.asarray(a.q), np.asarray(b.q))
    np.testing.assert_array_equal(np.asarray(jaxik.closure_residual(ROBOT, [list(Q)], xs, ys, al)),
                                  np.asarray(jaxik.closure_residual(ROBOT, Q[None], np.asarray(xs), np.asarray(ys),
                                                                    np.asarray(al))))
    np.testing.assert_array_equal(np.asarray(jaxik.fk(ROBOT, list(Q)).pose), np.asarray(jaxik.fk(ROBOT, Q).pose))
    with pytest.raises(ValueError, match="ik: x must be a real number or array"):
        jaxik.ik(ROBOT, [0.5, [0.6, 0.7]], 0.3, 0.2)


def test_options_are_keyword_only():
    with pytest.raises(TypeError):
        jaxik.ik(ROBOT, 0.5, 0.3, 0.2, None, True)          # elbow
    with pytest.raises(TypeError):
        jaxik.fk_track(ROBOT, Q, [0.5, 0.3, 0.2], 8)        # iters
    with pytest.raises(TypeError):
        jaxik.positioning_error(ROBOT, Q, 0.5, 0.3, 0.2, "worst")


def test_complex_geometry_guesses_and_strings_are_refused():
    with pytest.raises(ValueError, match="crank must be real"):
        jaxik.Manipulator.symmetric(crank=np.complex128(1.0))
    with pytest.raises(ValueError, match="fk_track: guess has dtype complex128"):
        jaxik.fk_track(ROBOT, Q, np.array([0.5, 0.3, 0.2], np.complex128))
    with pytest.raises(ValueError, match="ik: x must be a real number or array"):
        jaxik.ik(ROBOT, "0.5", 0.3, 0.2)


def test_volume_ranges_longer_than_a_turn_are_refused():
    with pytest.raises(ValueError, match="lo < hi <= lo \\+ 2 pi"):
        jaxik.orientation_volume(ROBOT, alpha_range=(-4.0, 4.0))


def test_deg_converts_degrees_to_radians():
    """jaxik.deg: numbers, sequences and arrays (their float dtype kept), traced values with
    a gradient of pi / 180; text and booleans refused."""
    assert jaxik.deg(180) == np.pi and jaxik.deg(-30.0) == -np.pi / 6
    np.testing.assert_allclose(jaxik.deg([90, 45]), [np.pi / 2, np.pi / 4], rtol=1e-15)
    assert jaxik.deg(np.float32([30])).dtype == np.float32
    assert jaxik.deg(jnp.asarray([30], jnp.float32)).dtype == jnp.float32
    assert abs(float(jax.grad(jaxik.deg)(1.0)) - np.pi / 180) < 1e-18
    for bad in ("30", True, None, [1, "a"], 1 + 2j):
        with pytest.raises(ValueError, match="deg"):
            jaxik.deg(bad)

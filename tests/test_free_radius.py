"""singularity_free_radius, type2_distance and det_measure against an independent NumPy polar
scan (tests/free_radius_reference.py: CONVENTIONS.md written out, rays, bisection, refined
directions), central differences, float32 and the input checks."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from free_radius_reference import KINDS, Reference, geometry_of
from helpers import assert_close

import jaxik

RTOL = 1e-6


def _rot(a):
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def _robot_around(rng, limits=False, width=None):
    """A random non-symmetric robot built around a random configuration (so the pose is valid in
    the mode of the elbow signs drawn), with joint, elbow and platform joint limits around it."""
    S, alpha = rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi)
    p = rng.uniform(-0.5, 0.5, (3, 2))
    l1, l2 = rng.uniform(0.4, 1.5, 3), rng.uniform(0.4, 1.5, 3)
    q = rng.uniform(-np.pi, np.pi, 3)
    sigma = rng.choice([-1.0, 1.0], 3)
    elbow = sigma * rng.uniform(0.4, np.pi - 0.4, 3)
    a = S + p @ _rot(alpha).T
    A = a - l2[:, None] * np.stack([np.cos(q + elbow), np.sin(q + elbow)], -1)
    B = A - l1[:, None] * np.stack([np.cos(q), np.sin(q)], -1)
    fields = {}
    if limits:
        u, w = a - A, -(p @ _rot(alpha).T)
        plat = np.arctan2(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0], np.sum(u * w, -1))
        off = rng.uniform(-0.5, 0.5, 3)
        spread = lambda c, lo, hi: np.stack([c - rng.uniform(lo, hi, 3), c + rng.uniform(lo, hi, 3)], -1)
        fields = dict(joint_offsets=off, joint_limits=spread(q - off, 0.15, 1.2),
                      elbow_limits=spread(elbow, 0.1, 0.5), platform_joint_limits=spread(plat, 0.2, 1.5))
    if width is not None:
        fields["link_width"] = width
    robot = jaxik.Manipulator(base=B, crank=l1, coupler=l2, platform=p, **fields)
    mode = [tuple(r) for r in jaxik.MODES.tolist()].index(tuple(int(s) for s in sigma))
    return robot, np.array([S[0], S[1], alpha]), mode


def _cases(seed, n, **kw):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        robot, pose, mode = _robot_around(rng, **kw)
        ref = Reference(geometry_of(robot), jaxik.MODES[mode])
        if ref.failures(pose[None, :2], pose[2], ref.det_sign(pose[:2], pose[2]))[:, 0].any():
            continue  # a drawn width may interfere at the centre
        out.append((robot, pose, mode, ref))
    return out


def _compare(cases, rtol=RTOL):
    for k, (robot, pose, mode, ref) in enumerate(cases):
        fr = jaxik.singularity_free_radius(robot, *pose, mode)
        r_ref, kind = ref.radius(pose[:2], pose[2])
        assert r_ref > 0
        assert_close(fr.radius, r_ref, atol=1e-12, rtol=rtol, what=f"case {k}: radius")
        assert KINDS[int(fr.limit)] == KINDS[kind], f"case {k}: limit {KINDS[int(fr.limit)]} != {KINDS[kind]}"
        # the boundary point lies at the radius from the centre
        assert_close(np.hypot(*(np.asarray(fr.point) - pose[:2])), r_ref, atol=1e-9, rtol=1e-6, what="point")


def test_radius_matches_the_polar_scan_on_robots_without_limits():
    _compare(_cases(1, 12))


def test_radius_matches_the_polar_scan_on_robots_with_joint_elbow_and_platform_limits():
    cases = _cases(2, 12, limits=True)
    _compare(cases)
    kinds = {int(jaxik.singularity_free_radius(r, *p, m).limit) for r, p, m, _ in cases}
    assert len(kinds) >= 3, kinds  # the cases exercise several kinds of boundary


@pytest.mark.slow
def test_radius_matches_the_polar_scan_with_link_widths():
    _compare(_cases(3, 6, limits=True, width=0.04))


def test_type2_distance_matches_the_scan_of_det_sign_and_reach():
    seen = 0
    paper = jaxik.Manipulator.paper()
    extra = [(paper, np.array(p), 0, Reference(geometry_of(paper), jaxik.MODES[0]))
             for p in ((0.5, 0.3, 0.1), (0.45, 0.35, 0.25))]
    for robot, pose, mode, ref in _cases(4, 4) + extra:
        ref.kinds = slice(0, 2)
        r_ref, kind = ref.radius(pose[:2], pose[2])
        t = jaxik.type2_distance(robot, *pose, mode)
        if kind == 1:
            seen += 1
            assert_close(t.distance, r_ref, atol=1e-12, rtol=RTOL, what="type II distance")
        else:  # the reach circle comes first: the locus lies beyond it (or is not searched)
            assert float(t.distance) >= r_ref * (1 - 1e-9)
    assert seen >= 2


def test_det_measure_is_the_row_normalised_determinant_and_scale_free():
    robot, pose, mode = _robot_around(np.random.default_rng(5))
    ref = Reference(geometry_of(robot), jaxik.MODES[mode])
    _, _, _, _, u, Rp = ref.legs(pose[None, :2], pose[2])
    L = np.sqrt(np.mean(np.sum(np.asarray(robot.platform) ** 2, -1)))
    rows = np.concatenate([u, ((u[..., 0] * -Rp[..., 1] + u[..., 1] * Rp[..., 0]) / L)[..., None]], -1)[0]
    expected = abs(np.linalg.det(rows)) / np.prod(np.linalg.norm(rows, axis=-1))
    assert_close(jaxik.det_measure(robot, *pose, mode), expected, atol=1e-13)
    scaled = jaxik.Manipulator(base=3 * np.asarray(robot.base), crank=3 * np.asarray(robot.crank),
                               coupler=3 * np.asarray(robot.coupler), platform=3 * np.asarray(robot.platform))
    assert_close(jaxik.det_measure(scaled, 3 * pose[0], 3 * pose[1], pose[2], mode), expected, atol=1e-13)
    t = jaxik.type2_distance(robot, *pose, mode)
    assert_close(t.det_measure, expected, atol=1e-13)


def test_zero_at_failing_centres_and_nan_only_for_nan_input():
    robot, pose, mode, _ = _cases(2, 1, limits=True)[0]
    x = np.array([[pose[0], 50.0], [np.nan, pose[0]], [pose[0], pose[0]]])  # test_batches' shape
    fr = jaxik.singularity_free_radius(robot, x, pose[1], pose[2], mode)
    assert float(fr.radius[0, 0]) > 0
    assert float(fr.radius[0, 1]) == 0 and KINDS[int(fr.limit[0, 1])] == "reach"
    assert np.isnan(fr.radius[1, 0]) and int(fr.limit[1, 0]) == -1 and int(fr.leg[1, 0]) == -1
    assert float(fr.radius[1, 1]) == float(fr.radius[0, 0])                 # the NaN stays its own
    # a centre outside its joint limits: radius 0, the joint limit named
    lim = np.asarray(robot.joint_limits).copy()
    lim[0] += lim[0, 1] - lim[0, 0] + 0.1  # leg 0's interval moved just past its reading
    shut = robot.replace(joint_limits=lim)
    f2 = jaxik.singularity_free_radius(shut, *pose, mode)
    assert float(f2.radius) == 0 and KINDS[int(f2.limit)] == "joint limit" and int(f2.leg) == 0
    # other modes at the same pose: the radius is 0 exactly where the mode fails there
    valid = np.asarray(jaxik.ik(robot, *pose).valid)                      # (8,): every mode in one call
    for m in range(8):
        f = jaxik.singularity_free_radius(robot, *pose, m)
        assert (float(f.radius) > 0) == bool(valid[m]), m


def test_input_checks():
    robot = jaxik.Manipulator.paper()
    with pytest.raises(ValueError, match="singularity_free_radius: mode"):
        jaxik.singularity_free_radius(robot, 0.5, 0.3, 0.1, 9)
    with pytest.raises(ValueError, match="singularity_free_radius: mode"):
        jaxik.singularity_free_radius(robot, 0.5, 0.3, 0.1, None)
    with pytest.raises(ValueError, match="singularity_free_radius: x, y, alpha shapes"):
        jaxik.singularity_free_radius(robot, np.zeros(3), np.zeros(2), 0.1, 0)
    with pytest.raises(ValueError, match="singularity_free_radius: an orientation range"):
        jaxik.singularity_free_radius(robot, 0.5, 0.3, (0.0, 0.1, 0.2), 0)
    with pytest.raises(ValueError, match="singularity_free_radius: rays"):
        jaxik.singularity_free_radius(robot, 0.5, 0.3, 0.1, 0, rays=0)
    with pytest.raises(ValueError, match="type2_distance: mode"):
        jaxik.type2_distance(robot, 0.5, 0.3, 0.1, 8)
    with pytest.raises(ValueError, match="type2_distance: max_distance"):
        jaxik.type2_distance(robot, 0.5, 0.3, 0.1, 0, max_distance=-1.0)
    with pytest.raises(ValueError, match="det_measure: mode"):
        jaxik.det_measure(robot, 0.5, 0.3, 0.1, "a")


def _central(f, v, h):
    v = np.asarray(v, float)
    g = np.zeros_like(v)
    for i in np.ndindex(v.shape):
        e = np.zeros_like(v)
        e[i] = h
        g[i] = (f(v + e) - f(v - e)) / (2 * h)
    return g


def _radius_of(robot, mode, fn=None):
    """The radius as a function of one vector: the pose (3), the base (6) and the cranks (3)."""
    fn = fn or (lambda r, v: jaxik.singularity_free_radius(r, v[0], v[1], v[2], mode).radius)
    return lambda v: fn(robot.replace(base=v[3:9].reshape(3, 2), crank=v[9:12]), v)


@pytest.mark.parametrize("limits", [False, True])
def test_gradients_match_central_differences(limits):
    robot, pose, mode, _ = _cases(6 + limits, 1, limits=limits)[0]
    kind = KINDS[int(jaxik.singularity_free_radius(robot, *pose, mode).limit)]
    v = np.concatenate([pose, np.ravel(robot.base), robot.crank])
    f = _radius_of(robot, mode)
    g = jax.grad(f)(jnp.asarray(v))
    assert_close(g, _central(lambda w: float(f(w)), v, 1e-6), atol=1e-6, rtol=1e-5, what=f"gradient ({kind})")


def test_type2_gradient_matches_central_differences():
    robot = jaxik.Manipulator.paper()
    pose = np.array([0.5, 0.3, 0.1])
    assert jaxik.RADIUS_LIMITS[int(jaxik.singularity_free_radius(robot, *pose, 0).limit)] == "type II"
    v = np.concatenate([pose, np.ravel(robot.base), robot.crank])
    f = _radius_of(robot, 0, lambda r, v: jaxik.type2_distance(r, v[0], v[1], v[2], 0).distance)
    g = jax.grad(f)(jnp.asarray(v))
    assert_close(g, _central(lambda w: float(f(w)), v, 1e-6), atol=1e-7, rtol=1e-5, what="type II gradient")


def test_batches_and_vmap_over_robots():
    cases = _cases(1, 3)
    robots = jaxik.Manipulator.stack([c[0] for c in cases])
    poses = np.stack([c[1] for c in cases])
    mode = 0
    one = [jaxik.singularity_free_radius(c[0], *c[1], mode).radius for c in cases]
    vm = jax.vmap(lambda r, p: jaxik.singularity_free_radius(r, p[0], p[1], p[2], mode).radius)(robots, poses)
    assert_close(vm, np.array([float(v) for v in one]), atol=1e-12)
    # a (3, 2) batch of centres, on the robot with limits of test_zero_at_failing_centres (the
    # same compiled kernel)
    robot, pose, mode, _ = _cases(2, 1, limits=True)[0]
    xs = pose[0] + np.array([[0.0, 0.01, -0.02]]).T * np.ones((1, 2))       # (3, 2)
    fr = jaxik.singularity_free_radius(robot, xs, pose[1], pose[2], mode)
    assert fr.radius.shape == (3, 2) and fr.point.shape == (3, 2, 2) and fr.limit.dtype == jnp.int8
    assert float(fr.radius[0, 0]) > 0
    for i in range(3):
        assert_close(fr.radius[i, 0], jaxik.singularity_free_radius(robot, xs[i, 0], pose[1], pose[2], mode).radius,
                     atol=1e-13)


def test_float32_agrees_with_float64():
    for robot, pose, mode, _ in _cases(2, 4, limits=True):
        r64 = jaxik.singularity_free_radius(robot, *pose, mode)
        r32 = jaxik.singularity_free_radius(robot.astype(jnp.float32), *pose.astype(np.float32), mode)
        assert r32.radius.dtype == jnp.float32
        assert_close(r32.radius, r64.radius, atol=1e-5, rtol=1e-3, what="float32")


def test_orientation_range_is_the_least_radius_over_the_range():
    robot, pose, mode, ref = _cases(1, 1)[0]
    a0, a1 = pose[2] - 0.15, pose[2] + 0.1
    fr = jaxik.singularity_free_radius(robot, pose[0], pose[1], (a0, a1), mode)
    assert a0 <= float(fr.alpha) <= a1
    r_at, _ = ref.radius(pose[:2], float(fr.alpha))
    assert_close(fr.radius, r_at, atol=1e-12, rtol=RTOL, what="radius at the limiting orientation")
    for a in np.linspace(a0, a1, 7):
        assert float(fr.radius) <= ref.radius(pose[:2], a)[0] * (1 + 1e-9)


def test_path_margins_on_request():
    robot = jaxik.Manipulator.paper()
    T = 4                                       # the length of the position_path test's path
    pose = np.stack([np.linspace(0.4, 0.6, T), np.full(T, 0.3), np.linspace(0.0, 0.2, T)], -1)
    pose[3, 0] = 5.0                                                      # one unreachable sample
    plain = jaxik.ik_path(robot, pose, 0)
    assert plain.margin is None and plain.det_measure is None and plain.near_singular is None
    path = jaxik.ik_path(robot, pose, 0, min_margin=0.25)
    assert np.isnan(path.margin[3]) and not bool(path.near_singular[3])
    ref = Reference(geometry_of(robot), jaxik.MODES[0])
    ref.kinds = slice(0, 2)
    for k in (0, 2):
        r_ref, kind = ref.radius(pose[k, :2], pose[k, 2])
        assert KINDS[kind] == "type II"
        assert_close(path.margin[k], r_ref, atol=1e-12, rtol=RTOL, what=f"margin at sample {k}")
    ok = np.asarray(path.valid)
    assert np.array_equal(np.asarray(path.near_singular)[ok], np.asarray(path.margin)[ok] < 0.25)
    # the joint path's pose path back by continuation: the same margins where it converges
    back = jaxik.fk_path(robot, plain.q, pose[0], margins=True)          # the last joints NaN
    assert back.near_singular is None and not bool(back.converged[3])
    assert_close(back.margin[:3], path.margin[:3], atol=1e-9, what="fk_path margin")
    assert_close(back.det_measure[:3], path.det_measure[:3], atol=1e-9, what="fk_path det_measure")
    with pytest.raises(ValueError, match="ik_path: min_margin"):
        jaxik.ik_path(robot, pose, 0, min_margin=-1.0)
    with pytest.raises(TypeError, match="fk_path: margins"):
        jaxik.fk_path(robot, plain.q, pose[0], margins="yes")


@pytest.mark.slow
def test_position_path_margins_follow_each_samples_mode():
    robot = jaxik.Manipulator.paper()
    x, y = np.linspace(0.45, 0.55, 4), np.full(4, 0.3)
    path = jaxik.position_path(robot, x, y, mode=0, method="optimal", margins=True)
    ok = np.asarray(path.valid)
    assert ok.any()
    t = jaxik.type2_distance(robot, x, y, path.alpha, 0)
    assert_close(np.asarray(path.margin)[ok], np.asarray(t.distance)[ok], atol=1e-12, what="position_path margin")

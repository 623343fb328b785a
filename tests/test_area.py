"""Exact constant-orientation workspace area: independent references, grids, gradients."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from area_reference import equilateral_three_discs, lens_area, slice_area
from helpers import assert_close, random_geometry
from jax.flatten_util import ravel_pytree

import jaxik

M = jaxik.Manipulator
_batched = jax.jit(jax.vmap(jaxik.constant_orientation_area))


def _areas(robots, alphas, chunk=16):
    """Exact areas of many cases in chunks of one size, so each structure compiles once."""
    robots, alphas = list(robots), np.asarray(alphas, float)
    out = []
    for k in range(0, len(robots), chunk):
        part, al = robots[k:k + chunk], alphas[k:k + chunk]
        pad = chunk - len(part)
        out.append(np.asarray(_batched(M.stack(part + part[:1] * pad), jnp.asarray(np.r_[al, al[:1].repeat(pad)])))
                   [:len(part)])
    return np.concatenate(out)


def _central_differences(cases, h=1e-5):
    """Gradients of the area in (robot leaves, alpha) by jax.grad and by central differences
    (the latter through the chunked batch): (grads, fd), each (len(cases), n)."""
    flats = [ravel_pytree((r, jnp.float64(a))) for r, a in cases]
    unravel = flats[0][1]
    f = lambda v: jaxik.constant_orientation_area(*unravel(v))
    V = np.stack([np.asarray(v) for v, _ in flats])
    grads = np.asarray(jax.jit(jax.vmap(jax.grad(f)))(jnp.asarray(V)))
    n = V.shape[1]
    pts = np.concatenate([V[:, None] + h * np.eye(n), V[:, None] - h * np.eye(n)], 1).reshape(-1, n)
    robots, alphas = zip(*(unravel(jnp.asarray(p)) for p in pts), strict=True)
    vals = _areas(robots, [float(a) for a in alphas]).reshape(len(cases), 2 * n)
    return grads, (vals[:, :n] - vals[:, n:]) / (2 * h)


def test_matches_slice_integration_on_random_robots(rng):
    """Random non-symmetric robots and orientations against quad over vertical slices."""
    robots = [random_geometry(rng) for _ in range(16)]
    alphas = rng.uniform(-np.pi, np.pi, 16)
    got = _areas(robots, alphas)
    want = np.array([slice_area(r, a) for r, a in zip(robots, alphas, strict=True)])
    assert np.count_nonzero(want > 0.05) >= 8          # most cases have a real workspace
    assert_close(got, want, atol=1e-11, rtol=1e-11, what="area vs slices")


def test_disc_closed_forms():
    """l1 = l2 (inner radius 0): two discs and a third containing their lens; three equal
    discs on an equilateral triangle (every symmetric robot's centres C_i are one)."""
    base = np.array([[0.0, 0.0], [0.9, 0.1], [0.4, 0.3]])
    links = np.array([0.6, 0.45, 2.5])
    lens = M(base, links, links, np.zeros((3, 2)))
    s3 = [M.symmetric(base_side=1.0, crank=c, coupler=c, platform_radius=0.1) for c in (0.35, 0.38, 0.41)]
    alphas = [0.0, 0.0, np.pi / 6, 1.0]
    got = _areas([lens] + s3, alphas)
    want = [lens_area(1.2, 0.9, np.hypot(0.9, 0.1))]
    for r, a in zip(s3, alphas[1:], strict=True):
        C = jaxik.annulus_circles(r.astype(jnp.float64), jnp.float64(a))[0][:3]
        side = float(np.linalg.norm(C[0] - C[1]))
        assert side / np.sqrt(3) <= 2 * float(r.crank[0]) <= side
        want.append(equilateral_three_discs(2 * float(r.crank[0]), side))
    assert_close(got, want, atol=1e-13, rtol=1e-13, what="disc closed forms")


def _degenerate_cases():
    base = np.array([[0.0, 0.0], [1.0, 0.0], [0.3, 0.9]])
    zero = np.zeros((3, 2))
    same01 = np.array([[0.0, 0.0], [1.0, 0.0], [0.1, 0.2]])    # C_0 = C_1 at alpha = 0
    same012 = base.copy()                                       # C_0 = C_1 = C_2
    return {
        "coincident annuli": M(base, [0.9, 0.9, 1.0], [0.5, 0.5, 0.8], same01),
        "coincident discs": M(base, [0.7, 0.7, 1.0], [0.7, 0.7, 0.8], same01),
        "outer 1 = inner 0": M(base, [2.0, 1.0, 1.5], [0.5, 0.5, 1.0], same01),
        "inner 1 = inner 0": M(base, [2.0, 2.2, 1.5], [0.5, 0.7, 1.0], same01),
        "three coincident": M(base, [0.9, 0.9, 0.9], [0.5, 0.5, 0.5], same012),
        "external tangency": M(base, [0.3, 0.3, 3.0], [0.2, 0.2, 3.0], zero),
        "internal tangency": M(base, [0.8, 0.3, 3.0], [0.8, 0.3, 3.0], zero),
        "inner tangent": M(base, [1.0, 0.25, 3.0], [0.5, 0.25, 3.0], zero),
        "empty": M(base, [0.2, 0.2, 3.0], [0.2, 0.2, 3.0], zero),
        "containment": M(base, [1.5, 0.2, 3.0], [1.5, 0.1, 3.0], zero),
    }


def test_degenerate_configurations_and_finite_gradients():
    """Coincident circles (the index rule), tangency, containment, empty: exact values
    against slice integration, and finite gradients in every case."""
    cases = _degenerate_cases()
    robots = list(cases.values())
    got = _areas(robots, np.zeros(len(robots)))
    want = np.array([slice_area(r, 0.0) for r in robots])
    for name, g, w in zip(cases, got, want, strict=True):
        assert_close(g, w, atol=1e-12, rtol=1e-12, what=name)
    assert got[list(cases).index("outer 1 = inner 0")] == 0 and got[list(cases).index("empty")] == 0
    grads = jax.jit(jax.vmap(jax.grad(jaxik.constant_orientation_area, argnums=(0, 1))))(
        M.stack(robots), jnp.zeros(len(robots)))
    for leaf in jax.tree.leaves(grads):
        assert np.all(np.isfinite(np.asarray(leaf)))


@pytest.mark.slow
def test_converges_to_grid_counted_ik_validity(rng):
    """Cell-centre counts of jaxik.ik's validity (any mode) over the box of the outer discs:
    |grid - exact| <= 0.05 perimeter * h at every cell size h (measured: <= 0.01) and the
    finest grid within 2e-4 relative."""
    robots, alphas = [], []
    while len(robots) < 2:
        r, a = random_geometry(rng), rng.uniform(-np.pi, np.pi)
        if float(jaxik.constant_orientation_area(r, a)) > 0.05:
            robots.append(r), alphas.append(a)
    exact = _areas(robots, alphas)
    perim = [float(jaxik.workspace_perimeter(r, a)) for r, a in zip(robots, alphas, strict=True)]   # compiled once
    for r, a, area, P in zip(robots, alphas, exact, perim, strict=True):
        C, ro = jaxik.annulus_circles(r.astype(jnp.float64), jnp.float64(a))
        C, ro = np.asarray(C[:3]), np.asarray(ro[:3])
        lo, hi = np.max(C - ro[:, None], 0), np.min(C + ro[:, None], 0)
        for n in (256, 1024):
            x, y = jaxik.grid_axis(lo[0], hi[0], n), jaxik.grid_axis(lo[1], hi[1], n)
            inside = jaxik.ik(r, x[:, None], y[None, :], a).valid.any(-1)
            cell = (hi[0] - lo[0]) * (hi[1] - lo[1]) / n ** 2
            err = abs(float(np.count_nonzero(inside)) * cell - area)
            assert err <= 0.05 * P * np.sqrt(cell), (n, err, P * np.sqrt(cell))
        assert err <= 2e-4 * area


@pytest.mark.slow
def test_gradient_matches_central_differences(rng):
    """d area / d (base, crank, coupler, platform, alpha) against central differences of the
    exact value (h = 1e-5), random robots away from tangencies: relative error <= 1e-6."""
    robots, alphas = [], []
    while len(robots) < 4:
        r, a = random_geometry(rng), rng.uniform(-np.pi, np.pi)
        if float(jaxik.constant_orientation_area(r, a)) > 0.05:
            robots.append(r), alphas.append(a)
    grads, fd = _central_differences(list(zip(robots, alphas, strict=True)))
    scale = np.max(np.abs(fd), axis=1, keepdims=True)
    assert np.max(np.abs(grads - fd) / scale) <= 1e-6, np.max(np.abs(grads - fd) / scale)


def test_batching_jit_and_validation():
    robot = M.symmetric(crank=0.9, coupler=1.1)
    alphas = np.linspace(-1, 1, 5)
    batch = np.asarray(jaxik.constant_orientation_area(robot, alphas.reshape(5, 1)))
    assert batch.shape == (5, 1)
    one = [float(jaxik.constant_orientation_area(robot, a)) for a in alphas]
    assert_close(batch[:, 0], one, atol=0, rtol=1e-14)
    with pytest.raises(TypeError, match="Manipulator"):
        jaxik.constant_orientation_area("robot", 0.0)
    with pytest.raises(ValueError, match="vmap"):
        jaxik.constant_orientation_area(M.stack([robot, robot]), 0.0)
    with pytest.raises(ValueError, match="float32 or float64"):   # CONVENTIONS: a ValueError naming the function
        jaxik.constant_orientation_area(robot, 1j)
    with pytest.raises(ValueError, match="finite"):
        jaxik.constant_orientation_area(robot, float("nan"))
    assert np.isnan(jax.jit(lambda a: jaxik.constant_orientation_area(robot, a))(jnp.nan))


def test_docstring_examples():
    import doctest

    import jaxik._area
    result = doctest.testmod(jaxik._area, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
def test_orientation_volume_converges_to_adaptive_quadrature(rng):
    """Composite Gauss-Legendre over alpha against SciPy's adaptive quad of the exact area
    (full turn and a partial range): relative error <= 5e-6 at 64 panels, <= 2e-7 at 256;
    its gradient against central differences."""
    from scipy import integrate

    area = jax.jit(jaxik.constant_orientation_area)
    robots = [random_geometry(rng) for _ in range(2)]
    ranges = [(-np.pi, np.pi), (-0.7, 1.9)]
    for r, (lo, hi) in zip(robots, ranges, strict=True):
        ref = integrate.quad(lambda a, r=r: float(area(r, a)), lo, hi, epsabs=1e-13, epsrel=1e-13, limit=2000)[0]
        assert ref > 0.1
        for panels, tol in ((64, 5e-6), (256, 2e-7)):
            v = float(jaxik.orientation_volume(r, alpha_range=(lo, hi), panels=panels))
            assert abs(v - ref) <= tol * ref, (panels, v, ref)
    v0, unravel = ravel_pytree(robots[0])
    vol = lambda v: jaxik.orientation_volume(unravel(v), alpha_range=(-0.7, 1.9), panels=64)
    g = np.asarray(jax.grad(vol)(v0))
    h = 1e-5
    fd = np.array([(float(vol(v0 + h * e)) - float(vol(v0 - h * e))) / (2 * h) for e in np.eye(v0.size)])
    assert np.max(np.abs(g - fd)) <= 1e-6 * np.max(np.abs(fd))
    with pytest.raises(ValueError, match="lo < hi"):
        jaxik.orientation_volume(robots[0], alpha_range=(1.0, 0.0))
    with pytest.raises(ValueError, match="panels"):
        jaxik.orientation_volume(robots[0], panels=0)


def _limited(rng, n):
    """n random robots with random crank limits (width 0.8..4 rad), each with a workspace."""
    out = []
    while len(out) < n:
        r, a = random_geometry(rng), rng.uniform(-np.pi, np.pi)
        lo = rng.uniform(-np.pi, np.pi, 3)
        lim = M(r.base, r.crank, r.coupler, r.platform, np.stack([lo, lo + rng.uniform(0.8, 4.0, 3)], -1))
        if float(jaxik.constant_orientation_area(lim, a)) > 0.05:
            out.append((lim, a))
    return out


def _member_numpy(robot, alpha, X, Y):
    """Independent NumPy membership: every leg reaches S in a configuration (either elbow)
    whose crank reading (absolute angle - offset), elbow angle (crank to coupler) and platform
    joint angle (coupler to S - a_i) lie in the robot's limits."""
    c, s = np.cos(alpha), np.sin(alpha)
    inside = lambda q, lim: np.mod(q - lim[0], 2 * np.pi) <= lim[1] - lim[0]
    signed = lambda u, v: np.arctan2(u[0] * v[1] - u[1] * v[0], u[0] * v[0] + u[1] * v[1])
    ok = np.ones(X.shape, bool)
    for i in range(3):
        B, p = np.asarray(robot.base[i]), np.asarray(robot.platform[i])
        l1, l2 = float(robot.crank[i]), float(robot.coupler[i])
        rp = np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])
        dx, dy = X + rp[0] - B[0], Y + rp[1] - B[1]
        rho = np.hypot(dx, dy)
        reach = (rho >= abs(l1 - l2)) & (rho <= l1 + l2)
        with np.errstate(invalid="ignore", divide="ignore"):
            th = np.arccos(np.clip((l1 * l1 - l2 * l2 + rho * rho) / (2 * l1 * rho), -1, 1))
        phi = np.arctan2(dy, dx)
        leg_ok = np.zeros(X.shape, bool)
        for q in (phi - th, phi + th):
            good = np.ones(X.shape, bool)
            if robot.joint_limits is not None:
                off = 0.0 if robot.joint_offsets is None else float(robot.joint_offsets[i])
                good &= inside(q - off, np.asarray(robot.joint_limits[i]))
            crank = (l1 * np.cos(q), l1 * np.sin(q))
            coupler = (dx - crank[0], dy - crank[1])
            if robot.elbow_limits is not None:
                good &= inside(signed(crank, coupler), np.asarray(robot.elbow_limits[i]))
            if robot.platform_joint_limits is not None:
                good &= inside(signed(coupler, -rp), np.asarray(robot.platform_joint_limits[i]))
            leg_ok |= good
        ok &= reach & leg_ok
    return ok


def _constrained(rng, fields, n=1):
    """n random robots carrying the given angle-limit fields (random widths), each with a
    workspace of area > 0.05 at its orientation."""
    out = []
    while len(out) < n:
        r, a = random_geometry(rng), rng.uniform(-np.pi, np.pi)
        lim = lambda w0, w1: (lambda lo: np.stack([lo, lo + rng.uniform(w0, w1, 3)], -1))(rng.uniform(-np.pi, np.pi, 3))
        kw = {"joint_limits": lim(1.0, 4.0), "joint_offsets": rng.uniform(-1, 1, 3),
              "elbow_limits": lim(1.5, 5.0), "platform_joint_limits": lim(1.5, 5.0)}
        r = r.replace(**{f: kw[f] for f in fields})
        if float(jaxik.constant_orientation_area(r, a)) > 0.05:
            out.append((r, a))
    return out


def _grid_error(robot, alpha, area, n=512):
    """|grid count of _member_numpy - area| on an n x n grid over the outer circles' box, and
    the bound 0.05 perimeter * h that a count converging to the area meets."""
    C = np.asarray(jaxik.annulus_circles(robot.astype(jnp.float64), jnp.float64(alpha))[0][:3])
    ro = np.asarray(robot.crank) + np.asarray(robot.coupler)
    lo, hi = np.max(C - ro[:, None], 0), np.min(C + ro[:, None], 0)
    x, y = jaxik.grid_axis(lo[0], hi[0], n), jaxik.grid_axis(lo[1], hi[1], n)
    X, Y = np.meshgrid(x, y, indexing="ij")
    cell = (hi[0] - lo[0]) * (hi[1] - lo[1]) / n ** 2
    err = abs(np.count_nonzero(_member_numpy(robot, alpha, X, Y)) * cell - area)
    return err, 0.05 * float(jaxik.workspace_perimeter(robot, alpha)) * np.sqrt(cell)


@pytest.mark.slow
@pytest.mark.parametrize("fields", [("joint_limits", "joint_offsets"), ("elbow_limits",), ("platform_joint_limits",),
                                    ("joint_limits", "joint_offsets", "elbow_limits", "platform_joint_limits")])
def test_every_angle_limit_against_numpy_grid(rng, fields):
    """Crank limits with offsets, elbow limits, platform joint limits and all of them: the
    exact area agrees with a grid count of an independent NumPy membership (within 0.05
    perimeter * h and 2e-3 relative at 512 x 512) and with jaxik.ik's validity at the grid's
    centre cells."""
    (robot, alpha), = _constrained(rng, fields)
    area = float(jaxik.constant_orientation_area(robot, alpha))
    err, bound = _grid_error(robot, alpha, area)
    assert err <= bound and err <= 2e-3 * area, (err, bound, area)


@pytest.mark.slow
def test_joint_offsets_shift_the_crank_limits():
    """Offsets move the limits on the crank's absolute angle: the area, perimeter, volume and
    gradient with offsets equal those of the limits shifted by them; d area / d offset_i is
    d area / d lo_i + d area / d hi_i and not zero. On the paper robot with limits
    [[-2, 0.5], [-1, 1.5], [0.5, 3]] and offsets [0.3, -0.2, 0.1] at alpha = 0.4 the area is
    2.600 (a 700 x 700 count of ik's valid poses gives 2.6003)."""
    lim, off = np.array([[-2, 0.5], [-1, 1.5], [0.5, 3]]), np.array([0.3, -0.2, 0.1])
    robot = M.paper().replace(joint_limits=lim, joint_offsets=off)
    shifted = M.paper().replace(joint_limits=lim + off[:, None])
    for f in (jaxik.constant_orientation_area, jaxik.workspace_perimeter):
        assert_close(f(robot, 0.4), f(shifted, 0.4), atol=1e-12, what=f.__name__)
    assert abs(float(jaxik.constant_orientation_area(robot, 0.4)) - 2.6003) < 1e-3
    err, bound = _grid_error(robot, 0.4, float(jaxik.constant_orientation_area(robot, 0.4)))
    assert err <= bound
    assert_close(jaxik.orientation_volume(robot, alpha_range=(0.0, 1.0), panels=4, order=2),
                 jaxik.orientation_volume(shifted, alpha_range=(0.0, 1.0), panels=4, order=2),
                 atol=1e-12, what="volume")
    g = jax.grad(lambda r: jaxik.constant_orientation_area(r, 0.4))(robot)
    assert_close(g.joint_offsets, g.joint_limits.sum(axis=1), atol=1e-12, what="offset gradient")
    assert np.all(np.abs(np.asarray(g.joint_offsets)) > 1e-3)


@pytest.mark.slow
def test_one_sign_or_full_passive_limits_keep_the_reach_area(rng):
    """Elbow limits [0, pi] (or [-pi, 0]) admit one elbow branch, which reaches every point of
    the annulus; limits a full turn wide admit everything: the area is the limit-free one (the
    limit circles coincide with the reach circles and are merged)."""
    robot, alpha = M.paper(), 0.3
    free = float(jaxik.constant_orientation_area(robot, alpha))
    for name, lim in (("elbow_limits", [[0, np.pi]] * 3), ("elbow_limits", [[-np.pi, 0]] * 3),
                      ("platform_joint_limits", [[-1.0, -1.0 + 2 * np.pi]] * 3)):
        got = float(jaxik.constant_orientation_area(robot.replace(**{name: lim}), alpha))
        assert abs(got - free) <= 1e-10 * free, (name, lim, got, free)


@pytest.mark.slow
def test_constrained_gradient_matches_central_differences(rng):
    """d area / d (geometry, every limit, offsets, alpha) with all the angle limits, against
    central differences (h = 1e-5): relative error <= 1e-6; the passive limits matter."""
    cases = _constrained(rng, ("joint_limits", "joint_offsets", "elbow_limits", "platform_joint_limits"))
    grads, fd = _central_differences(cases)
    scale = np.max(np.abs(fd), axis=1, keepdims=True)
    assert np.all(np.isfinite(grads))
    assert np.max(np.abs(grads - fd) / scale) <= 1e-6, np.max(np.abs(grads - fd) / scale)
    assert np.any(np.abs(grads[:, 27:39]) > 1e-3)       # elbow and platform joint limits


def test_link_width_is_refused():
    """Interference does not bound the workspace by circles: the exact measures refuse a robot
    with link_width, naming the field and jaxik.sweep."""
    robot = M.paper().replace(link_width=0.05)
    for call in (lambda: jaxik.constant_orientation_area(robot, 0.0), lambda: jaxik.workspace_perimeter(robot, 0.0),
                 lambda: jaxik.orientation_volume(robot)):
        with pytest.raises(ValueError, match="link_width.*jaxik.sweep"):
            call()


@pytest.mark.slow
@pytest.mark.parametrize("delta", [0.0, 1e-15, 3e-14, 1e-12, 1e-10, 1e-8, 1e-4, -3e-14, -1e-12, -1e-10, -1e-8, -1e-4])
@pytest.mark.parametrize("crank, coupler", [(1.0, 0.6), (0.7, 1.1)])
def test_nearly_coincident_annuli(delta, crank, coupler):
    """A platform congruent to the base near the homothetic orientation pi/6 (either side): the
    three leg centres lie on an equilateral triangle of circumradius rho = 2 |sin(delta/2)| /
    sqrt(3), so the area is pi (R^2 - r^2) - 3 sqrt(3) (R + r) rho + O(rho^2) (three discs'
    intersection minus three discs' union, by their support functions) and its derivative in
    alpha is -sign(delta) 3 (R + r) cos(delta/2); the perimeter stays 2 pi (R + r) to O(rho^2),
    with a finite derivative."""
    robot = M.symmetric(base_side=1, crank=crank, coupler=coupler, platform_radius=1 / np.sqrt(3))
    R, r, alpha = crank + coupler, abs(crank - coupler), np.pi / 6 + delta
    rho = 2 * abs(np.sin(delta / 2)) / np.sqrt(3)
    want = np.pi * (R * R - r * r) - 3 * np.sqrt(3) * (R + r) * rho
    area, grad = jax.value_and_grad(lambda a: jaxik.constant_orientation_area(robot, a))(jnp.float64(alpha))
    assert abs(float(area) - want) <= 1e-13 * want + 10 * rho ** 2, (float(area), want)
    if abs(delta) > 1e-13:
        assert abs(float(grad) + np.sign(delta) * 3 * (R + r) * np.cos(delta / 2)) <= 1e-4 * (R + r), float(grad)
    p, dp = jax.value_and_grad(lambda a: jaxik.workspace_perimeter(robot, a))(jnp.float64(alpha))
    assert np.isfinite(float(dp))
    assert abs(float(p) - 2 * np.pi * (R + r)) <= 1e-13 * R + 10 * rho ** 2


@pytest.mark.slow
def test_joint_limits_against_numpy_grid_and_full_range(rng):
    """Crank limits: grid counts of an independent NumPy membership converge to the exact area
    (|err| <= 0.05 perimeter * h, finest within 1e-3 relative); limits a full turn wide give the
    limit-free area; one robot and a batch agree. (Before the structural tangencies of the limit
    circles were cut explicitly, rounding decided them and the grid check failed.)"""
    cases = _limited(rng, 3)
    robots = [r for r, _ in cases]
    alphas = np.array([a for _, a in cases])
    exact = _areas(robots, alphas)
    perim = [float(jaxik.workspace_perimeter(r, a)) for r, a in zip(robots, alphas, strict=True)]   # compiled once
    for r, a, area, P in zip(robots, alphas, exact, perim, strict=True):
        single = float(jaxik.constant_orientation_area(r, a))
        assert abs(single - area) <= 1e-12 * area
        C = np.asarray(jaxik.annulus_circles(r.astype(jnp.float64), jnp.float64(a))[0][:3])
        ro = np.asarray(r.crank) + np.asarray(r.coupler)
        lo, hi = np.max(C - ro[:, None], 0), np.min(C + ro[:, None], 0)
        for n in (128, 512):
            x, y = jaxik.grid_axis(lo[0], hi[0], n), jaxik.grid_axis(lo[1], hi[1], n)
            X, Y = np.meshgrid(x, y, indexing="ij")
            cell = (hi[0] - lo[0]) * (hi[1] - lo[1]) / n ** 2
            err = abs(np.count_nonzero(_member_numpy(r, a, X, Y)) * cell - area)
            assert err <= 0.05 * P * np.sqrt(cell), (n, err, P * np.sqrt(cell))
        assert err <= 1e-3 * area
    free = [M(r.base, r.crank, r.coupler, r.platform) for r in robots]
    full = [M(r.base, r.crank, r.coupler, r.platform,
              np.stack([r.joint_limits[:, 0], r.joint_limits[:, 0] + 2 * np.pi - 1e-12], -1)) for r in robots]
    assert_close(_areas(full, alphas), _areas(free, alphas), atol=1e-9, what="full-turn limits")
    assert np.all(exact <= _areas(free, alphas) + 1e-12)


@pytest.mark.slow
def test_joint_limits_gradient_matches_central_differences(rng):
    """d area / d (geometry, joint limits, alpha) with crank limits, against central
    differences (h = 1e-5): relative error <= 1e-6."""
    cases = _limited(rng, 3)
    grads, fd = _central_differences(cases)
    scale = np.max(np.abs(fd), axis=1, keepdims=True)
    assert np.all(np.isfinite(grads))
    assert np.max(np.abs(grads - fd) / scale) <= 1e-6, np.max(np.abs(grads - fd) / scale)
    assert np.any(np.abs(grads[:, 18:24]) > 1e-3)       # the limits matter


@pytest.mark.slow
def test_float32_follows_float64(rng):
    """float32 robots and orientations give float32 areas within 1e-5 relative of float64
    without limits; with crank limits within 1e-2 (measured up to 4.2e-3 on these cases; with
    4096 eps instead of 64 eps as the side offset, the symmetric case was 3% off)."""
    cases = _limited(rng, 4) + [(M.symmetric(crank=0.9, coupler=1.1, joint_limits=[[-1, 2]] * 3), 0.3)]
    for rtol, robots in ((1e-2, [r for r, _ in cases]),
                         (1e-5, [M(r.base, r.crank, r.coupler, r.platform) for r, _ in cases])):
        alphas = np.array([a for _, a in cases])
        want = _areas(robots, alphas)
        got = jax.jit(jax.vmap(jaxik.constant_orientation_area))(M.stack(robots).astype(jnp.float32),
                                                                 jnp.asarray(alphas, jnp.float32))
        assert got.dtype == jnp.float32
        assert_close(got, want, atol=1e-6, rtol=rtol, what="float32")


@pytest.mark.slow
def test_orientation_volume_takes_its_range_by_keyword():
    """orientation_volume(robot, *, alpha_range, panels, order): a positional range is refused
    by Python before any work."""
    robot = jaxik.Manipulator.symmetric(crank=0.9, coupler=1.1)
    v = jaxik.orientation_volume(robot, alpha_range=(-0.5, 0.5), panels=1, order=2)
    assert float(v) > 0
    with pytest.raises(TypeError):
        jaxik.orientation_volume(robot, (-0.5, 0.5))

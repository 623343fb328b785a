"""The singularity-free region around a pose: its area against a finer grid count made here
(NumPy inverse kinematics from CONVENTIONS.md, det A from the coupler vectors, SciPy's
connected-component labelling), its boundary against a point-in-polygon test, its det-sign
selection, empty regions and input checks. Few compiled shapes: one grid size."""

import numpy as np
import pytest
from free_radius_reference import KINDS, Reference, geometry_of
from helpers import constructed_configuration, mode_index
from scipy import ndimage

import jaxik

N = 61          # cells per axis of the regions under test (refined 3 x 3 along their edges)
FINE = 9        # the reference grid is FINE times finer than the coarse one
LIMITS = np.array([[-1.39, 2.68], [-2.12, 2.91], [-2.09, 2.80]])  # the paper robot's: stops and reach edges


# -- The reference: NumPy from first principles -------------------------------------------------

def reference_fields(robot, x, y, alpha, mode):
    """(valid, det A) of ``mode`` at points x, y (broadcast), at orientation alpha: every leg
    reaches, the joint readings lie in the joint limits and the elbow angles (crank to coupler)
    in the elbow limits (mod 2 pi), and det A of the rows (u, u . E R p_i), u the coupler
    vector a_i - A_i."""
    sigma = jaxik.MODES[mode]
    B, l1, l2, p = (np.asarray(v, float) for v in (robot.base, robot.crank, robot.coupler, robot.platform))
    c, s = np.cos(alpha), np.sin(alpha)
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    valid = np.ones(x.shape, bool)
    rows = []
    for i in range(3):
        rpx, rpy = c * p[i, 0] - s * p[i, 1], s * p[i, 0] + c * p[i, 1]
        dx, dy = x + rpx - B[i, 0], y + rpy - B[i, 1]
        r = np.hypot(dx, dy)
        valid &= (r >= abs(l1[i] - l2[i])) & (r <= l1[i] + l2[i])
        cosine = np.clip((l1[i] ** 2 - l2[i] ** 2 + r ** 2) / (2 * l1[i] * np.where(r > 0, r, 1)), -1, 1)
        q = np.arctan2(dy, dx) - sigma[i] * np.arccos(cosine)
        if robot.joint_limits is not None:
            lo, hi = np.asarray(robot.joint_limits, float)[i]
            valid &= np.mod(q - lo, 2 * np.pi) <= hi - lo
        ux, uy = dx - l1[i] * np.cos(q), dy - l1[i] * np.sin(q)
        if robot.elbow_limits is not None:  # the elbow angle from the crank to the coupler
            lo, hi = np.asarray(robot.elbow_limits, float)[i]
            cx, cy = np.cos(q), np.sin(q)
            elbow = np.arctan2(cx * uy - cy * ux, cx * ux + cy * uy)
            valid &= np.mod(elbow - lo, 2 * np.pi) <= hi - lo
        rows.append(np.stack([ux, uy, rpx * uy - rpy * ux], -1))
    det = np.linalg.det(np.stack(rows, -2))
    return valid, np.where(valid, det, np.nan)


def reference_area(robot, pose, mode, box, n):
    """The area of the component of the centre's cell on an n-per-axis grid of ``box`` whose
    cell centres include the centre, and the grid's axes and component."""
    x, y, alpha = pose
    axes = []
    for c, lo, hi in ((x, box[0], box[1]), (y, box[2], box[3])):
        h = (hi - lo) / n
        axes.append(c + h * np.arange(-int((c - lo) / h), int((hi - c) / h) + 1))
    gx, gy = axes
    valid, det = reference_fields(robot, gx[:, None], gy[None, :], alpha, mode)
    i0, j0 = int(np.argmin(np.abs(gx - x))), int(np.argmin(np.abs(gy - y)))
    sign = np.sign(det[i0, j0])
    labels, _ = ndimage.label(valid & (np.sign(det) == sign))  # 4-connected by default
    comp = labels == labels[i0, j0]
    return comp.sum() * (gx[1] - gx[0]) * (gy[1] - gy[0]), gx, gy, comp


def inside_polylines(lines, px, py):
    """Even-odd rule: True where (px, py) lies inside an odd number of the closed polylines."""
    inside = np.zeros(np.broadcast(px, py).shape, bool)
    for line in lines:
        (x0, y0), (x1, y1) = line[:-1].T, line[1:].T
        for a, b, c, d in zip(x0, y0, x1, y1, strict=True):
            crosses = (b > py) != (d > py)
            t = (py - b) / np.where(d != b, d - b, 1.0)
            inside ^= crosses & (px < a + t * (c - a))
    return inside


def limited(robot, q, rng):
    """The robot with joint limits around the readings q (widths 3.5 to 5.5 rad, off-centre)."""
    width = rng.uniform(3.5, 5.5, 3)
    lo = q - rng.uniform(0.2, 0.8, 3) * width
    return robot.replace(joint_limits=np.stack([lo, lo + width], -1))


def random_cases(rng, count, elbow_limits=False):
    """(robot, pose, mode) of random non-symmetric robots built around a valid pose: half plain,
    half with joint limits; with ``elbow_limits``, all with joint limits and elbow limits that
    keep each elbow at least 0.25 rad from stretched or folded."""
    cases = []
    while len(cases) < count:
        robot, pose, q, sigma = constructed_configuration(rng, min_elbow=0.3)
        if elbow_limits or len(cases) % 2:
            robot = limited(robot, q, rng)
        if elbow_limits:
            robot = robot.replace(elbow_limits=np.where(sigma[:, None] > 0, [[0.25, 2.9]], [[-2.9, -0.25]]))
        cases.append((robot, pose, mode_index(sigma)))
    return cases


def check_against_reference(robot, pose, mode):
    """The region's area bounds hold the reference's finer count, and its mask is the
    reference's component on the same cell centres."""
    box = jaxik.default_box(robot)
    region = jaxik.singularity_free_region(robot, *pose, mode, n=N)
    assert int(region.status) == 0 and not region.touches_edge
    ref, *_ = reference_area(robot, pose, mode, box, N * FINE)
    low, area, high = float(region.area_low), float(region.area), float(region.area_high)
    assert 0 < low <= area <= high
    assert low <= ref <= high, (low, ref, high)
    assert abs(area - ref) < 0.5 * (high - low) + 1e-12
    valid, det = reference_fields(robot, region.x[:, None], region.y[None, :], pose[2], mode)
    i0, j0 = int(np.argmin(np.abs(region.x - pose[0]))), int(np.argmin(np.abs(region.y - pose[1])))
    labels, _ = ndimage.label(valid & (np.sign(det) == np.sign(det[i0, j0])))
    assert np.array_equal(region.mask, labels == labels[i0, j0])
    assert float(region.det_sign) == np.sign(det[i0, j0])


# -- Tests ----------------------------------------------------------------------------------------

def test_area_lies_within_its_bounds_around_a_finer_grid_count(rng):
    """On random robots (with and without joint limits) the area of the component, counted by
    the NumPy reference on a grid 3 times finer than the refined one, lies in [area_low,
    area_high], and so does the estimate; the mask is the reference's component on the same
    (fine) cell centres, although only the cells along the edge were sampled finely."""
    for case in random_cases(rng, 6):
        check_against_reference(*case)


@pytest.mark.slow
def test_area_and_mask_with_elbow_limits_match_the_reference(rng):
    """The same with elbow limits too (their edges: the elbow angle, crank to coupler, at a
    limit), on robots of another structure (one more compile)."""
    for case in random_cases(rng, 3, elbow_limits=True):
        check_against_reference(*case)


def test_boundary_polylines_enclose_exactly_the_mask(rng, tmp_path):
    """Every polyline is closed, and a cell centre lies inside an odd number of them exactly
    where it is in the mask; the CSV holds the same points."""
    robot, pose, mode = random_cases(rng, 2)[1]
    region = jaxik.singularity_free_region(robot, *pose, mode, n=N)
    lines = region.boundary
    assert lines and all(np.array_equal(line[0], line[-1]) for line in lines)
    inside = inside_polylines(lines, region.x[:, None], region.y[None, :])
    assert np.array_equal(inside, region.mask)
    path = tmp_path / "region.csv"
    region.to_csv(path)
    rows = np.loadtxt(path, delimiter=",", skiprows=1)
    assert np.allclose(rows[:, 1:], np.concatenate(lines))
    assert np.array_equal(np.unique(rows[:, 0]), np.arange(len(lines)))


def test_only_the_centres_det_sign_component_is_returned():
    """The paper robot in mode 1 at alpha 0.1: its workspace holds both signs of det A; the
    region of a centre of each sign lies in that sign only, and the two do not meet."""
    robot = jaxik.Manipulator.paper()
    a = jaxik.singularity_free_region(robot, 0.5, 0.3, 0.1, 1, n=N)
    valid, det = reference_fields(robot, a.x[:, None], a.y[None, :], 0.1, 1)
    sign = np.sign(det[a.mask])
    assert (sign == float(a.det_sign)).all()
    other = valid & (np.sign(det) == -float(a.det_sign))
    assert other.sum() > 50  # the mode's workspace has the other sign too
    i, j = np.argwhere(other)[len(np.argwhere(other)) // 2]
    b = jaxik.singularity_free_region(robot, a.x[i], a.y[j], 0.1, 1, n=N)
    assert float(b.det_sign) == -float(a.det_sign) and int(b.status) == 0
    # b's grid is a's shifted by whole cells (both hold a cell centre at the same points)
    shift = (b.x[0] - a.x[0]) / (a.x[1] - a.x[0])
    assert np.allclose(b.x - b.x[0], a.x - a.x[0]) and abs(shift - round(shift)) < 1e-6
    ax = np.round(np.broadcast_to(a.x[:, None], a.mask.shape)[a.mask], 9)
    ay = np.round(np.broadcast_to(a.y[None, :], a.mask.shape)[a.mask], 9)
    bx = np.round(np.broadcast_to(b.x[:, None], b.mask.shape)[b.mask], 9)
    by = np.round(np.broadcast_to(b.y[None, :], b.mask.shape)[b.mask], 9)
    assert not set(zip(ax, ay, strict=True)) & set(zip(bx, by, strict=True))


def test_a_failing_centre_gives_an_empty_region_with_its_reason():
    """Out of reach (leg 1 and 3), with joint limits beyond a limit, or on a type-II singularity:
    area 0, no cell, no boundary, and the reason names the constraint or the singularity."""
    robot = jaxik.Manipulator.paper()
    far = jaxik.singularity_free_region(robot, 1.9, 1.9, 0.1, 0, n=N)
    assert int(far.status) == 1 and float(far.area) == float(far.area_high) == 0.0
    assert not far.mask.any() and far.boundary == [] and float(far.det_sign) == 0
    assert "reach" in far.reason
    lim = robot.replace(joint_limits=LIMITS)
    stop = jaxik.singularity_free_region(lim, 0.5, 0.3, 0.0, 0, n=N)
    assert int(stop.status) == 1 and "joint limit" in stop.reason and float(stop.area) == 0
    ok = jaxik.singularity_free_region(lim, 0.5, 0.3, 0.0, 1, n=N)
    assert int(ok.status) == 0 and ok.reason == ""
    signs = jaxik.singularity_free_region(lim, 0.5, 0.3, 0.0, (1, 1, -1), n=N)  # mode 1 as its signs
    assert int(signs.mode) == 1 and np.array_equal(signs.mask, ok.mask)
    # A platform shrunk to a point: the third column of A, u . E R p_i, vanishes, so det A = 0
    # at every pose: the centre is valid but singular.
    point = jaxik.Manipulator(base=robot.base, crank=robot.crank, coupler=robot.coupler, platform=np.zeros((3, 2)))
    singular = jaxik.singularity_free_region(point, 0.5, 0.3, 0.1, 0, n=N)
    assert int(singular.status) == 2 and "type-II" in singular.reason and float(singular.area) == 0
    assert not singular.mask.any() and not singular.failed.any()


def test_a_box_that_cuts_the_region_gives_the_part_inside():
    """A box smaller than the region: touches_edge, and the mask is the reference's component
    of the part inside the box (cells centred in it)."""
    robot = jaxik.Manipulator.paper()
    box = (0.2, 1.0, 0.0, 0.6)
    region = jaxik.singularity_free_region(robot, 0.5, 0.3, 0.1, 1, n=N, box=box)
    assert region.touches_edge and int(region.status) == 0
    h, w = region.x[1] - region.x[0], (box[1] - box[0]) / N  # a fine and a coarse cell
    assert abs(region.x[0] - h / 2 - box[0]) <= w / 2 + 1e-12 and abs(region.x[-1] + h / 2 - box[1]) <= w / 2 + 1e-12
    valid, det = reference_fields(robot, region.x[:, None], region.y[None, :], 0.1, 1)
    i0, j0 = int(np.argmin(np.abs(region.x - 0.5))), int(np.argmin(np.abs(region.y - 0.3)))
    labels, _ = ndimage.label(valid & (np.sign(det) == np.sign(det[i0, j0])))
    assert np.array_equal(region.mask, labels == labels[i0, j0])
    assert float(region.area_low) <= float(region.area) <= float(region.area_high)


@pytest.mark.slow
def test_interference_only_removes_cells():
    """Link widths (interference) shrink the valid set, so the region of the same centre with
    them lies inside the region without them, and is smaller where they bite."""
    plain = jaxik.Manipulator.paper()
    wide = plain.replace(link_width=0.05)
    a = jaxik.singularity_free_region(plain, 0.5, 0.3, 0.1, 7, n=N)
    b = jaxik.singularity_free_region(wide, 0.5, 0.3, 0.1, 7, n=N)
    assert int(b.status) == 0 and np.array_equal(a.x, b.x)
    assert not (b.mask & ~a.mask).any() and b.mask.sum() < a.mask.sum()
    # The NumPy reference of the free radius (reach, det A, link capsules written out): no
    # region cell fails, and cells the widths removed include links in contact.
    ref = Reference(geometry_of(wide), jaxik.MODES[7])
    gx, gy = np.broadcast_arrays(b.x[:, None], b.y[None, :])
    cells = lambda m: np.stack([gx[m], gy[m]], -1)
    assert not ref.failures(cells(b.mask), 0.1, float(b.det_sign)).any()
    assert ref.failures(cells(a.mask & ~b.mask), 0.1, float(b.det_sign))[KINDS.index("interference")].any()
    crossing = jaxik.singularity_free_region(wide, 0.5, 0.3, 0.1, 1, n=N)  # its links cross there
    assert int(crossing.status) == 1 and "interference" in crossing.reason


def test_float32_robot_gives_the_float64_region(rng):
    """A float32 robot computes its fields in float32: on the paper robot and a random one, the
    same cells as in float64 (validity and the sign of det A differ only within rounding of
    their edges, which no cell centre of these grids is)."""
    import jax.numpy as jnp

    for robot, pose, mode in [(jaxik.Manipulator.paper(), (0.5, 0.3, 0.1), 1)] + random_cases(rng, 1):
        a = jaxik.singularity_free_region(robot, *pose, mode, n=N)
        b = jaxik.singularity_free_region(robot.astype(jnp.float32), *pose, mode, n=N)
        assert int(b.status) == 0 and np.array_equal(a.mask, b.mask)
        assert abs(float(b.area) - float(a.area)) <= 1e-6 * float(a.area)


@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(mode=9), "mode must be"), (dict(mode=None), "one working mode"), (dict(x=np.nan), "x must be finite"),
    (dict(alpha=[0.1, 0.2]), "alpha must be one real number"), (dict(n=3), "n must be an int >= 8"),
    (dict(n=True), "n must be an int"), (dict(n=20.5), "n must be an int"),
    (dict(box=(1.0, 0.0, 0.0, 1.0)), "xlo < xhi"), (dict(box=(0.0, 1.0, 0.0)), "box must be"),
    (dict(x=5.0), "outside the box"), (dict(refine=2), "refine must be an odd int"),
    (dict(refine=0), "refine must be"), (dict(refine=True), "refine must be"),
])
def test_bad_input_is_refused_naming_the_function(kwargs, match):
    args = dict(x=0.5, y=0.3, alpha=0.1, mode=0, n=N)
    args.update(kwargs)
    with pytest.raises(ValueError, match=f"singularity_free_region: .*{match}"):
        jaxik.singularity_free_region(jaxik.Manipulator.paper(), args.pop("x"), args.pop("y"), args.pop("alpha"),
                                      args.pop("mode"), **args)


def test_traced_input_is_refused():
    import jax

    with pytest.raises(TypeError, match="runs on the host"):
        jax.jit(lambda x: jaxik.singularity_free_region(jaxik.Manipulator.paper(), x, 0.3, 0.1, 0, n=N))(0.5)


def test_plot_draws_the_region_over_the_mode_workspace_with_the_loci():
    """The figure (Agg, small grid): the region, the type-II curve, the centre, and each edge
    named by its constraint; text neither overlaps nor is clipped."""
    import test_figures_layout as layout

    from jaxik import plot

    lim = jaxik.Manipulator.paper().replace(joint_limits=LIMITS)
    fig = plot.singularity_free_region(lim, 0.5, 0.3, 0.0, 1, n=N, disc=False)
    ax = fig.axes[0]
    text = ax.get_title() + " ".join(t.get_text() for t in ax.get_legend().get_texts())
    assert "type II" in text and "joint limit" in text and "centre" in text
    assert layout.layout_problems(fig) == []
    empty = plot.singularity_free_region(lim, 0.5, 0.3, 0.0, 0, n=N, disc=False)
    assert "not valid" in empty.axes[0].get_title()


@pytest.mark.slow
def test_plot_draws_the_free_disc_inside_the_region():
    """With the disc (jaxik.singularity_free_radius): a circle about the centre whose radius the
    legend gives, and every region cell centre within it less half a cell's diagonal."""
    from matplotlib.patches import Circle

    from jaxik import plot

    if not hasattr(jaxik, "singularity_free_radius"):
        pytest.skip("no singularity_free_radius")
    robot = jaxik.Manipulator.paper()
    fig = plot.singularity_free_region(robot, 0.5, 0.3, 0.1, 0, n=N)
    circles = [p for p in fig.axes[0].patches if isinstance(p, Circle)]
    assert len(circles) == 1
    r = circles[0].get_radius()
    assert any("free disc" in t.get_text() for t in fig.axes[0].get_legend().get_texts())
    region = jaxik.singularity_free_region(robot, 0.5, 0.3, 0.1, 0, n=N)
    h = np.hypot(region.x[1] - region.x[0], region.y[1] - region.y[0])
    gx, gy = np.broadcast_arrays(region.x[:, None], region.y[None, :])
    near = np.hypot(gx - 0.5, gy - 0.3) < r - h
    assert near.any() and region.mask[near].all()


@pytest.mark.slow
def test_mode_workspaces_draw_joint_limit_edges_apart_from_type_one_edges():
    """The per-mode workspaces of a robot with joint limits: each dark map's edges are drawn by
    the constraint that ends them, reach edges (type I) green, joint limits purple dashed, and
    the title names both; a robot without limits has reach edges only."""
    from matplotlib.colors import to_rgba

    from jaxik import plot

    lim = jaxik.Manipulator.paper().replace(joint_limits=LIMITS)
    fig = plot.mode_workspaces(lim, alpha=0.0, n=24, n_alpha=3)
    title = fig.get_suptitle()
    assert "green: type I (reach edge)" in title and "purple dashed: joint limit" in title
    purple, green = (tuple(np.round(to_rgba(c), 3)) for c in ("tab:purple", "tab:green"))
    colours = set()
    for ax in fig.axes:
        for c in ax.collections:
            if hasattr(c, "levels") and any(len(p.vertices) for p in c.get_paths()):
                colours |= {tuple(np.round(e, 3)) for e in np.atleast_2d(c.get_edgecolor())}
    assert purple in colours and green in colours
    plain = plot.mode_workspaces(jaxik.Manipulator.paper(), alpha=0.0, n=24, n_alpha=3)
    assert "joint limit" not in plain.get_suptitle() and "type I (reach edge)" in plain.get_suptitle()


@pytest.mark.slow  # compiles the free radius
def test_a_centre_on_the_type_ii_curve_is_singular_as_the_radius_judges_it():
    jaxik.enable_x64()
    robot = jaxik.Manipulator.paper()
    fr = jaxik.singularity_free_radius(robot, 0.5, 0.3, 0.1, 0)
    assert jaxik.RADIUS_LIMITS[int(fr.limit)] == "type II"
    px, py = (float(v) for v in np.asarray(fr.point))
    assert float(jaxik.singularity_free_radius(robot, px, py, 0.1, 0).radius) == 0
    region = jaxik.singularity_free_region(robot, px, py, 0.1, 0, n=41)
    assert int(region.status) == 2 and float(region.area) == 0

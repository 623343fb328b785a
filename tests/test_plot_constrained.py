"""Figures of a robot with joint limits (and other constraints): every title, legend and axis
label says what the figure draws for that robot. Small grids (24 x 24), Agg backend."""

import dataclasses
import inspect

import numpy as np
import pytest
from matplotlib.colors import to_rgba

import jaxik
from jaxik import plot
from jaxik.plot import _animation
from jaxik.plot._common import alpha_label, boundary_failures, draw_type2, figure, grid
from jaxik.plot._mechanism import _statics_units

N = 24
LIMITS = np.array([[-1.39, 2.68], [-2.12, 2.91], [-2.09, 2.80]])  # mode 0 at alpha 0: stops and reach edges


@pytest.fixture(scope="module")
def limited():
    return jaxik.Manipulator.paper().replace(joint_limits=LIMITS)


def with_length_unit(robot, unit):
    """The robot with a length unit: the ``length_unit`` field where the Manipulator has one,
    else the attribute set on this instance (the plots read it with getattr)."""
    if "length_unit" in {f.name for f in dataclasses.fields(robot)}:
        return robot.replace(length_unit=unit)
    object.__setattr__(robot, "length_unit", unit)
    return robot


def _map_axes(fig):
    return [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]


def _line_colours(ax):
    """RGBA of every contour line drawn in the axes."""
    out = set()
    for c in ax.collections:
        if hasattr(c, "levels") and any(len(p.vertices) for p in c.get_paths()):
            out |= {tuple(np.round(e, 3)) for e in np.atleast_2d(c.get_edgecolor())}
    return out


def test_boundary_cells_are_classified_by_the_constraint_that_fails_outside(limited):
    """Mode 0 at alpha = 0: the outer side of the boundary holds joint stops as well as reach
    edges; a joint-stop cell is one the robot without limits reaches, a reach-edge cell one
    where some leg's reach margin is negative."""
    xlo, xhi, ylo, yhi = jaxik.default_box(limited)
    xs, ys = np.linspace(xlo, xhi, 61), np.linspace(ylo, yhi, 61)
    sol = jaxik.ik(limited, xs[:, None], ys[None, :], 0.0, mode=0, reasons=True)
    outer = boundary_failures(np.asarray(sol.valid), np.asarray(sol.failed))
    stops = (outer & int(jaxik.Failure.JOINT_LIMIT)) != 0
    reach = (outer & int(jaxik.Failure.REACH)) != 0
    assert stops.sum() > 20 and reach.sum() > 20, (stops.sum(), reach.sum())
    free = np.asarray(jaxik.ik(jaxik.Manipulator.paper(), xs[:, None], ys[None, :], 0.0, mode=0).valid)
    assert free[stops & ~reach].all()
    assert (np.asarray(sol.margin).min(-1)[reach] < 0).all()
    assert not outer[np.asarray(sol.valid)].any()


def test_singularity_maps_draw_and_label_joint_stops_apart_from_reach_edges(limited):
    """With joint limits the edges of each mode are drawn as reach edges (green) and joint stops
    (purple dashed), each panel naming only what it draws; 8 modes lie on a grid of 2 x 4."""
    import test_figures_layout as layout

    fig = plot.singularity_maps(limited, alpha=0.0, modes=range(8), n=N)
    axes = _map_axes(fig)
    assert len(axes) == 8
    assert len({round(ax.get_position().y0, 3) for ax in axes}) == 2
    assert len({round(ax.get_position().x0, 3) for ax in axes}) == 4
    purple, green = (tuple(np.round(to_rgba(c), 3)) for c in ("tab:purple", "tab:green"))
    for ax in axes:
        title, colours = ax.get_title(), _line_colours(ax)
        assert ("joint limit" in title) == (purple in colours), title
        assert ("type I (reach edge)" in title) == (green in colours), title
        assert ("type II" in title) == (tuple(np.round(to_rgba("k"), 3)) in colours), title
    assert "joint limit" in axes[0].get_title() and "reach edge" in axes[0].get_title()
    assert layout.layout_problems(fig) == []
    plain = plot.singularity_maps(jaxik.Manipulator.paper(), alpha=0.0, modes=(0,), n=N)
    assert "joint limit" not in plain.axes[0].get_title() and "reach edge" in plain.axes[0].get_title()
    with pytest.raises(ValueError, match="mode"):
        plot.singularity_maps(limited, modes=(9,), n=N)


def test_type2_curve_is_named_only_where_drawn():
    import matplotlib

    fig = figure(2, 2)
    ax = fig.add_subplot(1, 1, 1)
    x = np.linspace(0, 1, 8)
    assert draw_type2(ax, x, x, np.ones((8, 8))) == []
    assert draw_type2(ax, x, x, np.full((8, 8), np.nan)) == []
    assert draw_type2(ax, x, x, x[:, None] - 0.5 + 0 * x) == ["black: type II"]
    assert isinstance(ax.collections[-1], matplotlib.contour.ContourSet)


def test_explore_and_mechanism_modes_say_which_constraint_a_mode_violates(limited):
    """(0.5, 0.3, 0) is within every leg's reach: the modes that fail there stop at a joint
    limit, and the figures say so instead of 'unreachable'."""
    sol = jaxik.ik(limited, 0.5, 0.3, 0.0, reasons=True)
    bad = np.flatnonzero(~np.asarray(sol.valid))
    assert bad.size and (np.asarray(sol.margin) > 0).all()
    fig = plot.explore(limited, 0.5, 0.3, 0.0, mode=int(bad[0]), n=N)
    assert "joint limit" in fig.axes[1].get_title() and "unreachable" not in fig.axes[1].get_title()
    assert "joint limit" in fig.axes[0].get_title()
    fig = plot.mechanism_modes(limited, 0.5, 0.3, 0.0)
    for m in bad:
        assert "joint limit" in fig.axes[m].get_title() and "unreachable" not in fig.axes[m].get_title()


@pytest.mark.slow
def test_uniqueness_title_and_colours_come_from_the_map(limited):
    """Fig. 8 of a robot with limits: its map holds fewer than 8 configurations in places; the
    title lists the counts that occur, and every count 0..8 has a colour of its own."""
    fig = plot.solution_count(limited, np.pi / 4, n=N)
    title = fig.get_suptitle()
    xs, ys = grid(limited, N)
    sol = jaxik.ik(limited, xs[:, None], ys[None, :], np.pi / 4)
    counts = sorted(set(plot.distinct_solutions(sol.q, sol.valid).ravel().tolist()) - {0})
    assert len(counts) > 1 and "every reachable pose has 8" not in title, title
    for v in counts:
        assert f"{v} (" in title, (v, title)
    assert "joint limits" in title
    mesh = _map_axes(fig)[1].collections[0]
    assert len({float(mesh.norm(v)) for v in range(9)}) == 9
    paper = plot.solution_count(jaxik.Manipulator.paper(), np.pi / 4, n=N).get_suptitle()
    assert "every reachable pose has 8 distinct configurations" in paper


@pytest.mark.slow
def test_workspace_maps_over_an_orientation_range_and_mode_note(limited):
    fig = plot.workspace_maps(limited, n=N, n_alpha=6, alpha_range=(-0.5, 1.0))
    titles = [ax.get_title() for ax in _map_axes(fig)]
    assert titles[-2].startswith("maximal (some α in [-0.5, 1] rad)")
    assert titles[-1].startswith("dexterous (every α in [-0.5, 1] rad)")
    assert [t.split("\n")[0] for t in titles[:-2]] == ["α = 0", "α = π/6", "α = π/4"]
    assert "differ" in fig.get_suptitle() and "same" not in fig.get_suptitle()
    paper = plot.workspace_maps(jaxik.Manipulator.paper(), n=N, n_alpha=6, alpha_range=(-0.5, 1.0))
    assert "every mode has the same one" in paper.get_suptitle()
    with pytest.raises(ValueError, match="degrees"):
        plot.workspace_maps(limited, n=N, alpha_range=(-30, 30))
    with pytest.raises(ValueError, match="alpha_range"):
        plot.workspace_maps(limited, n=N, alpha_range=(1.0, -1.0))
    with pytest.raises(ValueError, match="alphas"):
        plot.workspace_maps(limited, n=N, alphas=(2.0,), alpha_range=(-0.5, 1.0))


@pytest.mark.slow
def test_mode_workspaces_names_the_constraints_of_its_reference_line():
    """The black line of a robot with joint limits and passive-joint limits is the mode's
    workspace with reach and joint limits: the title says so (not 'reach alone'); a robot with
    joint limits only has no line and the title names none."""
    both = jaxik.Manipulator.paper().replace(joint_limits=LIMITS, elbow_limits=[[0.2, 3.0], [-3.0, 3.0], [-3.0, 3.0]])
    fig = plot.mode_workspaces(both, alpha=0.0, n=16, n_alpha=3)
    assert "reach and joint limits" in fig.get_suptitle() and "reach alone" not in fig.get_suptitle()
    only = plot.mode_workspaces(jaxik.Manipulator.paper().replace(joint_limits=LIMITS), alpha=0.0, n=16, n_alpha=3)
    assert "black line" not in only.get_suptitle() and "reach alone" not in only.get_suptitle()
    black = tuple(np.round(to_rgba("k"), 3))
    assert not any(black in _line_colours(ax) for ax in _map_axes(only))


def test_animate_path_counts_reachable_samples_and_spans_the_whole_path(tmp_path, monkeypatch):
    """A path that leaves the workspace: the joint panel says 'k of T samples reachable' and its
    sample axis covers every sample, the unreachable tail included."""
    robot = jaxik.Manipulator.paper()
    T = 12
    pose = np.stack([np.linspace(0.5, 4.0, T), np.full(T, 0.3), np.zeros(T)], -1)
    jp = jaxik.ik_path(robot, pose, 0)
    k = int(np.asarray(jp.valid).sum())
    assert 0 < k < T and not np.asarray(jp.valid)[-1]
    figs = []
    orig = _animation.figure
    monkeypatch.setattr(_animation, "figure", lambda *a, **kw: figs.append(orig(*a, **kw)) or figs[-1])
    plot.animate_path(robot, jp, tmp_path / "p.gif", pose=pose, stride=6, dpi=20)
    bx = figs[0].axes[1]
    assert f"{k} of {T} samples reachable" in bx.get_title()
    lo, hi = bx.get_xlim()
    assert lo <= 0 and hi >= T - 1


def test_length_unit_labels_the_length_axes(limited):
    robot = with_length_unit(jaxik.Manipulator.paper(), "m")
    sol = jaxik.ik(robot, 0.5, 0.3, 0.2, mode=0)
    ax = plot.draw(robot, sol.q, 0.5, 0.3, 0.2).axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (m)", "y (m)")
    fig = plot.singularity_maps(robot, modes=(0,), n=N)
    assert (fig.axes[0].get_xlabel(), fig.axes[0].get_ylabel()) == ("xS (m)", "yS (m)")
    assert _statics_units(robot, False) == ("m per rad", "1/m")
    ax = plot.draw(jaxik.Manipulator.paper(), sol.q, 0.5, 0.3, 0.2).axes[0]
    assert ax.get_xlabel() == "x (length)"


def test_orientations_in_titles_carry_their_unit():
    assert alpha_label(0.3) == "0.3 rad"
    assert [alpha_label(v) for v in (0.0, np.pi / 4, -np.pi / 4, 2 * np.pi / 3, np.pi)] == [
        "0", "π/4", "-π/4", "2π/3", "π"]


def test_fig14_forward_check_along_leg_1_adds_the_joint_offsets():
    """Fig. 14's forward check along leg 1 turns the crank by its reading plus its offset: the
    error stays at rounding level for a calibrated robot (0.3 rad off without the offset)."""
    robot = jaxik.Manipulator.paper().replace(joint_offsets=[0.3, -0.2, 0.1])
    xs = np.linspace(0.2, 0.8, 7)
    sol = jaxik.ik(robot, xs, 0.3, 0.2, mode=0, elbow=True)
    assert np.asarray(sol.valid).all()
    err = np.asarray(jaxik.leg_chain_error(robot, sol.q, sol.elbow, xs, 0.3, 0.2))[:, 0]
    assert err.max() < 1e-12


def test_every_public_plot_function_documents_args_and_returns():
    public = {n for n, f in vars(plot).items()
              if not n.startswith("_") and callable(f) and getattr(f, "__module__", "").startswith("jaxik.")}
    assert set(plot.__all__) == public
    for name in plot.__all__:
        obj = getattr(plot, name)
        if inspect.isclass(obj):
            continue
        doc = inspect.getdoc(obj) or ""
        assert "Args:" in doc and "Returns:" in doc, name
        for p in inspect.signature(obj).parameters:
            assert p in doc, (name, p)

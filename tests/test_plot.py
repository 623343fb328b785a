import numpy as np
import pytest

import jaxik
from jaxik import plot
from jaxik.plot import _paper
from jaxik.plot._common import figure
from jaxik.plot._joints import _break_wraps


def test_write_all_writes_every_builder(tmp_path, monkeypatch):
    """write_all saves each (name, builder) of paper_figures, atomically. Cheap builders here:
    every real figure is built, checked and saved by tests/test_figures_layout.py."""
    robot = jaxik.Manipulator.paper()

    def tiny():
        fig = figure(2, 2)
        fig.add_subplot(1, 1, 1).plot([0, 1], [0, 1])
        return fig

    monkeypatch.setattr(_paper, "paper_figures", lambda robot, resolution: [("a.png", tiny), ("b.png", tiny)])
    written = plot.write_all(robot, tmp_path / "figs", resolution=21)
    assert [p.name for p in written] == ["a.png", "b.png"]
    for p in written:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["a.png", "b.png"], "no temporary files left"


def test_break_wraps_cuts_only_jumps():
    z = np.array([[3.0, 3.1, -3.1, -3.0], [2.9, 3.0, 3.1, -3.1]])
    out = _break_wraps(z)
    assert np.isnan(out[0, 1]) and np.isnan(out[0, 2]) and out[0, 0] == 3.0


def test_draw_returns_figure():
    robot = jaxik.Manipulator.paper()
    sol = jaxik.ik(robot, 0.5, 0.3, 0.2, mode=0)
    fig = plot.draw(robot, sol.q, 0.5, 0.3, 0.2)
    assert len(fig.axes) == 1


def test_figures_display_as_png_in_ipython():
    """A jaxik.plot figure ending a notebook cell is shown as a picture, without pyplot or
    %matplotlib inline (IPython's formatter finds _repr_png_)."""
    formatters = pytest.importorskip("IPython.core.formatters")
    fig = figure(2, 1.5)
    fig.add_subplot(1, 1, 1).plot([0, 1], [1, 0])
    data, _ = formatters.DisplayFormatter().format(fig)
    assert data["image/png"][:8] == b"\x89PNG\r\n\x1a\n"
    from matplotlib.figure import Figure

    plain = Figure()
    assert "image/png" not in formatters.DisplayFormatter().format(plain)[0], "the test relies on no backend hook"


def test_distinct_solutions_counts_merged_and_wrapped_modes():
    rng = np.random.default_rng(0)
    q = rng.uniform(-3, 3, (4, 8, 3))
    valid = np.ones((4, 8), bool)
    q[1] = q[1, 0]                       # all 8 the same configuration
    q[2, 4:] = q[2, :4]                  # pairs merged (one leg on its reach edge)
    q[2, 5, 1] = np.pi - 1e-9            # ... also across the +-pi wrap
    q[2, 1, 1] = -np.pi + 1e-9
    valid[3, 2:] = False                 # unreachable modes do not count
    assert plot.distinct_solutions(q, valid).tolist() == [8, 1, 4, 2]


@pytest.mark.slow
def test_fixed_q1_branches_are_continuous_closed_and_hold_q1():
    """Fig. 11: one chain branch and leg-2/3 branch pair over the map: the loops close, crank 1
    is q1, and alpha has no jump between neighbours (the hold rule's per-point choice jumps)."""
    robot = jaxik.Manipulator.paper()
    xs, ys = np.linspace(-1.0, 2.0, 41), np.linspace(-1.0, 2.0, 41)
    q1 = np.pi / 4
    jumps = []
    for tau in (1, -1):
        q, alpha, valid = (np.asarray(v) for v in plot.fixed_q1_branches(robot, xs, ys, q1, tau, (1, 1)))
        assert valid.sum() > 100
        assert np.allclose(q[valid][:, 0], q1, atol=1e-9)
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        res = np.asarray(jaxik.closure_residual(robot, np.where(valid[..., None], q, 0.0), X, Y,
                                                np.where(valid, alpha, 0.0)))
        assert np.abs(res[valid]).max() < 1e-12
        inner = _eroded(valid, 2)  # at the edges (a leg or the chain stretched) angles vary like sqrt
        jumps.append(_max_jump(np.where(inner, alpha, np.nan)))
        # With l1 = l2 a crank swings by ~pi where its platform vertex passes over its base.
        a = np.asarray(jaxik.platform_vertices(robot, X, Y, np.where(valid, alpha, 0.0)))  # (nx, ny, 3, 2)
        far = np.linalg.norm(a - np.asarray(robot.base), axis=-1) > 0.3
        for i in (1, 2):
            jumps.append(_max_jump(np.where(_eroded(inner & far[..., i], 1), q[..., i], np.nan)))
    assert max(jumps) < 0.5, jumps
    pos = jaxik.ik_position(robot, *np.meshgrid(xs, ys, indexing="ij"), method="hold", q1=q1, mode=0)
    held = np.asarray(pos.valid) & (np.asarray(pos.rule) == 2)
    old = _max_jump(np.where(_eroded(held, 2), np.asarray(pos.alpha), np.nan))
    assert old > 1.0, "the per-point choice by cost jumps (why Fig. 11 draws the branches)"


def _eroded(mask, k):
    for _ in range(k):
        inner = mask.copy()
        inner[1:] &= mask[:-1]
        inner[:-1] &= mask[1:]
        inner[:, 1:] &= mask[:, :-1]
        inner[:, :-1] &= mask[:, 1:]
        inner[[0, -1]] = inner[:, [0, -1]] = False
        mask = inner
    return mask


def _max_jump(v):
    """Largest wrapped difference between grid neighbours (NaN cells skipped)."""
    return max(np.nanmax(np.abs(np.angle(np.exp(1j * np.diff(v, axis=a))))) for a in (0, 1))


def test_mechanism_drawing_of_any_robot_uses_a_reachable_pose():
    """A shifted, non-symmetric robot: the old fixed pose (0.5, 0.35, pi/6) is out of its
    workspace (8 empty panels before); inner_pose is reachable and every panel is drawn."""
    rng = np.random.default_rng(3)
    paper = jaxik.Manipulator.paper()
    robot = jaxik.Manipulator(base=1.6 * np.asarray(paper.base) + [3.0, -2.0] + rng.normal(0, 0.05, (3, 2)),
                              crank=1.4 + rng.normal(0, 0.1, 3), coupler=1.2 + rng.normal(0, 0.1, 3),
                              platform=np.asarray(paper.platform) + rng.normal(0, 0.03, (3, 2)))
    assert not np.asarray(jaxik.ik(robot, 0.5, 0.35, np.pi / 6).valid).any()
    x, y, alpha = plot.inner_pose(robot)
    sol = jaxik.ik(robot, x, y, alpha)
    assert np.asarray(sol.valid).all() and np.asarray(sol.margin).min() > 0.1
    fig = plot.mechanism_modes(robot)
    assert all("unreachable" not in ax.get_title() and len(ax.lines) >= 6 for ax in fig.axes)


def test_explore_draws_reachable_and_unreachable_poses():
    """The callback an interactive widget calls: any pose, reachable or not; bad mode refused."""
    import test_figures_layout as layout

    robot = jaxik.Manipulator.paper()
    for x, n_modes in ((0.5, 8), (3.5, 0)):
        fig = plot.explore(robot, x, 0.3, 0.2, mode=1, n=24)  # the grid of test_plot_constrained: one compile
        assert len(fig.axes) == 3 and f"{n_modes} of 8 modes valid" in fig.axes[2].get_title()
        assert layout.layout_problems(fig) == []
    assert "unreachable" in fig.axes[1].get_title()
    with pytest.raises(ValueError, match="mode"):
        plot.explore(robot, 0.5, 0.3, 0.2, mode=8)


@pytest.mark.slow
def test_animate_path_writes_a_gif_atomically(tmp_path):
    """A circle in mode 7 crosses a type-II singularity: a GIF of every other sample; bad
    input refused before anything is written."""
    from PIL import Image

    robot = jaxik.Manipulator.paper()
    t = np.linspace(0, 2 * np.pi, 24)
    pose = np.stack([0.5 + 0.15 * np.cos(t), 0.3 + 0.15 * np.sin(t), 0.3 * np.sin(2 * t)], -1)
    jp = jaxik.ik_path(robot, pose, 7)
    assert np.asarray(jp.type2_crossing).any()
    out = plot.animate_path(robot, jp, tmp_path / "circle.gif", pose=pose, stride=2, dpi=40)
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == 12
    assert sorted(p.name for p in tmp_path.iterdir()) == ["circle.gif"]
    with pytest.raises(ValueError, match="pose="):  # the path carries its poses: another pose path is refused
        plot.animate_path(robot, jp, tmp_path / "b.gif", pose=pose[::-1])
    with pytest.raises(ValueError, match="gif"):
        plot.animate_path(robot, jp, tmp_path / "b.png", pose=pose)
    with pytest.raises(ValueError, match="one path"):
        plot.animate_path(robot, jp, tmp_path / "b.gif", pose=pose[:5])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["circle.gif"]


@pytest.mark.slow
def test_sweep_maps_from_a_saved_sweep(tmp_path):
    """jaxik plot SWEEP.npz: the maps come from the file (no recomputation), text laid out."""
    import test_figures_layout as layout

    robot = jaxik.Manipulator.paper()
    ws = jaxik.sweep(robot, x=(-1, 2, 9), y=(-1, 2, 8), alpha=(-1, 1, 5))  # as in test_workspace: one compile
    ws.save(tmp_path / "s.npz")
    (path,) = plot.write_sweep_figures(tmp_path / "s.npz", tmp_path / "figs")
    assert path.name == "sweep_maps.png" and path.read_bytes()[:4] == b"\x89PNG"
    fig = plot.sweep_maps(ws := jaxik.Workspace.load(tmp_path / "s.npz"))
    maps = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(maps) == 6
    assert layout.layout_problems(fig) == []
    # The condition number on a log scale clipped at its 95th percentile (a linear scale to the
    # largest value leaves the map black), the swept range in the titles.
    from matplotlib.colors import LogNorm

    norm = [ax for ax in maps if "cond" in ax.get_title()][0].collections[0].norm
    cond = np.asarray(ws.best_cond, float)
    assert isinstance(norm, LogNorm) and norm.vmax == pytest.approx(np.percentile(cond[np.isfinite(cond)], 95))
    assert maps[0].get_title().startswith("maximal (some α in [-1, 1] rad)"), maps[0].get_title()
    with pytest.raises(ValueError, match="not a jaxik workspace"):
        np.savez(tmp_path / "bad.npz", meta=np.array('{"format": "other"}'))
        plot.write_sweep_figures(tmp_path / "bad.npz", tmp_path / "figs")


def test_path_frames_come_from_the_path_results_own_poses(tmp_path):
    """The data step of animate_path reads the poses and joints a path result carries: an
    ik_path (type-II crossings marked; the mechanism's points close the legs), a PosePath
    (converged samples, constraints beyond) and a PositionPath (restarts marked). The last two
    are built from the ik_path's fields: what is checked is the reading, not fk_path."""
    from jaxik.plot._animation import path_frames

    robot = jaxik.Manipulator.paper()
    t = np.linspace(0, 2 * np.pi, 24)
    pose = np.stack([0.5 + 0.15 * np.cos(t), 0.3 + 0.15 * np.sin(t), 0.3 * np.sin(2 * t)], -1)
    jp = jaxik.ik_path(robot, pose, 7)
    fr = path_frames(robot, jp)
    assert np.array_equal(fr.pose, pose) and fr.ok.all() and fr.word == "reachable"
    assert [name for _, name in fr.marks] == ["type-II crossing"]
    assert np.allclose(np.linalg.norm(fr.vertices - fr.elbows, axis=-1), np.asarray(robot.coupler), atol=1e-12)
    no, lost = np.zeros(24, bool), np.arange(24) >= 20
    failed = np.zeros((24, 3), np.uint8)
    failed[3, 1] = int(jaxik.Failure.JOINT_LIMIT)
    pp = jaxik.PosePath(jp.pose, ~lost, np.zeros(24), no, failed, jp.q)
    fr = path_frames(robot, pp, q=jp.q)
    assert fr.word == "converged" and fr.ok.sum() == 20 and fr.beyond.tolist() == (np.arange(24) == 3).tolist()
    assert fr.marks == [] and not fr.ok[lost].any()
    restart = np.arange(24) == 5
    pos = jaxik.PositionPath(jp.q, pose[:, 2], np.full(24, 7, np.int8), ~no, np.zeros(24), np.zeros(24, np.int8),
                             restart, pose)
    fr = path_frames(robot, pos, pose=pose[:, :2])
    assert [name for _, name in fr.marks] == ["restart"] and fr.marks[0][0].tolist() == restart.tolist()
    with pytest.raises(TypeError, match="path must come from"):
        path_frames(robot, (jp.q, jp.valid))
    with pytest.raises(ValueError, match="q= differs"):
        path_frames(robot, pp, q=np.asarray(jp.q) + 0.1)
    out = plot.animate_path(robot, pp, tmp_path / "fk.gif", stride=6, dpi=20)  # no q=: the path carries it
    assert out.read_bytes()[:3] == b"GIF"


#: name -> (old positional arguments after the robot, the same given by keyword): grid sizes,
#: orientation grids, mode lists and resolutions are keyword-only in every figure builder.
_KEYWORD_ONLY = {
    "joint_surfaces": ((0.2, 0, 11), dict(n=11)),
    "joint_maps": ((0.2, 0, 11), dict(n=11)),
    "joint_scatter": (((0, 1, 2), 0, 5, 4), dict(n=5, n_alpha=4)),
    "solution_count": ((0.2, 11), dict(n=11)),
    "draw": ((np.zeros(3), 0.5, 0.3, 0.2, None), dict(ax=None)),
    "explore": ((0.5, 0.3, 0.2, 0, 11), dict(n=11)),
    "ellipses": ((None, 0, None), dict(ax=None)),
    "actuator_maps": ((0.2, 0, 11), dict(n=11)),
    "paper_figures": ((21,), dict(resolution=21)),
    "fixed_q1_maps": ((0.5, 0, 11), dict(n=11)),
    "feasibility_q1": ((11, 4), dict(n=11, n_q1=4)),
    "position_only_maps": ((11,), dict(n=11)),
    "positioning_error_line": ((None, None, 0, 50), dict(n=50)),
    "singularity_maps": ((0.2, (0, 1), 11), dict(modes=(0, 1), n=11)),
    "workspace_maps": ((11, 4), dict(n=11, n_alpha=4)),
    "mode_workspaces": ((0.2, 11, 4), dict(n=11, n_alpha=4)),
    "inner_pose": ((5, 2), dict(n=5, n_alpha=2)),
}


@pytest.mark.parametrize("name", sorted(_KEYWORD_ONLY))
def test_figure_options_are_keyword_only(name):
    """The robot and the data go positionally, the options by keyword: the keyword form binds
    (the figure tests build each figure that way) and the old positional form is refused by
    Python before any work."""
    import inspect

    f = getattr(plot, name)
    robot = jaxik.Manipulator.paper()
    args, kwargs = _KEYWORD_ONLY[name]
    n_data = len(args) - len(kwargs)
    inspect.signature(f).bind(robot, *args[:n_data], **kwargs)
    with pytest.raises(TypeError):
        f(robot, *args)


def test_design_maps_takes_its_range_by_keyword():
    """design_maps(before, after, *, alpha_range, n, n_alpha)."""
    import inspect

    robot = jaxik.Manipulator.paper()
    inspect.signature(plot.design_maps).bind(robot, robot, alpha_range=(-0.5, 0.5), n=11)
    with pytest.raises(TypeError):
        plot.design_maps(robot, robot, (-0.5, 0.5), 11)


def test_write_all_takes_its_resolution_by_keyword(tmp_path):
    with pytest.raises(TypeError):
        plot.write_all(jaxik.Manipulator.paper(), tmp_path, 21)

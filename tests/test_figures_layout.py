"""Every figure of plot.paper_figures: no two drawn texts overlap, none leaves the canvas,
every axis and colorbar is labelled with a unit. Rendered at a small resolution (cheap)."""

import itertools

import pytest
from matplotlib.text import Text

import jaxik
from jaxik import plot
from jaxik.plot._common import figure

# Subprocesses, whole figure sets or command runs: outside the developer loop.
pytestmark = pytest.mark.slow

DPI = 100  # the dpi the figures are saved at (constrained layout's pads snap to pixels)
UNITS = ("(rad)", "(length)", "(length²)", "(length per rad)", "count")


def drawn_texts(fig, dpi=DPI):
    """(text, bbox in pixels) of every non-empty text the renderer actually draws."""
    drawn = {}
    orig = Text.draw

    def record(self, renderer):
        orig(self, renderer)
        if self.get_visible() and self.get_text().strip():
            drawn[id(self)] = (self, self.get_window_extent(renderer))

    Text.draw = record
    try:
        fig.set_dpi(dpi)
        fig.canvas.draw()
    finally:
        Text.draw = orig
    return list(drawn.values())


def _overlap(b1, b2, tol):
    return min(b1.x1, b2.x1) - max(b1.x0, b2.x0) > tol and min(b1.y1, b2.y1) - max(b1.y0, b2.y0) > tol


def layout_problems(fig, tol=0.5):
    """Overlapping text pairs, texts outside the canvas and an axes' texts under another axes
    (a colorbar over a 3-D axis label), as readable strings."""
    texts = drawn_texts(fig)
    w, h = fig.canvas.get_width_height()
    out = []
    for t, b in texts:
        for ax in fig.axes:
            if t.axes is not None and ax is not t.axes and ax.get_visible() and _overlap(b, ax.bbox, tol):
                out.append(f"under another axes: {t.get_text()!r} under {ax.get_label() or ax.get_title()!r}")
    for t, b in texts:
        if b.x0 < -tol or b.y0 < -tol or b.x1 > w + tol or b.y1 > h + tol:
            out.append(f"outside the canvas: {t.get_text()!r} {b.bounds}")
    for (t1, b1), (t2, b2) in itertools.combinations(texts, 2):
        if _overlap(b1, b2, tol):
            out.append(f"overlap: {t1.get_text()!r} / {t2.get_text()!r}")
    return out


def test_detector_sees_overlap_and_clipping():
    fig = figure(3, 2)
    ax = fig.add_subplot(1, 1, 1)
    ax.text(0.5, 0.5, "first text", transform=ax.transAxes)
    ax.text(0.52, 0.5, "second text", transform=ax.transAxes)
    ax.text(1.2, 0.5, "far beyond the right edge", transform=ax.transAxes)
    inset = fig.add_axes([0.1, 0.1, 0.2, 0.2])
    inset.set_label("inset")
    ax.text(0.05, 0.1, "hidden", transform=ax.transAxes)
    problems = layout_problems(fig)
    assert any("overlap: 'first text' / 'second text'" in p for p in problems), problems
    assert any("outside the canvas: 'far beyond" in p for p in problems), problems
    assert any("under another axes: 'hidden' under 'inset'" in p for p in problems), problems
    fig = figure(3, 2)
    fig.add_subplot(1, 1, 1).set(xlabel="x (length)", ylabel="y (length)")
    assert layout_problems(fig) == []


def _labelled(ax):
    """Axis labels missing a unit, for 2-D and 3-D axes and colorbars."""
    names = ["x", "y"] + (["z"] if hasattr(ax, "get_zlabel") else [])
    missing = []
    for n in names:
        axis = getattr(ax, f"{n}axis")
        if not axis.get_visible() or not any(t.get_visible() and t.get_text() for t in axis.get_ticklabels()):
            continue  # an axis without tick labels (a mechanism drawing's twin, a colorbar's other side)
        label = getattr(ax, f"get_{n}label")()
        if not any(u in label for u in UNITS):
            missing.append(f"{n}: {label!r}")
    return missing


@pytest.fixture(scope="module")
def figures():
    robot = jaxik.Manipulator.paper()
    return [(name, build()) for name, build in plot.paper_figures(robot, resolution=21)]


def test_paper_figures_have_no_overlapping_or_clipped_text(figures):
    bad = {name: p for name, fig in figures if (p := layout_problems(fig))}
    assert not bad, bad


def test_paper_figures_label_every_axis_with_a_unit(figures):
    bad = {}
    for name, fig in figures:
        for ax in fig.axes:
            if ax.get_label() == "<colorbar>" or ax.get_visible():
                if missing := _labelled(ax):
                    bad.setdefault(name, []).extend(missing)
    assert not bad, bad


def test_paper_figures_cover_figs_5_to_14_and_save_as_png(figures, tmp_path):
    names = [name for name, _ in figures]
    for k in range(5, 15):
        assert any(n.startswith(f"fig{k:02d}_") for n in names), k
    for name, fig in figures:
        fig.set_dpi(30)  # cheap; the layout tests above drew them at the saved dpi
        p = plot.save(fig, tmp_path / name)
        assert p.stat().st_size > 2000 and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name

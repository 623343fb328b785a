import numpy as np
import pytest

import jaxik
from jaxik import plot


def test_write_all_figures(tmp_path):
    robot = jaxik.Manipulator.paper()
    written = plot.write_all(robot, tmp_path / "figs", resolution=21)
    names = sorted(p.name for p in written)
    for k in range(5, 15):
        assert any(n.startswith(f"fig{k:02d}_") for n in names), k
    for p in written:
        assert p.stat().st_size > 5000 and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == names, "no temporary files left"


def test_break_wraps_cuts_only_jumps():
    z = np.array([[3.0, 3.1, -3.1, -3.0], [2.9, 3.0, 3.1, -3.1]])
    out = plot._break_wraps(z)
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
    fig = plot._figure(2, 1.5)
    fig.add_subplot(1, 1, 1).plot([0, 1], [1, 0])
    data, _ = formatters.DisplayFormatter().format(fig)
    assert data["image/png"][:8] == b"\x89PNG\r\n\x1a\n"
    from matplotlib.figure import Figure

    plain = Figure()
    assert "image/png" not in formatters.DisplayFormatter().format(plain)[0], "the test relies on no backend hook"

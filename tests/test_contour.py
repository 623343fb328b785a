"""Level curves as polylines (marching squares), the singularity loci's curves and the
command that exports them."""

import json

import numpy as np
import pytest

import jaxik
from jaxik import cli
from jaxik._contour import contour_lines


def test_circle_and_matplotlib_agree():
    """A circle's level curve is one closed polyline on the circle (to the interpolation's
    h^2); a field with saddles gives the same vertices as matplotlib's contour, each on the
    bilinear zero set of its cell edge."""
    g = np.linspace(-1, 1, 41)
    (line,) = contour_lines(g, g, g[:, None] ** 2 + g[None, :] ** 2, 0.25)
    assert np.array_equal(line[0], line[-1]) and len(line) > 40
    assert np.max(np.abs(np.hypot(*line.T) - 0.5)) < 3e-3
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    x, y = np.linspace(-2, 2, 61), np.linspace(-1.5, 1.7, 47)
    f = np.sin(3 * x[:, None]) * np.cos(2 * y[None, :]) + 0.1 * x[:, None]
    lines = contour_lines(x, y, f, 0.0)
    ref = plt.contour(x, y, f.T, [0.0]).allsegs[0]
    plt.close("all")
    ours = np.unique(np.round(np.concatenate(lines), 12), axis=0)
    theirs = np.unique(np.round(np.concatenate(ref), 12), axis=0)
    assert ours.shape == theirs.shape and np.allclose(ours, theirs, atol=1e-12)


def test_nan_cells_cut_curves_and_bad_input():
    """Cells with a NaN corner are skipped (the curve stops there); shapes and levels are checked."""
    g = np.linspace(-1, 1, 21)
    f = np.where(g[:, None] > 0.3, np.nan, g[None, :] + 0 * g[:, None])   # the line y = 0, cut at x > 0.3
    (line,) = contour_lines(g, g, f, 0.0)
    assert np.allclose(line[:, 1], 0.0) and line[:, 0].max() <= 0.3 and line[:, 0].min() == -1
    assert contour_lines(g, g, np.full((21, 21), np.nan)) == []
    with pytest.raises(ValueError, match="shape"):
        contour_lines(g, g[:5], f)
    with pytest.raises(ValueError, match="finite"):
        contour_lines(g, g, f, np.nan)


@pytest.mark.slow
def test_loci_curves_lie_on_det_a_zero(tmp_path, capsys):
    """The type-II curve's points have |det A| at the interpolation's level (h^2 of the field's
    scale) by an independent IK and Jacobian at each point, on a robot whose det A is smooth in
    the valid region (l1 != l2: no leg folds onto its base joint inside it); `jaxik loci`
    exports the same curves as JSON and CSV, in degrees or radians."""
    robot, alpha, mode = jaxik.Manipulator.symmetric(crank=1.0, coupler=0.8), np.pi / 6, 0
    box = jaxik.default_box(robot)
    loci = jaxik.singularity_loci(robot, alpha, mode, x=(box[0], box[1], 121), y=(box[2], box[3], 121))
    curves = loci.curves("type2")
    assert curves and loci.curves("edge")
    pts = np.concatenate(curves)
    sol = jaxik.ik(robot, pts[:, 0], pts[:, 1], alpha, mode=mode)
    h = loci.x[1] - loci.x[0]
    inner = np.asarray(sol.valid) & (np.min(np.asarray(sol.margin), -1) > 3 * h)   # det A ~ sqrt(margin) at the edge
    det = np.asarray(jaxik.singularity(robot, sol.q, pts[:, 0], pts[:, 1], alpha).det_a)[inner]
    scale = np.nanmax(np.abs(loci.det_a))
    assert inner.mean() > 0.8 and np.max(np.abs(det)) < 1e-3 * scale, (np.max(np.abs(det)), scale)
    with pytest.raises(ValueError, match="kind"):
        loci.curves("type1")
    out = tmp_path / "loci.json"
    flags = ["--crank", "1", "--coupler", "0.8", "--resolution", "121"]
    assert cli.main(["loci", "--alpha", "30deg", "--mode", "0", *flags, "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["mode"] == 0 and abs(doc["alpha"] - alpha) < 1e-15
    assert [len(c) for c in doc["type2"]] == [len(c) for c in curves]
    assert np.allclose(np.concatenate([np.asarray(c) for c in doc["type2"]]), pts)
    csv = tmp_path / "loci.csv"
    assert cli.main(["loci", "--alpha", "pi/6", "--mode", "0", *flags, "--out", str(csv)]) == 0
    rows = csv.read_text().splitlines()
    assert rows[0] == "kind,curve,x,y" and sum(r.startswith("type2,") for r in rows) == len(pts)
    capsys.readouterr()
    assert cli.main(["loci", "--alpha", "1", "--mode", "0", "--out", str(tmp_path / "l.txt")]) == 2
    assert ".json or .csv" in capsys.readouterr().err and not (tmp_path / "l.txt").exists()

"""jaxik singularity-free: one pose's table, a file of poses, the region's figure, bad input."""

import csv

import numpy as np
import pytest

import jaxik

pytestmark = pytest.mark.slow  # command runs


def _number(text, key):
    line = next(line for line in text.splitlines() if line.startswith(key))
    return float(line.split()[1])


def test_one_pose_prints_the_radius_and_what_bounds_it(capsys):
    from jaxik.cli import main

    assert main(["singularity-free", "0.5", "0.3", "0.1", "--mode", "0"]) == 0
    out = capsys.readouterr().out
    fr = jaxik.singularity_free_radius(jaxik.Manipulator.paper(), 0.5, 0.3, 0.1, 0)
    assert _number(out, "radius") == pytest.approx(float(fr.radius), rel=1e-9)
    assert f"bounded by {jaxik.RADIUS_LIMITS[int(fr.limit)]}" in out
    # A centre outside the mode's workspace: radius 0, and why.
    assert main(["singularity-free", "5", "5", "0", "--mode", "3"]) == 0
    out = capsys.readouterr().out
    assert _number(out, "radius") == 0 and "the centre itself fails: reach" in out


def test_orientation_range_is_the_least_radius_over_it(capsys):
    from jaxik.cli import main

    assert main(["singularity-free", "0.5", "0.3", "0.2", "--mode", "0", "--alpha-to", "0"]) == 0
    out = capsys.readouterr().out
    robot = jaxik.Manipulator.paper()
    want = float(jaxik.singularity_free_radius(robot, 0.5, 0.3, (0.0, 0.2), 0).radius)
    assert _number(out, "radius") == pytest.approx(want, rel=1e-9)
    single = [float(jaxik.singularity_free_radius(robot, 0.5, 0.3, a, 0).radius) for a in (0.0, 0.1, 0.2)]
    assert want <= min(single) * (1 + 1e-9)


def test_a_file_of_poses_gives_one_row_each(tmp_path, capsys):
    from jaxik.cli import main

    poses = np.array([[0.5, 0.3, 0.1], [0.4, 0.6, -0.2], [9.0, 9.0, 0.0]])
    (tmp_path / "in.csv").write_text("x,y,alpha\n" + "\n".join(",".join(map(repr, p)) for p in poses.tolist()) + "\n")
    out = tmp_path / "r.csv"
    assert main(["singularity-free", "--input", str(tmp_path / "in.csv"), "--mode", "2", "--out", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    # one pose at a time: the kernel of the one-pose test (a batch of 3 would compile another)
    radius = np.array([float(jaxik.singularity_free_radius(jaxik.Manipulator.paper(), *p, 2).radius) for p in poses])
    assert [int(r["row"]) for r in rows] == [0, 1, 2]
    np.testing.assert_allclose([float(r["radius"]) for r in rows], radius, rtol=1e-9)
    assert [r["valid"] for r in rows] == ["True", "True", "False"]
    assert rows[2]["limit"] == "reach" and float(rows[2]["radius"]) == 0
    assert main(["singularity-free", "--input", str(tmp_path / "in.csv"), "--mode", "2", "--valid-only",
                 "--format", "csv"]) == 0
    kept = [line for line in capsys.readouterr().out.splitlines() if line and not line.startswith("#")]
    assert len(kept) == 1 + int(np.sum(radius > 0))


def test_plot_writes_the_region_figure(tmp_path, capsys):
    from jaxik.cli import main

    out = tmp_path / "region.png"
    assert main(["singularity-free", "0.5", "0.3", "0.1", "--mode", "0", "--plot", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["region.png"]


@pytest.mark.parametrize("bad", [["0.5", "0.3", "0.1"], ["0.5", "0.3", "0.1", "--mode", "9"],
                                 ["0.5", "0.3", "nan", "--mode", "0"], ["0.5", "0.3", "--mode", "0"],
                                 ["0.5", "0.3", "0", "--mode", "0", "--alpha-to", "7"],
                                 ["0.5", "0.3", "0", "--mode", "0", "--alpha-to", "0"],
                                 ["0.5", "0.3", "0", "--mode", "0", "--plot", "OUT/r.txt"],
                                 ["0.5", "0.3", "0", "--mode", "0", "--plot", "OUT/r.png", "--alpha-to", "1"],
                                 ["--input", "OUT/none.csv", "--mode", "0"]])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, bad):
    from jaxik.cli import main

    args = [a.replace("OUT", str(tmp_path)) for a in bad]
    assert main(["singularity-free", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxik: error:") and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []

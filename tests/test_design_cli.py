"""jaxik design's objectives, constraints, families and fronts: refusals before any work, a
non-symmetric robot designed as it is (its own volume as "before"), an infeasible floor
reported with exit status 1 and nothing written, and the front written as CSV (the solver
replaced by a stand-in where only the command is checked)."""

import csv

import jax.numpy as jnp
import numpy as np
import pytest

import jaxik

ASYM = ("base = [[0, 0], [1.1, 0.05], [0.45, 0.9]]\ncrank = [1, 0.9, 1.05]\ncoupler = [0.95, 1, 1.1]\n"
        "platform = [[-0.3, 0], [0.17, -0.25], [0.12, 0.28]]\n")


def run(args, capsys):
    from jaxik.cli import main

    try:
        code = main(list(args))
    except SystemExit as exit_:
        code = exit_.code
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line(err):
    lines = err.strip().splitlines()
    return len(lines) == 1 and lines[0].startswith("jaxik: error: ")


@pytest.mark.parametrize("args, msg", [
    (["--robot", "asym.toml"], "the robot is not of the budget family"),
    (["--robot", "asym.toml", "--family", "symmetric"], "does not substitute a stand-in"),
    (["--min-gci", "1.5"], "--min-gci must be in (0, 1)"),
    (["--max-link", "-1"], "--max-link must be positive"),
    (["--pareto", "volume", "volume"], "--out must end in .csv"),
    (["--pareto", "volume", "volume", "--out", "f.csv"], "--pareto needs two different objectives"),
    (["--objective", "free-radius", "--home", "0.5", "0.3", "0", "9"], "--home MODE must be an int 0..7"),
])
def test_design_refuses_before_any_work(args, msg, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "asym.toml").write_text(ASYM)
    code, out, err = run(["design", *args] + ([] if "--out" in args else ["--out", "d.toml"]), capsys)
    assert code == 2 and one_line(err) and msg in err, err
    assert not (tmp_path / "d.toml").exists()


@pytest.mark.slow
def test_a_non_symmetric_robot_is_designed_as_it_is(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "asym.toml").write_text(ASYM)
    code, out, err = run(["design", "--robot", "asym.toml", "--family", "per_leg", "--starts", "2", "--steps", "10",
                          "--max-link", "1.2", "--out", "d.toml"], capsys)
    assert code == 0, err
    given = jaxik.Manipulator.from_toml(tmp_path / "asym.toml")
    want = float(jaxik.orientation_volume(given, alpha_range=(-np.pi / 4, np.pi / 4)))
    before = float(next(line for line in out.splitlines() if "before:" in line).split("volume")[1].split()[0])
    assert abs(before - want) <= 1e-5 * want                      # the given robot, not a stand-in
    designed = jaxik.Manipulator.from_toml(tmp_path / "d.toml")
    assert np.allclose(np.asarray(designed.base), np.asarray(given.base))   # per_leg keeps the base
    assert max(np.max(np.asarray(designed.crank)), np.max(np.asarray(designed.coupler))) <= 1.2 + 1e-6


@pytest.mark.slow
def test_an_infeasible_constraint_exits_1_naming_it(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(["design", "--max-link", "0.2", "--starts", "2", "--steps", "3", "--out", "d.toml"], capsys)
    assert code == 1 and one_line(err) and "violated: max link" in err and "nothing written" in err, err
    assert "(infeasible)" in out and not (tmp_path / "d.toml").exists()


def test_the_front_is_written_as_csv(tmp_path, monkeypatch, capsys):
    def pareto(objectives, family, bounds, *, levels, **kw):
        thetas = jnp.asarray(np.linspace(bounds[0], bounds[1], levels))
        values = jnp.asarray(np.c_[np.linspace(3, 1, levels), np.linspace(0.2, 0.6, levels)])
        return jaxik.design.ParetoFront(thetas, values, values[:, 1], jnp.ones(levels, bool),
                                        jnp.ones(levels, bool), {})

    monkeypatch.setattr(jaxik.design, "pareto", pareto)
    monkeypatch.setattr(jaxik, "orientation_volume", lambda r, alpha_range: jnp.sum(r.crank))
    # scale-free, as the GCI is (the command measures each design moved and scaled)
    monkeypatch.setattr(jaxik.design, "conditioning_index", lambda r, *a, **k: jnp.mean(r.coupler / r.crank) / 2)
    monkeypatch.chdir(tmp_path)
    code, out, err = run(["design", "--pareto", "volume", "gci", "--levels", "3"], capsys)
    assert code == 0, err
    rows = list(csv.reader((tmp_path / "front.csv").open()))
    assert rows[0][:5] == ["gci level", "volume", "gci", "feasible", "efficient"] and len(rows) == 4
    assert [float(r[1]) for r in rows[1:]] == [3.0, 2.0, 1.0]
    assert "the robot as given: volume 3  gci 0.5" in out


def test_the_commands_gci_measures_each_design_in_its_own_box():
    """Moving and scaling a robot leaves its GCI unchanged, so the command's GCI (each design
    mapped onto one window) is the robot's own-box GCI at the same n, whatever the family's
    bounds are."""
    import numpy as np

    import jaxik
    from jaxik.cli._design import UNIT_BOX, _normalised

    jaxik.enable_x64()
    a = np.linspace(-np.pi / 4, np.pi / 4, 3)
    robot = jaxik.Manipulator.symmetric(base_side=1.7, crank=0.6, coupler=1.3, platform_radius=0.2)
    mapped = _normalised(robot)
    box = jaxik.default_box(mapped)
    assert max(box[1] - box[0], box[3] - box[2]) == pytest.approx(2.2) and min(box[0], box[2]) >= -1.1 - 1e-12
    own = float(jaxik.design.conditioning_index(robot, a, None, box=jaxik.default_box(robot), n=32))
    cmd = float(jaxik.design.conditioning_index(mapped, a, None, box=UNIT_BOX, n=32))
    assert cmd == pytest.approx(own, rel=0.03)

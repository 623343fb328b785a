import os
import subprocess
import sys

import numpy as np
import pytest

import jaxik


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "jaxik", *args], capture_output=True, text=True, cwd=cwd)


def main_in_process(args, capsys):
    """(exit status, stdout, stderr) of ``jaxik args`` run in this process."""
    from jaxik.cli import main

    try:
        code = main(list(args))
    except SystemExit as exit_:  # argparse's own errors
        code = exit_.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_ik_table_matches_library():
    out = run("ik", "0.5", "0.3", "pi/4")
    assert out.returncode == 0, out.stderr
    rows = [line.split() for line in out.stdout.splitlines() if line and not line.startswith("#")][1:]
    assert len(rows) == 8
    sol = jaxik.ik(jaxik.Manipulator.paper(), 0.5, 0.3, np.pi / 4)
    for m, row in enumerate(rows):
        assert int(row[0]) == m and row[2] == "True"
        np.testing.assert_allclose([float(v) for v in row[3:]], sol.q[m], atol=1e-9)


def test_fk_lists_the_assembly_modes():
    out = run("fk", "-1.1234781432", "0.9109618645", "3.0115624031")  # mode 0 of ik 0.5 0.3 pi/4
    assert out.returncode == 0, out.stderr
    rows = [line.split() for line in out.stdout.splitlines()[2:]]
    assert any(abs(float(r[1]) - 0.5) < 1e-8 and abs(float(r[2]) - 0.3) < 1e-8 and abs(float(r[3]) - np.pi / 4) < 1e-8
               for r in rows), out.stdout


def test_sweep_writes_npz_and_summary(tmp_path):
    out = run("sweep", "--nx", "20", "--ny", "15", "--nalpha", "4", "--out", str(tmp_path / "s.npz"), "--quiet",
              "--crank", "1.2")
    assert out.returncode == 0, out.stderr
    assert "reachable any mode" in out.stdout and "poses" in out.stdout
    ws = jaxik.Workspace.load(tmp_path / "s.npz")
    assert ws.reachable.shape == (20, 15, 4)
    assert ws.robot.to_dict() == jaxik.Manipulator.symmetric(crank=1.2).to_dict()


def test_position_and_robot_file(tmp_path):
    toml = tmp_path / "robot.toml"
    toml.write_text("base = [[0, 0], [1, 0], [0.5, 0.8]]\ncrank = [1, 1, 1]\ncoupler = [1, 1, 1]\n"
                    "platform = [[-0.3, 0], [0.15, -0.26], [0.15, 0.26]]\n")
    out = run("position", "0.5", "0.3", "--robot", str(toml))
    assert out.returncode == 0, out.stderr
    assert "alpha" in out.stdout and "mode" in out.stdout


@pytest.mark.parametrize("args, msg", [
    (["sweep", "--nx", "-3"], "must be positive"),
    (["sweep", "--out", "/proc/no/such/dir/s.npz"], "output folder"),
    (["sweep", "--out", "s.txt"], ".npz"),
    (["sweep", "--modes", "9", "--out", "x.npz"], "modes"),
    (["ik", "1", "2"], "required"),
    (["ik", "1", "2", "three"], "not a number"),
    (["ik", "0", "0", "0", "--crank", "-1"], "positive"),
    (["position", "0.5", "0.3", "--criterion", "fast"], "unknown criterion"),
    (["position", "0.5", "0.3", "--method", "hold"], "q1"),
    (["figures", "--out", "/proc/forbidden"], "output folder"),
    (["frobnicate"], "invalid choice"),
])
def test_bad_input_exits_2_with_one_line(args, msg, tmp_path, monkeypatch, capsys):
    # In process (a subprocess costs 2 s of imports each); test_entry_point_exit_status runs
    # the entry point itself.
    monkeypatch.chdir(tmp_path)
    code, out, err = main_in_process(args, capsys)
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and msg in lines[0] and "Traceback" not in err, err
    assert os.listdir(tmp_path) == [], "nothing written"


def test_entry_point_exit_status(tmp_path):
    out = run("ik", "1", "2", "three", cwd=tmp_path)
    assert out.returncode == 2 and out.stderr.strip().count("\n") == 0 and "not a number" in out.stderr, out.stderr


@pytest.mark.parametrize("content, msg", [
    ("base = [[0, 0], [1, 0]\n", "malformed TOML"),
    ("[symmetric]\ncrank = 1\nlength = 3\n", "unknown"),
    ("crank = [1, 1, 1]\n", "expected keys"),
    ("[symmetric]\ncoupler = -1.0\n", "positive"),
])
def test_bad_robot_files(tmp_path, content, msg, capsys):
    f = tmp_path / "r.toml"
    f.write_text(content)
    code, _, err = main_in_process(["ik", "0", "0", "0", "--robot", str(f)], capsys)
    assert code == 2 and msg in err and "Traceback" not in err, err


def test_help_for_every_subcommand(capsys):
    from jaxik.cli import main  # in process: the other tests run the entry point itself

    for sub in ("ik", "fk", "position", "sweep", "figures"):
        with pytest.raises(SystemExit) as exit_:
            main([sub, "--help"])
        assert exit_.value.code == 0 and f"usage: jaxik {sub}" in capsys.readouterr().out

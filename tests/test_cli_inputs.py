"""The command line's inputs and outputs at their edges: one CSV rule for every reader, bounded
lines and .npz headers, degrees, the design command's options and robot fields, the connect
timeout of distributed sweeps, folders left by failed writes, table alignment, and the row
filters of ik. In process where possible; real processes only for the connect wait."""

import io
import os
import signal
import socket
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from test_cli import calibration_data, main_in_process

import jaxik

REPO = Path(__file__).resolve().parents[1]


def one_line_error(code, err, status=2):
    lines = err.strip().splitlines()
    return code == status and len(lines) == 1 and lines[0].startswith("jaxik: error: ") and "Traceback" not in err


def npy_bytes(array, claimed_shape=None):
    """An .npy member whose header may claim another shape than the data it holds."""
    buf = io.BytesIO()
    header = np.lib.format.header_data_from_array_1_0(array)
    if claimed_shape is not None:
        header["shape"] = claimed_shape
    np.lib.format.write_array_header_1_0(buf, header)
    buf.write(array.tobytes())
    return buf.getvalue()


# One CSV rule ------------------------------------------------------------------------------


def test_rows_after_the_header_are_data_in_every_reader(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    # A tag column whose cell starts with '#': a data row, not a comment.
    (tmp_path / "tag.csv").write_text("# a comment before the header\n\ntag,x,y,alpha\n#A1,0.5,0.3,0.1\n"
                                      "B2,0.6,0.4,0.1\n\n\n")
    code, out, err = main_in_process(["ik", "--input", "tag.csv", "--format", "csv"], capsys)
    assert code == 0, err
    rows = out.splitlines()[1:]
    assert len(rows) == 16 and rows[0].startswith("0,0.5,0.3,0.1,0,") and rows[8].startswith("1,0.6,0.4,0.1,0,")
    # A '#' in a number column is a bad number, not a skipped row.
    (tmp_path / "hash.csv").write_text("x,y,alpha\n0.5,0.3,0.1\n#0.5,0.3,0.1\n")
    code, _, err = main_in_process(["ik", "--input", "hash.csv"], capsys)
    assert one_line_error(code, err) and "line 3, column x: bad number '#0.5'" in err, err
    # A row of empty cells and an empty line between rows are refused, with their line, by
    # every command that reads a CSV.
    _, _, q, P = calibration_data(np.random.default_rng(5), n=12)
    rows = {"ik": ("x,y,alpha", "0.5,0.3,0.1"), "fk": ("q1,q2,q3", "0.1,0.2,0.3"), "position": ("x,y", "0.5,0.3"),
            "calibrate": ("q1,q2,q3,x,y,alpha", None), "animate": ("x,y,alpha", "0.5,0.3,0.1")}
    for command, (header, row) in rows.items():
        good = ([",".join(repr(float(v)) for v in (*a, *b)) for a, b in zip(q, P, strict=True)] if row is None
                else [row, row])
        n = len(header.split(","))
        for name, lines, msg in (("cells", [header, good[0], "," * (n - 1), *good[1:]], "line 3: a row of empty cells"),
                                 ("gap", [header, good[0], "", *good[1:]], "line 3: an empty line between rows")):
            path = tmp_path / f"{command}_{name}.csv"
            path.write_text("\n".join(lines) + "\n")
            args = ([command, "--input", path.name] if command in ("ik", "fk", "position") else
                    [command, path.name, "--out", "r.toml" if command == "calibrate" else "r.gif"])
            code, _, err = main_in_process(args, capsys)
            assert one_line_error(code, err) and msg in err, (command, name, err)
    assert not (tmp_path / "r.toml").exists() and not (tmp_path / "r.gif").exists()


def test_long_lines_and_cells_are_refused_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    cell = "1" * 200_000                           # over csv's field limit (131072)
    files = {"ik": "x,y,alpha\n0.5,0.3,0.1\n0.5,0.3," + cell + "\n", "fk": "q1,q2,q3\n" + cell + ",0,0\n",
             "position": "x,y,note\n0.5,0.3,\"" + cell + "\"\n",
             "calibrate": "q1,q2,q3,x,y,alpha\n" + cell + ",0,0,0,0,0\n", "animate": "x,y,alpha\n0,0," + cell + "\n"}
    for command, text in files.items():
        (tmp_path / f"{command}.csv").write_text(text)
        args = ([command, "--input", f"{command}.csv"] if command in ("ik", "fk", "position") else
                [command, f"{command}.csv", "--out", "r.toml" if command == "calibrate" else "r.gif"])
        code, _, err = main_in_process(args, capsys)
        assert one_line_error(code, err) and "longer than 131072 characters" in err, (command, err)
    # A line without end (a device, a binary file) stops at the line-length limit.
    from jaxik.cli._readers import MAX_LINE_CHARS

    start = time.perf_counter()
    code, _, err = main_in_process(["ik", "--input", "/dev/zero"], capsys)
    assert one_line_error(code, err) and f"line 1: longer than {MAX_LINE_CHARS} characters" in err, err
    assert time.perf_counter() - start < 10


def test_npz_headers_are_checked_before_reading_and_members_streamed(tmp_path, monkeypatch, capsys):
    from jaxik.cli._readers import input_chunks

    monkeypatch.chdir(tmp_path)
    with zipfile.ZipFile(tmp_path / "claims.npz", "w") as z:   # 96 bytes that claim 8 TB
        for name in ("x", "y", "alpha"):
            z.writestr(f"{name}.npy", npy_bytes(np.zeros(4), (10 ** 12,)))
    with zipfile.ZipFile(tmp_path / "claims_cal.npz", "w") as z:
        z.writestr("q.npy", npy_bytes(np.zeros((4, 3)), (10 ** 11, 3)))
        z.writestr("pose.npy", npy_bytes(np.zeros((4, 3)), (10 ** 11, 3)))
    for args in (["ik", "--input", "claims.npz"], ["calibrate", "claims_cal.npz", "--out", "r.toml"]):
        start = time.perf_counter()
        code, _, err = main_in_process(args, capsys)
        assert one_line_error(code, err) and "header claims shape" in err, (args, err)
        assert time.perf_counter() - start < 5
    # More measurements than calibrate holds: refused from the header alone.
    from jaxik.cli._calibrate import CALIBRATION_MAX_MEASUREMENTS

    big = CALIBRATION_MAX_MEASUREMENTS + 1
    with zipfile.ZipFile(tmp_path / "many.npz", "w") as z:
        z.writestr("q.npy", npy_bytes(np.zeros((big, 3))))
        z.writestr("pose.npy", npy_bytes(np.zeros((big, 3))))
    code, _, err = main_in_process(["calibrate", "many.npz", "--out", "r.toml"], capsys)
    assert one_line_error(code, err) and f"at most {CALIBRATION_MAX_MEASUREMENTS}" in err, err
    assert not (tmp_path / "r.toml").exists()
    # A compressed .npz is read in chunks of the batch size, never whole.
    n = 2500
    x, y, a = np.linspace(0, 1, n), np.linspace(1, 2, n), np.linspace(-1, 1, n).astype(np.float32)
    np.savez_compressed(tmp_path / "z.npz", x=x, y=y, alpha=a)
    chunks = input_chunks(str(tmp_path / "z.npz"), ("x", "y", "alpha"), chunk=1000)
    assert next(chunks) is None
    got = list(chunks)
    assert [len(c) for c in got] == [1000, 1000, 500]
    np.testing.assert_array_equal(np.concatenate(got), np.stack([x, y, a.astype(float)], -1))
    # A non-finite value late in the file stops with its index; Fortran-ordered q reads right.
    np.savez(tmp_path / "late.npz", x=np.r_[np.zeros(5), np.nan], y=np.zeros(6), alpha=np.zeros(6))
    code, _, err = main_in_process(["ik", "--input", "late.npz", "--out", "r.csv"], capsys)
    assert one_line_error(code, err) and "non-finite value at index 5" in err and not (tmp_path / "r.csv").exists()
    from jaxik.cli import read_measurements

    q = np.asfortranarray(np.arange(12.0).reshape(4, 3))
    np.savez(tmp_path / "f.npz", q=q, pose=q)
    np.testing.assert_array_equal(read_measurements(tmp_path / "f.npz")[0], q)


# Degrees -----------------------------------------------------------------------------------


def test_degrees_are_a_suffix_of_angles_and_long_ranges_are_refused(tmp_path, capsys):
    import math

    from jaxik.cli import build_parser, parse_number

    for text, want in [("30deg", math.radians(30)), ("-30deg", math.radians(-30)), ("30 deg", math.radians(30)),
                       ("90/4deg", math.radians(22.5)), ("-1.5e2DEG", math.radians(-150)), ("45\u00b0", math.pi / 4)]:
        assert parse_number(text, degrees=True) == want, text
    for text in ("pi/6deg", "deg", "30degs", "30deg deg", "3deg0"):
        with pytest.raises(ValueError):
            parse_number(text, degrees=True)
    with pytest.raises(ValueError, match="for angles"):
        parse_number("30deg")
    # Negative values with a suffix, and expressions, are option values.
    p = build_parser()
    args = p.parse_args(["sweep", "--alpha", "-30deg", "30deg"])
    assert args.alpha == [math.radians(-30), math.radians(30)]
    assert p.parse_args(["sweep", "--alpha", "-pi/6", "pi/6"]).alpha == [-math.pi / 6, math.pi / 6]
    assert p.parse_args(["design", "--alpha", "-45deg", "45deg"]).alpha == [-math.pi / 4, math.pi / 4]
    assert p.parse_args(["position", "0.5", "0.3", "--method", "hold", "--q1", "-50deg"]).q1 == math.radians(-50)
    assert p.parse_args(["fk", "10deg", "-20deg", "0"]).q2 == math.radians(-20)
    code, deg, err = main_in_process(["ik", "0.5", "0.3", "-30deg"], capsys)
    assert code == 0, err
    code, rad, err = main_in_process(["ik", "0.5", "0.3", "-pi/6"], capsys)
    assert code == 0 and deg == rad
    # Lengths take no degrees; ranges over a turn are refused before any work, with the hint.
    code, _, err = main_in_process(["ik", "0.5", "0.3", "0", "--crank", "1deg"], capsys)
    assert one_line_error(code, err) and "deg is for angles" in err
    for args in (["sweep", "--alpha", "-30", "30", "--out", str(tmp_path / "s.npz")],
                 ["design", "--alpha", "-4", "4", "--out", str(tmp_path / "d.toml")],
                 ["design", "--alpha", "0deg", "370deg", "--out", str(tmp_path / "d.toml")]):
        start = time.perf_counter()
        code, _, err = main_in_process(args, capsys)
        assert one_line_error(code, err) and "degrees? write 30deg" in err, (args, err)
        assert time.perf_counter() - start < 5
    assert list(tmp_path.iterdir()) == []


def test_calibrating_with_degrees_is_a_refused_result_with_the_hint(tmp_path, capsys):
    _, _, q, P = calibration_data(np.random.default_rng(0))
    np.savez(tmp_path / "deg.npz", q=np.degrees(q), pose=P)    # joint readings in degrees
    for extra in ([], ["--force"]):
        code, _, err = main_in_process(["calibrate", str(tmp_path / "deg.npz"), "--out", str(tmp_path / "r.toml"),
                                        *extra], capsys)
        assert one_line_error(code, err, status=1) and "degrees?" in err, (extra, err)
    assert not (tmp_path / "r.toml").exists()


# design --------------------------------------------------------------------------------------


def test_design_checks_its_options_and_robot_before_any_work(tmp_path, monkeypatch, capsys):
    from jaxik.cli._design import MAX_DESIGN_STARTS

    monkeypatch.chdir(tmp_path)
    files = {"width.toml": "[symmetric]\nlink_width = 0.05\n",
             "asym.toml": "base = [[0, 0], [1.1, 0.05], [0.45, 0.9]]\ncrank = [1, 0.9, 1.05]\n"
                          "coupler = [0.95, 1, 1.1]\nplatform = [[-0.3, 0], [0.17, -0.25], [0.12, 0.28]]\n"}
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    before = sorted(os.listdir(tmp_path))
    for args, msg in [(["--budget", "1e300"], "--budget"), (["--budget", "1e-300"], "--budget"),
                      (["--starts", str(MAX_DESIGN_STARTS + 1)], "--starts must be at most"),
                      (["--steps", "1000000"], "--steps must be at most"),
                      (["--robot", "width.toml"], "link_width, which the volume objective does not model"),
                      (["--robot", "asym.toml"], "does not substitute"),
                      (["--platform-radius-range", "1e-9", "1"], "differ by more than")]:
        start = time.perf_counter()
        code, out, err = main_in_process(["design", *args, "--out", "new/d.toml"], capsys)
        assert one_line_error(code, err) and msg in err and out == "", (args, err)
        assert time.perf_counter() - start < 5, ("worked before refusing", args)
    assert sorted(os.listdir(tmp_path)) == before


def test_design_keeps_the_fields_it_models_and_reports_library_refusals(tmp_path, monkeypatch, capsys):
    """The joint limits, joint offsets and actuator limits reach the designed robot (and the
    objective); a ValueError of the optimiser is one line. The optimiser and the volume are
    replaced by cheap stand-ins: this checks the command, not the optimisation."""
    import jax.numpy as jnp

    seen = []

    def volume(robot, alpha_range):
        seen.append(robot)
        return jnp.sum(robot.crank)

    def optimize(objective, family, bounds, **kw):
        theta = jnp.asarray((bounds[0] + bounds[1]) / 2)
        value = objective(family(theta))
        return jaxik.design.DesignResult(theta, value, family(theta), theta[None], value[None], value[None], 1)

    monkeypatch.setattr(jaxik, "orientation_volume", volume)
    monkeypatch.setattr(jaxik.design, "optimize", optimize)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "r.toml").write_text('length_unit = "m"\n[symmetric]\ncrank = 0.9\ncoupler = 1.1\n'
                                     "joint_limits = [[-3.0, 0.5], [-1.0, 2.0], [0.0, 3.0]]\n"
                                     "joint_offsets = [0.1, -0.1, 0.05]\ntorque_limits = 2.0\nspeed_limits = 3.0\n"
                                     "elbow_limits = [[0.2, 2.9], [-2.9, 2.9], [-2.9, 2.9]]\n"
                                     "platform_joint_limits = [[-2.6, 2.6], [-2.6, 2.6], [-2.6, 2.6]]\n")
    code, out, err = main_in_process(["design", "--robot", "r.toml", "--out", "d.toml"], capsys)
    assert code == 0, err
    kept = ("joint_limits", "joint_offsets", "elbow_limits", "platform_joint_limits", "torque_limits", "speed_limits")
    assert "kept from the robot: " + ", ".join(kept) in out
    given, got = jaxik.Manipulator.from_toml(tmp_path / "r.toml"), jaxik.Manipulator.from_toml(tmp_path / "d.toml")
    for field in kept:
        np.testing.assert_array_equal(np.asarray(getattr(got, field)), np.asarray(getattr(given, field)))
        assert all(getattr(r, field) is not None for r in seen), field
    assert np.allclose(np.asarray(got.crank) + np.asarray(got.coupler), 2.0)
    assert got.length_unit == "m"

    def refuses(*a, **k):
        raise ValueError("optimize: bounds need finite lo < hi")

    monkeypatch.setattr(jaxik.design, "optimize", refuses)
    code, out, err = main_in_process(["design", "--out", "e.toml"], capsys)
    assert one_line_error(code, err) and "bounds need finite" in err and not (tmp_path / "e.toml").exists()


# sweep over several processes -----------------------------------------------------------------


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_a_sweep_without_its_peers_times_out_in_one_line_and_honours_ctrl_c(tmp_path, capsys):
    for extra, msg in ((["--connect-timeout", "5"], "applies to --distributed"),
                       (["--connect-timeout", "0", "--distributed"], "must be positive"),
                       (["--connect-timeout", "1e9", "--distributed"], "--connect-timeout must be in")):
        code, _, err = main_in_process(["sweep", "--out", str(tmp_path / "s.npz"), *extra], capsys)
        assert one_line_error(code, err) and msg in err, (extra, err)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    ports = free_port(), free_port()
    cmd = lambda port, *extra: [sys.executable, "-m", "jaxik", "sweep", "--coordinator", f"127.0.0.1:{port}",
                                "--num-processes", "2", "--process-id", "0", "--quiet", "--nx", "3", "--ny", "3",
                                "--nalpha", "2", "--out", str(tmp_path / "s.npz"), *extra]
    timed = subprocess.Popen(cmd(ports[0], "--connect-timeout", "2"), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env=env)
    waiting = subprocess.Popen(cmd(ports[1], "--connect-timeout", "120"), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.monotonic() + 60
        while True:  # the coordinator listens: the process waits for its peer
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", ports[1])) == 0:
                    break
            assert time.monotonic() < deadline and waiting.poll() is None, "never started waiting"
            time.sleep(0.2)
        time.sleep(0.5)
        sent = time.monotonic()
        waiting.send_signal(signal.SIGINT)
        _, err = waiting.communicate(timeout=30)
        assert waiting.returncode == 130 and err == "jaxik: interrupted\n" and time.monotonic() - sent < 10, err
        _, err = timed.communicate(timeout=90)
        assert timed.returncode == 1 and "did not connect within --connect-timeout 2 s" in err, err
        assert len(err.strip().splitlines()) == 1 and "Check failure" not in err
    finally:
        for p in (timed, waiting):
            if p.poll() is None:
                p.kill()
                p.wait()
    assert list(tmp_path.iterdir()) == []


# outputs ---------------------------------------------------------------------------------------


def test_failed_runs_leave_no_folders_and_link_loops_are_refused_first(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "late.csv").write_text("x,y,alpha\n0.5,0.3,0.1\n0.5,0.3,oops\n")
    (tmp_path / "keep").mkdir()
    before = sorted(str(p) for p in tmp_path.rglob("*"))
    for out in ("new/sub/r.csv", "keep/new/r.json", "new/r.npz"):
        code, _, err = main_in_process(["ik", "--input", "late.csv", "--out", out], capsys)
        assert one_line_error(code, err) and "line 3" in err, err
    # A figures run that fails (here a full disk) removes the folder it created.
    import jaxik.plot

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(jaxik.plot, "write_all", full)
    code, _, err = main_in_process(["figures", "--out", "new/figs", "--quiet"], capsys)
    assert one_line_error(code, err, status=1) and "No space left" in err, err
    assert sorted(str(p) for p in tmp_path.rglob("*")) == before
    # A loop of links as --out: refused before any work, by every command.
    os.symlink("l2.npz", "l1.npz")
    os.symlink("l1.npz", "l2.npz")
    os.symlink("l2.csv", "l1.csv")
    os.symlink("l1.csv", "l2.csv")
    for args in (["sweep", "--nx", "3", "--ny", "3", "--nalpha", "2", "--quiet", "--out", "l1.npz"],
                 ["ik", "0.5", "0.3", "0.1", "--out", "l1.csv"]):
        start = time.perf_counter()
        code, out, err = main_in_process(args, capsys)
        assert one_line_error(code, err) and "symbolic link" in err and out == "", (args, err)
        assert time.perf_counter() - start < 5


@pytest.mark.slow
def test_position_table_columns_align_on_invalid_rows(tmp_path, capsys):
    (tmp_path / "p.csv").write_text("x,y\n0.5,0.3\n5,5\n")
    code, out, err = main_in_process(["position", "--input", str(tmp_path / "p.csv")], capsys)
    assert code == 0, err
    header, valid, invalid = out.splitlines()
    rule, reason = header.index("rule"), header.index("reason")
    # Each cell within its column: the rule's name ends before the reason column starts.
    assert valid[rule:] == "optimal" and rule + len("optimal") < reason
    assert invalid[rule:reason].strip() == "" and invalid[reason:].startswith("no orientation reaches")


# ik: one mode, valid rows only -------------------------------------------------------------------


@pytest.mark.slow
def test_ik_mode_and_valid_only(tmp_path, capsys):
    robot = jaxik.Manipulator.paper().replace(joint_limits=[[-3, 0]] * 3)
    robot.to_toml(tmp_path / "r.toml")
    sol = jaxik.ik(robot, 0.6, 0.4, 0.1)
    valid = np.flatnonzero(np.asarray(sol.valid)).tolist()
    assert 0 < len(valid) < 8
    base = ["ik", "0.6", "0.4", "0.1", "--robot", str(tmp_path / "r.toml")]
    code, out, err = main_in_process(base + ["--valid-only"], capsys)
    assert code == 0, err
    assert [int(ln.split()[0]) for ln in out.splitlines()[2:-1]] == valid
    code, out, err = main_in_process(base + ["--mode", str(valid[0])], capsys)
    rows = out.splitlines()[2:-1]
    assert len(rows) == 1 and rows[0].split()[0] == str(valid[0])
    np.testing.assert_allclose([float(v) for v in rows[0].split()[3:6]], np.asarray(sol.q[valid[0]]), atol=1e-9)
    (tmp_path / "p.csv").write_text("x,y,alpha\n0.6,0.4,0.1\n2.5,0,0\n0.6,0.4,0.1\n")
    code, out, err = main_in_process(["ik", "--input", str(tmp_path / "p.csv"), "--robot", str(tmp_path / "r.toml"),
                                      "--valid-only", "--format", "csv"], capsys)
    assert code == 0, err
    got = [ln.split(",") for ln in out.splitlines()[1:]]
    assert [(int(r[0]), int(r[4])) for r in got] == [(0, m) for m in valid] + [(2, m) for m in valid]
    assert all(r[6] == "True" for r in got)
    code, out, err = main_in_process(["ik", "--input", str(tmp_path / "p.csv"), "--mode", "7", "--format", "csv"],
                                     capsys)
    assert code == 0 and [ln.split(",")[4] for ln in out.splitlines()[1:]] == ["7", "7", "7"]
    code, _, err = main_in_process(["ik", "0.5", "0.3", "0", "--mode", "8"], capsys)
    assert code == 2 and "invalid choice" in err


def test_area_prints_the_exact_area_and_perimeter(tmp_path, capsys):
    import math

    code, out, err = main_in_process(["area", "--alpha", "0", "30deg", "-pi/4"], capsys)
    assert code == 0, err
    rows = [[float(v) for v in ln.split()] for ln in out.splitlines()[2:]]
    alpha = np.array([0.0, math.radians(30), -math.pi / 4])
    robot = jaxik.Manipulator.paper()
    np.testing.assert_allclose([r[0] for r in rows], alpha, atol=1e-10)
    np.testing.assert_allclose([r[1] for r in rows], np.asarray(jaxik.constant_orientation_area(robot, alpha)),
                               atol=1e-9)
    np.testing.assert_allclose([r[2] for r in rows], np.asarray(jaxik.workspace_perimeter(robot, alpha)), atol=1e-9)
    (tmp_path / "w.toml").write_text("[symmetric]\nlink_width = 0.05\n")
    code, _, err = main_in_process(["area", "--alpha", "0", "--robot", str(tmp_path / "w.toml")], capsys)
    assert one_line_error(code, err) and "link_width" in err


def test_an_angle_beyond_a_turn_without_deg_gets_a_hint(capsys):
    from jaxik.cli._numbers import angle, single_angle

    assert single_angle("30") == 30.0
    assert "degrees? write 30deg" in capsys.readouterr().err
    assert angle("30") == 30.0 and not capsys.readouterr().err  # a range's end: the range is checked
    assert abs(single_angle("30deg") - 30 * 3.141592653589793 / 180) < 1e-15 and single_angle("-7") == -7.0
    assert capsys.readouterr().err.count("warning") == 1  # -7 rad is beyond a turn too; 30deg is not

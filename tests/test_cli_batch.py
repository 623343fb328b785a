"""The command line as people use it: batch input (CSV, .npz, standard input), CSV / JSON output,
failure reasons, float32 precision, closed pipes, interrupts, and a calibrated robot file used
by --robot. In process where the command's own behaviour is checked; through the real console
script (subprocesses) for --float32, closed pipes and interrupts."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import cli_here
from test_cli import calibration_data, main_in_process

import jaxik

# Subprocesses, whole figure sets or command runs: outside the developer loop.
pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(REPO))

#: A non-symmetric robot; joint limits [-3, 0] on every joint.
ASYM = ("base = [[0, 0], [1.1, 0.05], [0.45, 0.9]]\ncrank = [1, 0.9, 1.05]\ncoupler = [0.95, 1, 1.1]\n"
        "platform = [[-0.3, 0], [0.17, -0.25], [0.12, 0.28]]\n")
LIMITS = "joint_limits = [[-3, 0], [-3, 0], [-3, 0]]\n"
OFFSETS = [0.1, -0.2, 0.3]


def asym(limits=False, offsets=False):
    robot = jaxik.Manipulator(base=[[0, 0], [1.1, 0.05], [0.45, 0.9]], crank=[1, 0.9, 1.05], coupler=[0.95, 1, 1.1],
                              platform=[[-0.3, 0], [0.17, -0.25], [0.12, 0.28]])
    return robot.replace(joint_limits=[[-3, 0]] * 3 if limits else None, joint_offsets=OFFSETS if offsets else None)


def cli(*args, stdin=None, cwd=None):
    """``jaxik args`` through the console script, in a new process (for --float32, which the
    process's JAX setup decides, and for signals and pipes)."""
    return subprocess.run([sys.executable, "-m", "jaxik", *args], input=stdin, capture_output=True, text=True,
                          cwd=cwd, env=ENV, timeout=300)



def strict_json(text):
    """json.loads refusing NaN / Infinity (Python's json takes them; JSON has none)."""
    def refuse(token):
        raise ValueError(f"not JSON: {token}")
    return json.loads(text, parse_constant=refuse)


def expected_reasons(q_free):
    """Reason text per mode from the readings without limits (8, 3): a leg fails where its
    reading is outside [-3, 0] (independent of the code under test's bit logic)."""
    out = []
    for q in q_free:
        legs = [f"leg {i + 1}: joint limit" for i, v in enumerate(q) if not -3 <= v <= 0]
        out.append("; ".join(legs))
    return out


def test_single_pose_ik_and_fk_say_why_a_mode_is_invalid(tmp_path):
    (tmp_path / "asym.toml").write_text(ASYM + LIMITS)
    out = cli_here("ik", "0.6", "0.4", "0.1", "--robot", "asym.toml", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    rows = [ln for ln in out.stdout.splitlines() if ln and not ln.startswith("#")][1:]
    free = np.asarray(jaxik.ik(asym(), 0.6, 0.4, 0.1).q)
    want = expected_reasons(free)
    assert any(want) and not all(want)
    for m, line in enumerate(rows):
        cells = line.split(None, 6)
        assert cells[2] == str(not want[m]), line
        assert (cells[6] if len(cells) > 6 else "") == want[m], line
        if not want[m]:
            np.testing.assert_allclose([float(v) for v in cells[3:6]], free[m], atol=1e-9)
    # fk at a reading outside leg 3's limit: the assembly modes are listed, invalid, with the reason.
    q = free[int(np.flatnonzero([not w for w in want])[0])].copy()
    q[2] = -3.117
    out = cli_here("fk", *(repr(float(v)) for v in q), "--robot", "asym.toml", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    # (the robot of the file, so that the compiled kernel comes from the shared XLA cache)
    n = int(np.sum(np.all(np.isfinite(np.asarray(jaxik.fk(asym(limits=True), q).pose)), -1)))
    assert f"{n} assembly modes, 0 valid" in lines[0] and len(lines) == 2 + n, out.stdout
    assert all(ln.split(None, 5)[4] == "False" and ln.endswith("leg 3: joint limit") for ln in lines[2:]), out.stdout


def test_batch_ik_from_csv_to_json(tmp_path):
    (tmp_path / "asym.toml").write_text(ASYM + LIMITS)
    poses = np.array([[0.6, 0.4, 0.1], [0.5, 0.3, -0.2], [9.0, 9.0, 0.0], [0.55, 0.35, 0.3]])
    # columns in another order, an extra column, a comment and a blank line
    text = "# bench poses\nalpha,note,x,y\n" + "\n".join(f"{a!r},p{i},{x!r},{y!r}" for i, (x, y, a) in
                                                         enumerate(poses.tolist())) + "\n\n"
    (tmp_path / "poses.csv").write_text(text)
    out = cli_here("ik", "--input", "poses.csv", "--robot", "asym.toml", "--out", "res/ik.json", cwd=tmp_path)
    assert out.returncode == 0 and out.stdout == "" and "wrote res/ik.json" in out.stderr, out.stderr
    doc = strict_json((tmp_path / "res" / "ik.json").read_text())
    assert doc["command"] == "ik" and doc["columns"][:4] == ["row", "x", "y", "alpha"]
    rows = doc["rows"]
    assert len(rows) == 8 * len(poses) and all(list(r) == doc["columns"] for r in rows)
    free = jaxik.ik(asym(), *poses.T)
    for r in rows:
        i, m = r["row"], r["mode"]
        assert [r["x"], r["y"], r["alpha"]] == poses[i].tolist()
        assert r["signs"] == "".join("+" if s > 0 else "-" for s in jaxik.MODES[m])
        q = np.asarray(free.q)[i, m]
        if not np.asarray(free.valid)[i, m]:
            # out of reach: no angle, so no joint-limit bit
            assert not r["valid"] and r["q1"] is None and i == 2
            assert r["reason"] == "leg 1: reach; leg 2: reach; leg 3: reach", r["reason"]
        else:
            want = expected_reasons([q])[0]
            assert r["valid"] == (not want) and r["reason"] == want
            if r["valid"]:
                assert max(abs(r[f"q{k + 1}"] - q[k]) for k in range(3)) < 1e-12
            else:
                assert r["q1"] is None
    assert any(r["valid"] for r in rows) and any(r["reason"] for r in rows)


def test_batch_fk_from_stdin_float32_csv(tmp_path):
    (tmp_path / "r.toml").write_text(ASYM + LIMITS + f"joint_offsets = {OFFSETS}\n")
    robot = asym(limits=True, offsets=True)
    sol = jaxik.ik(robot, 0.6, 0.4, 0.1)
    m = int(np.flatnonzero(np.asarray(sol.valid))[0])
    q = np.asarray(sol.q)[m]
    outside = q.copy()
    outside[2] = -3.117                                      # leg 3's reading beyond its limit
    qs = [q, outside, [0.0, 0.0, 0.0]]                       # the last has no assembly mode (far apart)
    far = "q1,q2,q3\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in qs) + "\n"
    out = cli("fk", "--input", "-", "--robot", "r.toml", "--format", "csv", "--float32", stdin=far, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == "row,q1,q2,q3,k,valid,uncertain,x,y,alpha,reason"
    rows = [ln.split(",", 10) for ln in lines[1:]]
    # float32 results to float32 precision: at most 9 significant digits per number
    for r in rows:
        for cell in r[1:4] + r[7:10]:
            digits = re.sub(r"[eE].*$", "", cell).replace("-", "").replace(".", "").lstrip("0")
            assert cell == "nan" or len(digits) <= 9, cell
    by = {i: [r for r in rows if int(r[0]) == i] for i in range(3)}
    # row 0: the pose (0.6, 0.4, 0.1) is one of the valid assembly modes
    pose = np.array([[float(v) for v in r[7:10]] for r in by[0] if r[5] == "True"])
    assert np.min(np.max(np.abs(pose - [0.6, 0.4, 0.1]), -1)) < 1e-5
    # row 1: every assembly mode exists (finite pose) but violates leg 3's limit
    assert by[1] and all(r[5] == "False" and r[10] == "leg 3: joint limit" and r[7] != "nan" for r in by[1])
    assert len(by[2]) == 1 and by[2][0][4] == "-1" and by[2][0][10] == "no assembly mode"
    # the single-pose table too: float32's digits, float32's accuracy
    out = cli("ik", "0.5", "0.3", "0.1", "--float32", cwd=tmp_path)
    cells = [ln.split()[3:6] for ln in out.stdout.splitlines()[2:10]]
    want = np.asarray(jaxik.ik(jaxik.Manipulator.paper(), 0.5, 0.3, 0.1).q)
    for row, w in zip(cells, want, strict=True):
        assert all(len(c.replace("-", "").replace(".", "").lstrip("0")) <= 9 for c in row), row
        np.testing.assert_allclose([float(c) for c in row], w, atol=1e-5)
    # (float64's full precision: test_batch_ik_from_csv_to_json reads q back to 1e-12)


def test_batch_position_from_npz(tmp_path):
    x, y = np.array([0.5, 0.45, 5.0]), np.array([0.3, 0.35, 5.0])
    np.savez(tmp_path / "pts.npz", x=x, y=y, other=np.zeros(2))
    out = cli_here("position", "--input", "pts.npz", "--format", "csv", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    header = lines[0].split(",")
    assert header == ["row", "x", "y", "valid", "alpha", "mode", "q1", "q2", "q3", "cost", "rule", "reason"]
    rows = [dict(zip(header, ln.split(",", len(header) - 1), strict=True)) for ln in lines[1:]]
    pos = jaxik.ik_position(jaxik.Manipulator.paper(), x, y)
    assert len(rows) == 3
    for i, r in enumerate(rows):
        assert r["valid"] == str(bool(pos.valid[i]))
        if bool(pos.valid[i]):
            assert abs(float(r["cost"]) - float(pos.cost[i])) < 1e-9 and r["rule"] == "optimal" and r["reason"] == ""
        else:
            assert r["q1"] == "nan" and "no orientation reaches" in r["reason"]


def _big_csv(path, n):
    rng = np.random.default_rng(1)
    data = np.stack([rng.uniform(0.4, 0.6, n), rng.uniform(0.2, 0.4, n), rng.uniform(-0.5, 0.5, n)], -1)
    with open(path, "w") as fh:
        fh.write("x,y,alpha\n")
        np.savetxt(fh, data, fmt="%.6f", delimiter=",")


def test_batch_into_a_closed_pipe_and_interrupted(tmp_path):
    _big_csv(tmp_path / "big.csv", 100_000)
    # `| head -3`: the reader leaves after three lines; no traceback, status 141
    p = subprocess.Popen([sys.executable, "-m", "jaxik", "ik", "--input", "big.csv", "--format", "csv"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=ENV)
    head = [p.stdout.readline() for _ in range(3)]
    p.stdout.close()
    err = p.stderr.read()
    p.wait(timeout=300)
    assert head[0] == "row,x,y,alpha,mode,signs,valid,q1,q2,q3,reason\n" and head[1].startswith("0,")
    assert p.returncode == 141 and err == "", (p.returncode, err)
    # Ctrl-C while the rows stream into --out: no partial file, no temporary left
    p = subprocess.Popen([sys.executable, "-m", "jaxik", "ik", "--input", "big.csv", "--out", "res.csv"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=ENV)
    deadline = time.time() + 120
    while not any(n.startswith(".res.csv.") for n in os.listdir(tmp_path)) and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130 and "Traceback" not in err, (p.returncode, err)
    assert sorted(os.listdir(tmp_path)) == ["big.csv"]


def test_calibrated_robot_file_is_used_by_ik(tmp_path):
    true, offsets, q, P = calibration_data(np.random.default_rng(7), n=30)
    rows = ["q1,q2,q3,x,y,alpha"] + [",".join(repr(float(v)) for v in (*qq, *p)) for qq, p in zip(q, P, strict=True)]
    (tmp_path / "meas.csv").write_text("\n".join(rows) + "\n")
    out = cli_here("calibrate", "meas.csv", "--out", "cal.toml", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    text = (tmp_path / "cal.toml").read_text()
    field = [ln for ln in text.splitlines() if ln.startswith("joint_offsets = ")]
    assert len(field) == 1
    np.testing.assert_allclose(json.loads(field[0].split("=", 1)[1]), offsets, atol=1e-9)
    (tmp_path / "poses.csv").write_text("x,y,alpha\n" + "\n".join(",".join(repr(float(v)) for v in p) for p in P))
    out = cli_here("ik", "--input", "poses.csv", "--robot", "cal.toml", "--format", "csv", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    got = np.array([[float(v) for v in ln.split(",")[7:10]] for ln in out.stdout.splitlines()[1:]
                    if ln.split(",")[4] == "0"])                 # mode 0, in which the data were measured
    np.testing.assert_allclose(got, q, atol=1e-9)                # the readings, as measured
    # The same file without the field would be off by the offsets: the field is what matters.
    bare = jaxik.ik(jaxik.Manipulator.from_toml(tmp_path / "cal.toml").replace(joint_offsets=None), *P.T, mode=0)
    assert np.max(np.abs(np.asarray(bare.q) - q)) > 1e-3


def test_hostile_batch_inputs_fail_before_writing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    files = {"empty.csv": "", "header.csv": "x,y,alpha\n", "cols.csv": "x,y\n1,2\n",
             "nan.csv": "x,y,alpha\n0.5,0.3,0.1\n0.5,nan,0.1\n", "text.csv": "x,y,alpha\n0.5,0.3,abc\n",
             "short.csv": "x,y,alpha\n0.5,0.3\n", "twice.csv": "x,y,alpha,x\n1,2,3,4\n",
             "long.csv": "x,y,alpha\n1,000.5,0.3,0\n", "huge.csv": "x,y,alpha\n0.5,0.3,1e400\n"}
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "bin.csv").write_bytes(b"x,y,alpha\n\xff\xfe\x00\n")
    np.savez(tmp_path / "a.npz", x=np.zeros(3), y=np.zeros(3))
    np.savez(tmp_path / "ragged.npz", x=np.zeros(3), y=np.zeros(2), alpha=np.zeros(3))
    # a bad cell after a whole first chunk: the first chunk was computed, nothing is written
    rows = "\n".join("0.5,0.3,0.1" for _ in range(9000))
    (tmp_path / "late.csv").write_text("x,y,alpha\n" + rows + "\n0.5,0.3,oops\n")
    before = set(os.listdir(tmp_path))
    for args, msg in [(["ik", "--input", "empty.csv"], "empty"),
                      (["ik", "--input", "long.csv"], "4 cells for a header of 3"),
                      (["ik", "--input", "huge.csv"], "column alpha: '1e400' overflows"),
                      (["ik", "--input", "cols.csv", "--out", "new/dir/r.csv"], "missing alpha"),
                      (["ik", "--input", "cols.csv"], "missing alpha"),
                      (["ik", "--input", "nan.csv"], "line 3, column y: bad number 'nan'"),
                      (["ik", "--input", "text.csv"], "column alpha: bad number"),
                      (["ik", "--input", "short.csv"], "2 cells for a header of 3"),
                      (["ik", "--input", "twice.csv"], "more than once"),
                      (["ik", "--input", "bin.csv"], "UTF-8"),
                      (["ik", "--input", "gone.csv"], "not found"),
                      (["ik", "--input", "a.npz"], "missing alpha"),
                      (["ik", "--input", "ragged.npz"], "differ in length"),
                      (["ik", "0.5", "0.3", "0.1", "--input", "header.csv"], "not both"),
                      (["ik", "0.5", "0.3"], "required"),
                      (["fk", "--input", "empty.csv", "--out", "/proc/no/r.csv"], "output folder"),
                      (["fk", "0", "0", "0", "--out", "r.npy"], "must end in"),
                      (["fk", "0", "0", "0", "--out", "r.json", "--format", "csv"], "does not match"),
                      (["position", "--input", "cols.csv", "--criterion", "limits"], "joint_limits"),
                      (["ik", "--input", "late.csv", "--out", "late_out.csv"], "line 9002")]:
        code, out, err = main_in_process(args, capsys)
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and msg in lines[0] and "Traceback" not in err, (args, err)
    assert set(os.listdir(tmp_path)) == before, "nothing written (no folder either)"
    code, out, err = main_in_process(["ik", "--input", "late.csv", "--out", "late.csv"], capsys)
    assert code == 2 and "is the --input file" in err
    # a header without rows is an empty result, through the console script
    out = cli_here("ik", "--input", "header.csv", "--format", "json", cwd=tmp_path)
    assert out.returncode == 0 and json.loads(out.stdout)["rows"] == [], out.stderr


def test_readme_batch_examples_are_real(tmp_path, monkeypatch, capsys):
    """The command-line page's batch commands run as shown (in process), with the robot file
    that the robot-files page shows."""
    import io
    import shlex

    text = (REPO / "docs" / "command-line.md").read_text()
    section = text.split("## Batch input and output", 1)[1].split("\n## ", 1)[0]
    files = (REPO / "docs" / "robot-files.md").read_text()
    robot = [b for b in files.split("```toml\n")[1:] if "joint_offsets" in b][0].split("```", 1)[0]
    (tmp_path / "robot.toml").write_text(robot)
    monkeypatch.chdir(tmp_path)
    block = section.split("```console\n", 1)[1].split("```", 1)[0].splitlines()
    steps, k = [], 0
    while k < len(block):
        cmd, k = block[k][2:], k + 1
        shown = []
        while k < len(block) and not block[k].startswith("$ "):
            shown, k = shown + [block[k]], k + 1
        steps.append((cmd, shown))
    ran = 0
    for cmd, shown in steps:
        if cmd.startswith("cat poses.csv"):
            (tmp_path / "poses.csv").write_text("\n".join(shown) + "\n")
            continue
        if cmd.startswith("head -c"):
            got = (tmp_path / "res.json").read_text()
            for line in shown:
                assert got.startswith(line.split("...")[0]), (line, got[:300])
                got = got.split("\n", 1)[1]
            continue
        stdin = None
        if cmd.startswith("printf"):
            head, cmd = cmd.split(" | ", 1)
            stdin = shlex.split(head)[1].replace("\\n", "\n")
        monkeypatch.setattr(sys, "stdin", io.StringIO(stdin or ""))
        words = shlex.split(cmd)
        assert words[0] == "jaxik"
        code, out, err = main_in_process(words[1:], capsys)
        assert code == 0, (cmd, err)
        got = (out or err).splitlines()
        want = [s for s in shown if s != "..."]
        assert got[:len(want)] == want, (cmd, got[:len(want)], want)
        ran += 1
    assert ran == 3
    strict_json((tmp_path / "res.json").read_text())


def test_npz_output_holds_every_row(tmp_path, monkeypatch, capsys):
    """--out FILE.npz: one array per column (text as unicode, no pickles), the rows of the CSV."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "p.csv").write_text("x,y,alpha\n0.5,0.3,0.1\n2.5,0.0,0.0\n")
    code, out, err = main_in_process(["ik", "--input", "p.csv", "--out", "r.npz"], capsys)
    assert code == 0, err
    robot = jaxik.Manipulator.paper()
    ref = jaxik.ik(robot, np.array([0.5, 2.5]), np.array([0.3, 0.0]), np.array([0.1, 0.0]), reasons=True)
    with np.load(tmp_path / "r.npz", allow_pickle=False) as z:
        assert list(z.files) == ["row", "x", "y", "alpha", "mode", "signs", "valid", "q1", "q2", "q3", "reason"]
        assert z["row"].tolist() == [0] * 8 + [1] * 8 and z["mode"].tolist() == list(range(8)) * 2
        np.testing.assert_array_equal(z["valid"], np.asarray(ref.valid).reshape(-1))
        q = np.stack([z["q1"], z["q2"], z["q3"]], -1)
        np.testing.assert_allclose(q, np.asarray(ref.q).reshape(-1, 3), rtol=0, atol=1e-12)
        from jaxik._constraints import describe_failures

        assert z["reason"].tolist() == [describe_failures(f) for f in np.asarray(ref.failed).reshape(-1, 3)]
        assert z["reason"][8].startswith("leg 1: reach") and z["reason"][0] == ""
    for args, msg in [(["ik", "0.5", "0.3", "0.1", "--format", "npz"], "needs --out"),
                      (["ik", "0.5", "0.3", "0.1", "--format", "npz", "--out", "r.txt"], "needs --out")]:
        code, out, err = main_in_process(args, capsys)
        assert code == 2 and msg in err, err


def test_input_from_a_pipe_and_a_folder(tmp_path, capsys):
    """--input <(cmd): a named pipe streams like standard input; a folder is refused."""
    import threading

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    writer = threading.Thread(target=lambda: fifo.write_text("X,Y,Alpha\n0.5,0.3,0.1\n"))
    writer.start()
    code, out, err = main_in_process(["ik", "--input", str(fifo), "--format", "csv"], capsys)
    writer.join()
    assert code == 0, err
    assert len(out.splitlines()) == 9 and out.splitlines()[1].startswith("0,0.5,0.3,0.1,0,+++,True,")
    code, out, err = main_in_process(["ik", "--input", str(tmp_path)], capsys)
    assert code == 2 and "is a folder" in err

"""Progress bars (jaxik._progress): drawn on a terminal (a pseudo-terminal here), never on a
pipe or a file, off with --quiet, and a no-op without tqdm."""

import io
import os
import pty
import subprocess
import sys
import time

import pytest

from jaxik import _progress


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_bar_on_a_terminal_only():
    term = _Terminal()
    with _progress.Progress(total=4, desc="work", unit=" steps", stream=term) as bar:
        for _ in range(4):
            bar.update()
    assert "work:" in term.getvalue() and "/4 [" in term.getvalue()
    piped = io.StringIO()
    with _progress.Progress(total=4, desc="work", stream=piped) as bar:
        bar.update(4)
    assert piped.getvalue() == ""
    quiet = _Terminal()
    with _progress.Progress(total=4, desc="work", stream=quiet, enabled=False) as bar:
        bar.update(4)
    assert quiet.getvalue() == ""


def test_bar_moves_during_a_long_step(monkeypatch):
    monkeypatch.setattr(_progress, "REFRESH_SECONDS", 0.05)
    term = _Terminal()
    with _progress.Progress(total=1, desc="long", stream=term):
        time.sleep(0.4)                  # no update: the elapsed time is redrawn meanwhile
    assert term.getvalue().count("long") >= 3


def test_no_tqdm_is_no_bar(monkeypatch):
    monkeypatch.setitem(sys.modules, "tqdm", None)  # import tqdm raises ImportError
    term = _Terminal()
    with _progress.Progress(total=2, desc="work", stream=term) as bar:
        bar.update(2)
        bar.describe("x")
    assert term.getvalue() == "" and list(bar.wrap([1, 2])) == [1, 2]


def _on_pty(args, cwd):
    """(exit status, everything written) of ``python -m jaxik args`` on a pseudo-terminal."""
    import fcntl
    import struct
    import termios

    pid, fd = pty.fork()
    if pid == 0:  # the child: stdin, stdout and stderr are the terminal
        try:
            os.chdir(cwd)
            os.execv(sys.executable, [sys.executable, "-m", "jaxik", *args])
        finally:
            os._exit(127)
    fcntl.ioctl(fd, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a terminal 100 wide
    out = b""
    while True:
        try:
            chunk = os.read(fd, 65536)
        except OSError:              # the child closed the terminal
            break
        if not chunk:
            break
        out += chunk
    _, status = os.waitpid(pid, 0)
    os.close(fd)
    return os.waitstatus_to_exitcode(status), out.decode(errors="replace")


@pytest.mark.slow
def test_batch_command_shows_a_bar_on_a_terminal_and_none_when_piped(tmp_path):
    (tmp_path / "poses.csv").write_text("x,y,alpha\n0.5,0.3,0.7\n0.4,0.2,-0.3\n0.6,0.35,0.1\n")
    args = ["ik", "--input", "poses.csv", "--out", "res.csv"]
    code, text = _on_pty(args, tmp_path)
    assert code == 0, text
    assert "ik: " in text and "3 rows" in text and "\r" in text
    code, text = _on_pty([*args, "--quiet"], tmp_path)
    assert code == 0 and "rows" not in text and "wrote res.csv" in text
    # Rows written to the terminal itself: no bar between them.
    code, text = _on_pty(["ik", "--input", "poses.csv", "--format", "csv"], tmp_path)
    assert code == 0 and text.startswith("row,x,y,alpha") and " rows" not in text and "\r\n" in text
    piped = subprocess.run([sys.executable, "-m", "jaxik", *args], capture_output=True, text=True, cwd=tmp_path)
    assert piped.returncode == 0 and "rows" not in piped.stderr and "\r" not in piped.stderr
    assert piped.stderr.strip() == "ik: 3 inputs; wrote res.csv"
    lines = (tmp_path / "res.csv").read_text().splitlines()
    assert lines[0].startswith("row,x,y,alpha") and len(lines) == 1 + 3 * 8


def _drain(fd, until, seconds=10.0):
    """What the terminal ``fd`` received: read until ``until`` arrives or ``seconds`` pass (a
    pseudo-terminal hands the writes over asynchronously, not all by the first read)."""
    import select

    chunks, end = [], time.monotonic() + seconds
    while until not in "".join(chunks) and (left := end - time.monotonic()) > 0:
        if select.select([fd], [], [], left)[0]:
            chunks.append(os.read(fd, 1 << 16).decode(errors="replace"))
    return "".join(chunks)


def test_batch_bar_in_process_on_a_pseudo_terminal(tmp_path, monkeypatch, capsys):
    import fcntl
    import struct
    import termios

    from jaxik.cli import main

    (tmp_path / "p.csv").write_text("x,y,alpha\n0.5,0.3,0.7\n0.4,0.2,-0.3\n")
    master, slave = pty.openpty()
    fcntl.ioctl(master, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    term = os.fdopen(slave, "w", buffering=1)
    monkeypatch.setattr(sys, "stderr", term)
    try:
        assert main(["ik", "--input", str(tmp_path / "p.csv"), "--format", "csv"]) == 0
        term.flush()
        text = _drain(master, until="2 rows")
    finally:
        term.close()
        os.close(master)
    assert "ik: " in text and "2 rows" in text
    assert capsys.readouterr().out.startswith("row,x,y,alpha")


@pytest.mark.slow
def test_position_path_optimal_progress_counts_the_samples(monkeypatch):
    import numpy as np

    import jaxik

    # The path, mode and criterion of test_free_radius's position_path test: the plain call
    # there compiles the kernel compared with here; the bar's kernel (host callbacks, never
    # kept by the compilation cache) is the one compile of its own.
    robot = jaxik.Manipulator.paper()
    x, y = np.linspace(0.45, 0.55, 4), np.full(4, 0.3)
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    shown = jaxik.position_path(robot, x, y, mode=0, method="optimal", progress=True)
    plain = jaxik.position_path(robot, x, y, mode=0, method="optimal")
    assert "position_path" in term.getvalue() and "4/4 [" in term.getvalue()     # every sample counted
    for a, b in zip(shown, plain, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert bool(np.all(np.asarray(plain.valid)))

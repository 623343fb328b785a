"""Sweeps split over processes: jax.distributed with two real local CPU processes, strips
of x rows merged by ``jaxik merge`` into the one-process sweep's maps, exactly."""

import dataclasses
import os
import socket
import subprocess
import sys

import numpy as np
import pytest

import jaxik
from jaxik import cli

# Subprocesses, whole figure sets or command runs: outside the developer loop.
pytestmark = pytest.mark.slow

# Without the error maps: their kernel takes seconds to compile, and process 1 (device 2048)
# cannot load process 0's from the persistent cache; test_parts_in_one_process_and_merge_errors
# covers the error maps of strips.
GRID = ["--nx", "7", "--ny", "5", "--nalpha", "4", "--quiet", "--no-error-maps"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _same_maps(a, b):
    for name in jaxik.Workspace._ARRAYS:
        u, v = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert u.dtype == v.dtype and np.array_equal(u, v, equal_nan=u.dtype.kind == "f"), name


def test_two_processes_merge_to_the_one_process_sweep(tmp_path):
    port = _free_port()
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    out = tmp_path / "all.npz"
    # The one-process sweep first: its compiled kernel lands in the tests' persistent XLA
    # cache (conftest.py), which the two processes then load instead of compiling it again.
    assert cli.main(["sweep", *GRID, "--out", str(tmp_path / "one.npz")]) == 0
    procs = [subprocess.Popen([sys.executable, "-m", "jaxik", "sweep", *GRID, "--out", str(out),
                               "--coordinator", f"localhost:{port}", "--num-processes", "2", "--process-id", str(k)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) for k in (0, 1)]
    try:
        results = [p.communicate(timeout=240) for p in procs]
    finally:
        for p in procs:
            p.kill()
    for p, (_stdout, stderr) in zip(procs, results, strict=True):
        assert p.returncode == 0, stderr[-3000:]
    parts = [tmp_path / f"all.part{k}of2.npz" for k in (0, 1)]
    assert "jaxik merge" in results[0][0] and all(p.is_file() for p in parts)
    strips = [jaxik.Workspace.load(p) for p in parts]
    assert [s.part for s in strips] == [(0, 2, 0, 7), (1, 2, 3, 7)] and [len(s.x) for s in strips] == [3, 4]
    assert cli.main(["merge", str(parts[1]), str(parts[0]), "--out", str(out)]) == 0  # any order
    merged, one = jaxik.Workspace.load(out), jaxik.Workspace.load(tmp_path / "one.npz")
    assert merged.part is None and merged.robot.to_dict() == one.robot.to_dict() and merged.length == one.length
    _same_maps(merged, one)


def test_parts_in_one_process_and_merge_errors(tmp_path, capsys):
    """sweep(part=...) strips (the compiled shape of test_maps_match_pointwise_ik) merge to
    the whole sweep; a missing, repeated or foreign part is a clear error."""
    robot = jaxik.Manipulator.symmetric(crank=0.9, coupler=1.1)
    kw = dict(x=(-1, 2, 13), y=(-1, 2, 11), alpha=(-3, 3, 7), chunk_poses=300)
    whole = jaxik.sweep(robot, **kw)
    strips = [jaxik.sweep(robot, part=(k, 3), **kw) for k in (2, 0, 1)]
    assert [s.part for s in strips] == [(2, 3, 8, 13), (0, 3, 0, 13), (1, 3, 4, 13)]
    _same_maps(jaxik.Workspace.merge(strips), whole)
    with pytest.raises(ValueError, match=r"missing \[1\]"):
        jaxik.Workspace.merge(strips[:2])
    with pytest.raises(ValueError, match=r"repeated \[2\]"):
        jaxik.Workspace.merge([strips[0], *strips])
    with pytest.raises(ValueError, match="not a part"):
        jaxik.Workspace.merge([whole])
    no_maps = dataclasses.replace(strips[0], **{k: np.full_like(getattr(strips[0], k), np.nan)
                                                for k in ("best_error", "best_alpha", "best_cond")})
    assert strips[0].has_error_maps and not no_maps.has_error_maps
    with pytest.raises(ValueError, match="without the error maps"):
        jaxik.Workspace.merge([strips[1], strips[2], no_maps])
    shifted = dataclasses.replace(strips[2], x=strips[2].x + 0.5)     # another sweep's x window
    wider = dataclasses.replace(strips[0], x=np.linspace(1.5, 3.5, len(strips[0].x)))   # another step
    for parts in ([strips[1], shifted, strips[0]], [strips[1], strips[2], wider]):
        with pytest.raises(ValueError, match="x axes"):
            jaxik.Workspace.merge(parts)
    with pytest.raises(ValueError, match="part must be"):
        jaxik.sweep(robot, part=(True, 2), **kw)
    with pytest.raises(ValueError, match="0 <= index < count"):
        jaxik.sweep(robot, part=(3, 3), **kw)
    with pytest.raises(ValueError, match="at least as many x rows"):
        jaxik.sweep(robot, part=(0, 14), **kw)
    # Through files and the command line: a part of another robot is refused, nothing written.
    paths = []
    for k, s in enumerate(strips):
        paths.append(tmp_path / f"s{k}.npz")
        s.save(paths[-1])
    other = jaxik.sweep(jaxik.Manipulator.symmetric(crank=0.8, coupler=1.1), part=(2, 3), **kw)
    other.save(tmp_path / "other.npz")
    out = tmp_path / "m.npz"
    assert cli.main(["merge", str(paths[1]), str(paths[2]), str(tmp_path / "other.npz"), "--out", str(out)]) == 2
    assert "another robot" in capsys.readouterr().err and not out.exists()
    assert cli.main(["merge", *map(str, paths), "--out", str(out)]) == 0
    _same_maps(jaxik.Workspace.load(out), whole)
    assert cli.main(["sweep", "--coordinator", "localhost:1", "--out", str(out)]) == 2
    assert "go together" in capsys.readouterr().err

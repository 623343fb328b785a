"""Edges of the sweep and its inputs: cell areas and axis specifications, the default window,
memory estimated before allocating, host-only functions under tracing, Workspace.load of
foreign or damaged files."""

import zipfile

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import disc_intersection_area

import jaxik
import jaxik._workspace as W
from jaxik import cli

TWO_PI = 2 * np.pi
SMALL = dict(alpha=[0.7], error_maps=False, chunk_poses=4096)  # one compiled sweep shape for most tests




# -- 1. areas and axis specifications ---------------------------------------------------------------

def test_cell_area_single_point_descending_and_uneven():
    length = 0.8  # l1 = l2: the constant-orientation workspace is an intersection of discs of radius 2 l
    robot = jaxik.Manipulator.symmetric(base_side=1.3, crank=length, coupler=length, platform_radius=0.25)
    R = np.array([[np.cos(0.7), -np.sin(0.7)], [np.sin(0.7), np.cos(0.7)]])
    exact = disc_intersection_area(np.asarray(robot.base) - np.asarray(robot.platform) @ R.T, 2 * length)
    xs = jaxik.grid_axis(-2, 3, 300)
    up = jaxik.sweep(robot, x=xs, y=(-2, 3, 300), **SMALL)
    down = jaxik.sweep(robot, x=xs[::-1], y=(-2, 3, 300), **SMALL)  # a descending axis: a positive area
    a_up, a_down = up.area(up.maximal()), down.area(down.maximal())
    assert a_up == a_down and abs(a_up / exact - 1) < 5e-3, (a_up, a_down, exact)
    np.testing.assert_array_equal(down.reachable, up.reachable[::-1])
    # One point along an axis, repeated or uneven points: no cell width.
    for x in ((-2, 3, 1), [0.5], [0.0, 0.0, 1.0], [0.0, 0.1, 0.5, 0.6]):
        ws = jaxik.sweep(robot, x=x, y=(-2, 3, 40), **SMALL)
        assert np.isnan(ws.cell_area) and np.isnan(ws.area(ws.maximal())) and ws.maximal().any(), x
        assert np.isnan(ws.summary()["maximal_area"])
    with pytest.raises(ValueError, match="shape"):
        up.area(up.maximal()[:, :-1])


def test_axis_rule_tuple_range_list_points():
    robot = jaxik.Manipulator.paper()
    ws = jaxik.sweep(robot, x=[-1, 1, 4], y=(0, 1, 2), **SMALL)
    assert ws.x.tolist() == [-1.0, 1.0, 4.0] and ws.y.tolist() == [0.25, 0.75]
    ws = jaxik.sweep(robot, x=(0, 1, np.int64(4)), y=np.array([0.5]), **SMALL)
    assert ws.x.tolist() == [0.125, 0.375, 0.625, 0.875]
    bad = [(dict(x=(-1, 1, 2.7)), "integer"), (dict(x=(-1, 1, 3.0)), "integer"), (dict(y=(0, 1, True)), "integer"),
           (dict(x=(0, 1)), "tuple means"), (dict(x=(0, 1, 2, 3)), "tuple means"), (dict(x=(np.nan, 1, 5)), "finite"),
           (dict(y=(0, np.inf, 5)), "finite"), (dict(x=(0, 1, 0)), "n >= 1"), (dict(x=(0, 1, -5)), "n >= 1"),
           (dict(x=(1, 0, 5)), "lo < hi"), (dict(x=[]), "non-empty"), (dict(x=[[0, 1]]), "1-D"),
           (dict(x=[0, np.nan]), "finite"), (dict(x="abc"), "1-D"), (dict(x=("a", 1, 3)), "real"),
           (dict(alpha=(0, np.inf, 3)), "finite"), (dict(alpha=(1, 0, 3)), "lo <= hi"), (dict(alpha=[]), "alpha")]
    for kw, msg in bad:
        with pytest.raises(ValueError, match=msg):
            jaxik.sweep(robot, **{**SMALL, **kw})
    with pytest.raises(ValueError, match="integer"):
        jaxik.singularity_loci(robot, 0.3, 0, x=(-1, 1, 2.7))
    stacked = jaxik.Manipulator.stack([robot, robot])
    for f in (lambda: jaxik.sweep(stacked, **SMALL), lambda: jaxik.singularity_loci(stacked, 0.3, 0)):
        with pytest.raises(ValueError, match="one robot"):
            f()


# -- 2. the default window fits the robot; touches_edge ---------------------------------------------

@pytest.mark.slow
def test_default_window_holds_a_large_robot(capsys, tmp_path):
    length = 2.0
    robot = jaxik.Manipulator.symmetric(base_side=3, crank=length, coupler=length, platform_radius=0.3)
    R = np.array([[np.cos(0.7), -np.sin(0.7)], [np.sin(0.7), np.cos(0.7)]])
    exact = disc_intersection_area(np.asarray(robot.base) - np.asarray(robot.platform) @ R.T, 2 * length)
    ws = jaxik.sweep(robot, **SMALL)
    assert abs(ws.area(ws.maximal()) / exact - 1) < 5e-3, (ws.area(ws.maximal()), exact)
    assert ws.x.size == ws.y.size == W.DEFAULT_CELLS and not ws.touches_edge
    cut = jaxik.sweep(robot, x=(-1.5, 2.5, 100), y=(-1.5, 2.5, 100), **SMALL)
    assert cut.touches_edge and cut.summary()["touches_edge"]
    loci = jaxik.singularity_loci(robot, 0.7, 0)
    box = W.default_box(robot)
    assert loci.x[0] > box[0] and loci.x[-1] < box[1] and np.all(np.isnan(loci.margin[[0, -1]]))
    # The command line: the fitted window, and one warning line when a reachable cell touches the edge.
    common = ["sweep", "--base-side", "3", "--crank", "2", "--coupler", "2", "--nx", "60", "--ny", "60",
              "--nalpha", "3", "--quiet", "--no-error-maps", "--out", str(tmp_path / "s.npz")]
    assert cli.main(common) == 0
    out = capsys.readouterr()
    assert "warning" not in out.err and "maximal area" in out.out
    assert cli.main(common + ["--x", "-1.5", "2.5"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "touch the edge" in err, err
    assert cli.main(common + ["--nx", "1"]) == 0
    assert "areas undefined" in capsys.readouterr().out


# -- 3. memory -------------------------------------------------------------------------------------

def test_memory_is_estimated_before_allocating(monkeypatch, capsys, tmp_path):
    robot = jaxik.Manipulator.paper()
    with pytest.raises(ValueError, match=r"100000 x 100000 x 36 grid .* TB of memory"):
        jaxik.sweep(robot, x=(0, 1, 100000), y=(0, 1, 100000))
    with pytest.raises(ValueError, match="memory"):
        jaxik.singularity_loci(robot, 0.3, 0, x=(0, 1, 10 ** 6), y=(0, 1, 10 ** 6))
    out = tmp_path / "huge.npz"
    assert cli.main(["sweep", "--nx", "100000", "--ny", "100000", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "TB of memory" in err and "Traceback" not in err and not out.exists()
    # The estimate against the arrays a sweep actually returns (x64: float64 maps).
    ws = jaxik.sweep(robot, x=(0, 1, 30), y=(0, 1, 20), alpha=[0.1, 0.2, 0.3], modes=[1, 4, 6], error_maps=False,
                     chunk_poses=4096)
    maps = sum(getattr(ws, n).nbytes for n in jaxik.Workspace._ARRAYS if n not in ("x", "y", "alpha", "modes"))
    assert W.sweep_memory(30, 20, 3, 3) == maps
    monkeypatch.setattr(jaxik._memory, "host_available", lambda: maps - 1)
    with pytest.raises(ValueError, match="more than the"):
        jaxik.sweep(robot, x=(0, 1, 30), y=(0, 1, 20), alpha=[0.1, 0.2, 0.3], modes=[1, 4, 6])


# -- 4. sweep and singularity_loci refuse tracing ------------------------------------------------

def test_host_functions_refuse_tracing():
    robot = jaxik.Manipulator.paper()
    kw = dict(x=(0, 1, 3), y=(0, 1, 3), alpha=[0.1], error_maps=False)
    cases = [lambda r: jaxik.sweep(r, **kw).alpha_share.sum(),
             lambda r: jaxik.singularity_loci(r, 0.1, 0, x=(0, 1, 3), y=(0, 1, 3)).det_a.sum()]
    for f in cases:
        for transform in (jax.jit, jax.grad):
            with pytest.raises(TypeError, match="runs on the host"):
                transform(f)(robot)
    with pytest.raises(TypeError, match="runs on the host"):
        jax.jit(lambda lo: jaxik.sweep(robot, x=(lo, 1.0, 3), y=(0, 1, 3), alpha=[0.1]).x)(0.0)
    with pytest.raises(TypeError, match="runs on the host"):
        jax.grad(lambda a: jnp.nansum(jaxik.singularity_loci(robot, a, 0, x=(0, 1, 3), y=(0, 1, 3)).det_a))(0.1)


# -- 5. Workspace.load of foreign or damaged files -------------------------------------------------

def npy_bytes(a):
    import io

    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def _npy_header(shape, descr) -> bytes:
    """An .npy file's magic and header claiming ``shape``, followed by 16 bytes of data."""
    import io

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": shape})
    return buf.getvalue() + bytes(16)


def _write_members(path, members: dict) -> None:
    with zipfile.ZipFile(path, "w") as z:
        for name, data in members.items():
            z.writestr(name + ".npy", data)


def test_load_refuses_foreign_and_damaged_files(tmp_path):
    ws = jaxik.sweep(jaxik.Manipulator.paper(), x=(0, 1, 5), y=(0, 1, 4), alpha=[0.1, 0.2], error_maps=False)
    good = tmp_path / "good.npz"
    ws.save(good)
    blob = good.read_bytes()
    files = {"foreign.npz": lambda p: np.savez(p, a=np.zeros(3), b=np.ones(2)),
             "truncated.npz": lambda p: p.write_bytes(blob[: len(blob) // 2]),
             "tail_cut.npz": lambda p: p.write_bytes(blob[:-10]),
             "empty.npz": lambda p: p.write_bytes(b""),
             "text.npz": lambda p: p.write_text("x,y\n1,2\n"),
             "single.npz": lambda p: p.write_bytes(npy_bytes(np.zeros(3))),
             "meta_only.npz": lambda p: np.savez(p, meta=np.array('{"format": "jaxik.Workspace/1"}'))}
    # A flipped byte inside the compressed reachable map (CRC or zlib failure on reading it).
    with zipfile.ZipFile(good) as z:
        info = z.getinfo("reachable.npy")
    corrupt = bytearray(blob)
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    corrupt[start + info.compress_size // 2] ^= 0xFF
    files["corrupt.npz"] = lambda p: p.write_bytes(bytes(corrupt))
    # Arrays of inconsistent shapes, and a bad robot, under a valid format tag.
    with np.load(good) as f:
        parts = {k: f[k] for k in f.files}
    files["shapes.npz"] = lambda p: np.savez(p, **{**parts, "q_min": parts["q_min"][:, :2]})
    meta = str(parts["meta"]).replace('"crank": [1.0, 1.0, 1.0]', '"crank": [1.0, -1.0, 1.0]')
    assert meta != str(parts["meta"])
    files["robot.npz"] = lambda p: np.savez(p, **{**parts, "meta": np.array(meta)})
    # A header claiming 10^13 bytes (refused before reading), metadata nested 10^5 deep, NaN axes.
    files["huge.npz"] = lambda p: _write_members(p, {**{k: npy_bytes(v) for k, v in parts.items()},
                                                     "reachable": _npy_header((10 ** 5, 10 ** 5, 1000), "|u1")})
    files["nested.npz"] = lambda p: np.savez(p, **{**parts, "meta": np.array("[" * 100000 + "]" * 100000)})
    files["nan_axis.npz"] = lambda p: np.savez(p, **{**parts, "x": np.r_[parts["x"][:-1], np.nan]})
    for name, write in files.items():
        path = tmp_path / name
        write(path)
        with pytest.raises(ValueError, match="not a jaxik workspace file") as err:
            jaxik.Workspace.load(path)
        assert name in str(err.value)
    with pytest.raises(FileNotFoundError):
        jaxik.Workspace.load(tmp_path / "missing.npz")
    back = jaxik.Workspace.load(good)
    np.testing.assert_array_equal(back.reachable, ws.reachable)

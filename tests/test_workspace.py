import json
import os
import subprocess
import sys
import textwrap

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import disc_intersection_area

import jaxik


@pytest.mark.slow
@pytest.mark.parametrize("limits", [[[-3, 3], [-2, 2.5], [-3.1, 3.1]], None])  # per-mode / shared-branch paths
def test_maps_match_pointwise_ik(limits):
    robot = jaxik.Manipulator.symmetric(crank=0.9, coupler=1.1, joint_limits=limits)
    ws = jaxik.sweep(robot, x=(-1, 2, 13), y=(-1, 2, 11), alpha=(-3, 3, 7), chunk_poses=300)
    X, Y, A = np.meshgrid(ws.x, ws.y, ws.alpha, indexing="ij")
    sol = jaxik.ik(robot, X, Y, A)
    valid = np.asarray(sol.valid)
    bits = sum(valid[..., m].astype(np.uint8) << m for m in range(8))
    np.testing.assert_array_equal(ws.reachable, bits)
    np.testing.assert_allclose(ws.alpha_share, valid.mean(axis=2))
    q = np.asarray(sol.q)
    with np.errstate(invalid="ignore"), pytest.warns(RuntimeWarning):
        qmin, qmax = np.nanmin(q, axis=2), np.nanmax(q, axis=2)
    np.testing.assert_allclose(ws.q_min, qmin.astype(np.float32), equal_nan=True)
    np.testing.assert_allclose(ws.q_max, qmax.astype(np.float32), equal_nan=True)
    qq = jnp.where(sol.valid[..., None], sol.q, 0.0)
    err = np.where(valid, jaxik.positioning_error(robot, qq, X[..., None], Y[..., None], A[..., None]), np.inf)
    best = err.reshape(13, 11, -1).min(-1)
    np.testing.assert_allclose(ws.best_error, best, rtol=1e-12)
    found = np.isfinite(best)
    assert found.any() and not found.all()
    assert np.all(ws.best_mode[~found] == -1) and np.all(np.isnan(ws.best_alpha[~found]))
    k = np.argmin(err.reshape(13, 11, -1), -1)
    np.testing.assert_array_equal(ws.best_mode[found], (k % 8)[found])
    np.testing.assert_allclose(ws.best_alpha[found], ws.alpha[k // 8][found])
    # Condition number: the sweep's closed form against the SVD of jaxik.singularity.
    cond = np.where(valid, jaxik.singularity(robot, qq, X[..., None], Y[..., None], A[..., None]).cond, np.inf)
    cmin = cond.reshape(13, 11, -1).min(-1)
    np.testing.assert_allclose(ws.best_cond[found], cmin[found], rtol=1e-6)


@pytest.mark.parametrize("alpha", [0.0, 0.7])
def test_constant_orientation_area_converges_to_exact(alpha):
    link = 0.8  # l1 = l2: each leg reaches a full disc of radius 2 l around B_i - R(alpha) p_i
    robot = jaxik.Manipulator.symmetric(base_side=1.3, crank=link, coupler=link, platform_radius=0.25)
    R = np.array([[np.cos(alpha), -np.sin(alpha)], [np.sin(alpha), np.cos(alpha)]])
    centres = np.asarray(robot.base) - np.asarray(robot.platform) @ R.T
    exact = disc_intersection_area(centres, 2 * link)
    errors = []
    for n in (50, 200, 800):
        ws = jaxik.sweep(robot, x=(-2, 3, n), y=(-2, 3, n), alpha=[alpha], error_maps=False)
        errors.append(abs(ws.area(ws.constant_orientation(0)) / exact - 1))
    assert errors[-1] < 1e-3 and errors[-1] < errors[0], errors


def test_disc_area_reference_against_monte_carlo():
    centres = np.array([[0.0, 0.0], [1.0, 0.2], [0.4, 0.9]])
    rng = np.random.default_rng(0)
    p = rng.uniform(-1.5, 2.5, (400000, 2))
    inside = np.all(np.linalg.norm(p[:, None, :] - centres, axis=-1) <= 1.2, axis=1)
    assert abs(inside.mean() * 16 / disc_intersection_area(centres, 1.2) - 1) < 0.01


@pytest.mark.slow
def test_workspace_kinds():
    robot = jaxik.Manipulator.paper()
    ws = jaxik.sweep(robot, x=(-1.5, 2.5, 40), y=(-1.5, 2.5, 40), alpha=(-np.pi, np.pi, 16), error_maps=False)
    dex, mx = ws.dexterous(), ws.maximal()
    assert np.all(mx[dex]) and 0 < ws.area(dex) < ws.area(mx)
    assert np.array_equal(ws.maximal(mode=3), ws.alpha_share[:, :, 3] > 0)
    assert np.isnan(ws.best_error).all()  # error maps off
    with pytest.raises(ValueError, match="not swept"):
        jaxik.sweep(robot, x=(0, 1, 3), y=(0, 1, 3), alpha=[0.0], modes=[1, 2]).maximal(mode=5)


@pytest.mark.slow
def test_save_load_roundtrip_and_atomicity(tmp_path, monkeypatch):
    robot = jaxik.Manipulator.symmetric(crank=1.1)
    ws = jaxik.sweep(robot, x=(-1, 2, 9), y=(-1, 2, 8), alpha=(-1, 1, 5))
    path = tmp_path / "ws.npz"
    ws.save(path)
    back = jaxik.Workspace.load(path)
    for name in jaxik.Workspace._ARRAYS:
        np.testing.assert_array_equal(getattr(back, name), getattr(ws, name))
    assert back.robot.to_dict() == robot.to_dict()
    umask = os.umask(0)
    os.umask(umask)
    assert (path.stat().st_mode & 0o777) == 0o666 & ~umask

    def broken(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", broken)
    with pytest.raises(OSError, match="disk full"):
        ws.save(tmp_path / "new.npz")
    assert sorted(os.listdir(tmp_path)) == ["ws.npz"], "no partial or temporary file left"


@pytest.mark.slow
def test_bad_sweep_arguments():
    robot = jaxik.Manipulator.paper()
    for kw, msg in [(dict(x=(1, 0, 5)), "lo < hi"), (dict(y=(0, 1, 0)), "n >= 1"), (dict(modes=[8]), "modes"),
                    (dict(modes=[1, 1]), "modes"), (dict(alpha=[]), "alpha"), (dict(chunk_poses=0), "chunk"),
                    (dict(chunk_poses=True), "chunk"), (dict(error_maps="no"), "error_maps"),
                    (dict(alpha=(-30, 30, 7)), "more than one turn.*jaxik.deg"),
                    (dict(alpha=[0.0, 7.0]), "more than one turn")]:
        with pytest.raises(ValueError, match=msg):
            jaxik.sweep(robot, **kw)
    ws = jaxik.sweep(robot, x=(-1, 2, 9), y=(-1, 2, 8), alpha=(jaxik.deg(-30), jaxik.deg(30), 5))
    assert np.allclose(ws.alpha[[0, -1]], [-np.pi / 6, np.pi / 6])


def test_memory_check_counts_the_compiled_call(monkeypatch):
    """A long orientation axis makes one chunk hold a whole cell's orientations: 10 x 10 cells
    of 10^8 orientations need ~10 GB of maps but ~128 GB of the compiled call's buffers, and
    are refused before any work."""
    assert jaxik._workspace.kernel_memory(10 ** 8, 1 << 14) >= 10 ** 11
    assert jaxik._workspace.kernel_memory(36, 1 << 14) < 32 * 2 ** 20
    monkeypatch.setattr(jaxik._memory, "host_available", lambda: 24 * 10 ** 9)
    with pytest.raises(ValueError, match="compiled call"):
        jaxik.sweep(jaxik.Manipulator.paper(), x=(-1, 2, 10), y=(-1, 2, 10), alpha=(-3, 3, 10 ** 8))


MULTI = textwrap.dedent("""
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np, jaxik
    assert len(jax.devices()) == 4, jax.devices()
    robot = jaxik.Manipulator.symmetric(crank=0.9, coupler=1.05)
    kw = dict(x=(-1.5, 2.5, 37), y=(-1.5, 2.5, 23), alpha=(-3, 3, 9), chunk_poses=2000)
    one = jaxik.sweep(robot, devices=jax.devices()[:1], **kw)
    four = jaxik.sweep(robot, **kw)
    jaxik._workspace.GROUP_POSES = 3 * 224 * 9  # 4 chunks of 224 cells: calls of 3 and 1 chunks
    grouped = jaxik.sweep(robot, **kw)
    for other in (four, grouped):
        for name in jaxik.Workspace._ARRAYS:
            a, b = getattr(one, name), getattr(other, name)
            assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name
    print("EQUAL", one.reachable.mean())
""")


@pytest.mark.slow
@pytest.mark.parametrize("error_maps", [False, True])
def test_grouped_calls_equal_one_chunk_per_call(monkeypatch, error_maps):
    """Chunks run G per compiled call, then one per call for the rest: the same maps as one
    chunk per call (8 chunks of 20 cells for 143 cells: calls of 3, 3 and 2 chunks)."""
    import jaxik._workspace as W

    robot = jaxik.Manipulator.symmetric(crank=0.9, coupler=1.05)
    kw = dict(x=(-1.5, 2.5, 13), y=(-1.5, 2.5, 11), alpha=(-3, 3, 10), chunk_poses=200, error_maps=error_maps)
    monkeypatch.setattr(W, "GROUP_POSES", 1)
    single = jaxik.sweep(robot, **kw)
    monkeypatch.setattr(W, "GROUP_POSES", 3 * 200)
    groups, run = [], W._reduce_chunks
    monkeypatch.setattr(W, "_reduce_chunks", lambda robot, xy, n, *a: groups.append((xy.shape[0], n))
                        or run(robot, xy, n, *a))
    grouped = jaxik.sweep(robot, **kw)
    assert groups == [(3, 3), (3, 3), (3, 2)]
    for name in jaxik.Workspace._ARRAYS:
        a, b = getattr(single, name), getattr(grouped, name)
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name


@pytest.mark.slow
def test_four_devices_equal_one_device():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4", JAX_PLATFORMS="cpu")
    out = subprocess.run([sys.executable, "-c", MULTI], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "EQUAL" in out.stdout


MEMORY = textwrap.dedent("""
    import jaxik, json
    from jaxik._io import peak_rss_mb
    ws = jaxik.sweep(jaxik.Manipulator.paper(), x=(-1.5, 2.5, 400), y=(-1.5, 2.5, 400), alpha=(-3.1, 3.1, 50),
                     error_maps=False)
    print(json.dumps({"rss_mb": peak_rss_mb(), "poses": ws.n_poses}))
""")


@pytest.mark.slow
def test_memory_is_bounded_by_the_maps():
    out = subprocess.run([sys.executable, "-c", MEMORY], capture_output=True, text=True, check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["poses"] == 8_000_000
    # The (n, 8, 3) float array of all poses alone would be 8e6 * 24 * 4 bytes = 768 MB.
    assert res["rss_mb"] < 700, res


@pytest.mark.slow
def test_singularity_loci_fields():
    robot = jaxik.Manipulator.symmetric(crank=0.9, coupler=1.1)
    loci = jaxik.singularity_loci(robot, 0.4, 2, x=(-1, 2, 31), y=(-1, 2, 29))
    assert loci.det_a.shape == (31, 29)
    X, Y = np.meshgrid(loci.x, loci.y, indexing="ij")
    sol = jaxik.ik(robot, X, Y, 0.4, mode=2)
    v = np.asarray(sol.valid)
    A, B = jaxik.jacobians(robot, jnp.where(sol.valid[..., None], sol.q, 0.0), X, Y, 0.4)
    np.testing.assert_allclose(loci.det_a[v], np.linalg.det(np.asarray(A))[v], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(loci.b_min[v], np.abs(np.diagonal(np.asarray(B), axis1=-2, axis2=-1)).min(-1)[v])
    assert np.all(np.isnan(loci.det_a[~v])) and v.any() and not v.all()
    assert np.nanmin(loci.det_a) < 0 < np.nanmax(loci.det_a), "mode 2 has a type-II curve here"
    with pytest.raises(ValueError, match="one working mode"):
        jaxik.singularity_loci(robot, 0.4, None)


def test_sweep_takes_its_grid_axes_by_keyword():
    """The robot is sweep's only positional argument: x, y and alpha are keyword-only, so a
    positional grid is refused by Python before any work."""
    robot = jaxik.Manipulator.paper()
    ws = jaxik.sweep(robot, x=(0, 1, 2), y=(0, 1, 2), alpha=[0.0], error_maps=False)
    assert ws.reachable.shape[:2] == (2, 2)
    with pytest.raises(TypeError):
        jaxik.sweep(robot, (0, 1, 2), (0, 1, 2), [0.0])


@pytest.mark.slow
def test_singularity_loci_takes_its_grid_axes_by_keyword():
    """singularity_loci(robot, alpha, mode, *, x, y): the grid axes are keyword-only."""
    robot = jaxik.Manipulator.paper()
    loci = jaxik.singularity_loci(robot, 0.2, 0, x=(0, 1, 3), y=(0, 1, 3))
    assert np.shape(loci.x) == (3,)
    with pytest.raises(TypeError):
        jaxik.singularity_loci(robot, 0.2, 0, (0, 1, 3), (0, 1, 3))

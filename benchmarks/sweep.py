"""Sweep throughput and peak memory: jaxik.sweep against a NumPy sweep reducing chunk by chunk.

python benchmarks/sweep.py [--big] [--ratio-only] [--against REV] [--device gpu]
    --big: the 10^8-pose sweep, 1000 x 1000 x 100; --ratio-only: only the error maps' cost,
    sweeps with and without them, and with only some maps (sweep(..., maps=...)), alternating
    in this process (wall and CPU seconds); --against REV also times jaxik.sweep as of git
    revision REV (its jaxik/_workspace.py loaded as a module) in the same rounds.
Peak memory of the command line: benchmarks/sweep_memory.py.
"""

import argparse
import statistics
import time
import warnings

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402
from _common import add_device_option, child_env, machine, module_at, run, run_child, table, use_device  # noqa: E402
from numpy_reference import condition_numpy, ik_numpy, positioning_error_numpy  # noqa: E402

import jaxik  # noqa: E402


def numpy_sweep(robot, xs, ys, al, error_maps, length):
    """The maps of jaxik.sweep (bitmask, alpha shares, joint ranges, best error with its alpha and
    mode, best condition number), reduced one x row at a time."""
    nx, ny, na = len(xs), len(ys), len(al)
    out = dict(reachable=np.zeros((nx, ny, na), np.uint8), alpha_share=np.zeros((nx, ny, 8)),
               q_min=np.zeros((nx, ny, 8, 3), np.float32), q_max=np.zeros((nx, ny, 8, 3), np.float32),
               best_error=np.full((nx, ny), np.nan), best_alpha=np.full((nx, ny), np.nan),
               best_mode=np.full((nx, ny), -1, np.int8), best_cond=np.full((nx, ny), np.nan))
    Y, A = np.meshgrid(ys, al, indexing="ij")
    Y, A = Y.ravel(), A.ravel()
    for i, x in enumerate(xs):
        X = np.full(Y.shape, x)
        q, v = ik_numpy(robot, X, Y, A)
        out["reachable"][i] = (v.astype(np.uint8) << np.arange(8, dtype=np.uint8)).sum(-1).reshape(ny, na)
        out["alpha_share"][i] = v.reshape(ny, na, 8).mean(1)
        with np.errstate(invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slices: never reached
            out["q_min"][i] = np.nanmin(q.reshape(ny, na, 8, 3), axis=1)
            out["q_max"][i] = np.nanmax(q.reshape(ny, na, 8, 3), axis=1)
        if error_maps:
            args = (robot, np.where(v[..., None], q, 0.0), X[:, None], Y[:, None], A[:, None])
            with np.errstate(all="ignore"):
                e = np.where(v, positioning_error_numpy(*args), np.inf).reshape(ny, na * 8)
                c = np.where(v, condition_numpy(*args, length), np.inf).reshape(ny, na * 8)
            k = np.argmin(e, -1)
            best = e[np.arange(ny), k]
            found = np.isfinite(best)
            out["best_error"][i] = best
            out["best_alpha"][i] = np.where(found, al[k // 8], np.nan)
            out["best_mode"][i] = np.where(found, k % 8, -1)
            out["best_cond"][i] = c.min(-1)
    return out


def check_maps(ours, ws, error_maps):
    """The NumPy maps equal jaxik's (to rounding where they are floating point)."""
    assert np.array_equal(ours["reachable"], ws.reachable)
    assert np.allclose(ours["alpha_share"], ws.alpha_share)
    for key in ("q_min", "q_max"):
        assert np.allclose(ours[key], getattr(ws, key), atol=1e-6, equal_nan=True), key
    if error_maps:
        f = np.isfinite(ours["best_error"])
        assert np.array_equal(f, np.isfinite(ws.best_error))
        assert np.allclose(ours["best_error"][f], ws.best_error[f], rtol=1e-9)
        assert np.mean(ours["best_mode"] == ws.best_mode) > 0.999  # near-ties may differ
        g = np.isfinite(ours["best_cond"]) & (ours["best_cond"] < 1e6)
        assert np.allclose(ours["best_cond"][g], ws.best_cond[g], rtol=1e-6)


BIG = """
import jax, json, time
jax.config.update("jax_enable_x64", True)
import jaxik
from jaxik._io import peak_rss_mb
robot = jaxik.Manipulator.paper()
kw = dict(alpha=(-3.14159, 3.14159, {na}), error_maps={err})
t0 = time.perf_counter()
# Compiles both call shapes (a group of chunks per call, and one chunk per call for the rest).
jaxik.sweep(robot, x=(-1.5, 2.5, 20), y=(-1.5, 2.5, 600), **kw)
compile_s = time.perf_counter() - t0
ws = jaxik.sweep(robot, x=(-1.5, 2.5, {n}), y=(-1.5, 2.5, {n}), **kw)
print(json.dumps(dict(poses=ws.n_poses, seconds=ws.seconds, compile=compile_s, rss_mb=peak_rss_mb(),
                      devices=len(jax.devices()))))
"""


def load_workspace_at(rev):
    return module_at(rev, "_workspace")


#: The variants of error_map_ratio: (label, sweep options); the first is the plain sweep.
VARIANTS = [("plain (error_maps=False)", dict(error_maps=False)),
            ("all maps (default)", dict()),
            ("maps: best_error only", dict(maps=("best_error",))),
            ("maps: all but best_cond", dict(maps=("alpha_share", "q_range", "best_error"))),
            ("maps: reachable only", dict(maps=("reachable",)))]


def error_map_ratio(robot, n=150, na=100, repeat=5, against=None):
    """Seconds of sweeps with and without the error maps, and with only some maps, alternating
    (median of ``repeat``); wall and process CPU time, which a machine shared with other work
    disturbs less. ``against``: a git revision whose sweep runs in the same rounds."""
    kw = dict(x=(-1.5, 2.5, n), y=(-1.5, 2.5, n), alpha=(-np.pi, np.pi, na))
    variants = [(label, jaxik.sweep, opts) for label, opts in VARIANTS]
    if against:
        old = load_workspace_at(against).sweep
        variants[1:1] = [(f"{against}: plain", old, dict(error_maps=False)), (f"{against}: all maps", old, dict())]
    runs = {label: [] for label, _, _ in variants}
    for _, sweep, opts in variants:
        sweep(robot, **opts, **kw)  # compile
    for _ in range(repeat):
        for label, sweep, opts in variants:
            c0, t0 = time.process_time(), time.perf_counter()
            sweep(robot, **opts, **kw)
            runs[label].append((time.perf_counter() - t0, time.process_time() - c0))
    med = {label: [statistics.median(r[i] for r in v) for i in (0, 1)] for label, v in runs.items()}
    plain = med[VARIANTS[0][0]]
    rows = [(label, f"{m[0]:.3f}", f"{n * n * na / m[0] / 1e6:.2f}", f"{m[1]:.3f}", f"{m[0] / plain[0]:.2f}x",
             f"{m[1] / plain[1]:.2f}x") for label, m in med.items()]
    print(f"# the maps' cost, {n} x {n} x {na}, alternating {repeat} times (median); ratios to the plain sweep")
    print(table(rows, ["sweep", "wall s", "Mposes/s", "CPU s", "wall / plain", "CPU / plain"]))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--big", action="store_true", help="run the 10^8-pose sweep (minutes)")
    ap.add_argument("--ratio-only", action="store_true", help="only the error maps' cost")
    ap.add_argument("--against", default=None, help="git revision whose jaxik.sweep is timed alongside")
    add_device_option(ap)
    args = ap.parse_args()
    use_device(args.device)
    robot = jaxik.Manipulator.paper()
    print(f"# machine: {machine()}")
    error_map_ratio(robot, against=args.against)
    if args.ratio_only:
        return
    rows, numpy_rate = [], {}
    xs = jaxik.grid_axis(-1.5, 2.5, 40)
    ys = jaxik.grid_axis(-1.5, 2.5, 100)
    al = np.linspace(-np.pi, np.pi, 100)
    n = xs.size * ys.size * al.size
    for err in (False, True):
        kw = dict(x=xs, y=ys, alpha=al, error_maps=err)
        jaxik.sweep(robot, **kw)  # compile
        ws = jaxik.sweep(robot, **kw)
        t0 = time.perf_counter()
        ours = numpy_sweep(robot, xs, ys, al, err, ws.length)
        t_np = time.perf_counter() - t0
        check_maps(ours, ws, err)
        numpy_rate[err] = n / t_np
        rows.append((f"{n:.0e} poses, error maps {err}", f"{n / ws.seconds / 1e6:.2f}", f"{n / t_np / 1e6:.3f}",
                     f"{t_np / ws.seconds:.1f}x"))
    print(table(rows, ["sweep", "jaxik Mposes/s", "numpy Mposes/s", "ratio"]))
    rows = []
    for ndev in (() if jax.devices()[0].platform != "cpu" else (1, 2, 4)):  # forced host devices: CPU only
        res = run_child(BIG.format(n=200, na=100, err=False),
                        env={"XLA_FLAGS": f"--xla_force_host_platform_device_count={ndev}", "JAX_PLATFORMS": "cpu"})
        rows.append((ndev, res["poses"], f"{res['compile']:.2f}", f"{res['poses'] / res['seconds'] / 1e6:.2f}",
                     f"{res['rss_mb']:.0f}"))
    if rows:
        print("# forced host devices (one process, 2 physical cores): 200 x 200 x 100, error maps off")
        print(table(rows, ["devices", "poses", "warm-up s (compile)", "Mposes/s", "peak RSS MiB"]))
    if args.big:
        rows = []
        for err in (False, True):
            res = run_child(BIG.format(n=1000, na=100, err=err), env=child_env(args.device))
            rate = res["poses"] / res["seconds"]
            rows.append((f"{res['poses']:.0e}", err, f"{res['seconds']:.1f}", f"{rate / 1e6:.2f}",
                         f"{rate / numpy_rate[err]:.1f}x", f"{res['rss_mb']:.0f}"))
        print("# the 10^8-pose sweep (1000 x 1000 x 100), 1 device, compile excluded; against the NumPy rate above")
        print(table(rows, ["poses", "error maps", "seconds", "Mposes/s", "vs NumPy", "peak RSS MiB"]))


if __name__ == "__main__":
    run(main)

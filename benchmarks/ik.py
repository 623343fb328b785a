"""IK throughput: jaxik.ik (8 modes) against vectorised NumPy and a scalar-Python loop.

python benchmarks/ik.py [--n 100000] [--scaling]
"""

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxik  # noqa: E402
from _common import alternate, machine, table  # noqa: E402
from numpy_reference import ik_numpy, ik_scalar  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--scaling", action="store_true", help="also poses/s against batch size")
    ap.add_argument("--plot", help="with --scaling: write the scaling plot to this PNG")
    args = ap.parse_args()
    robot = jaxik.Manipulator.paper()
    rng = np.random.default_rng(0)
    n = args.n
    x, y = rng.uniform(-1.5, 2.5, n), rng.uniform(-1.5, 2.5, n)     # sweep-like box: ~1/2 reachable
    a = rng.uniform(-np.pi, np.pi, n)
    xj, yj, aj = (jnp.asarray(v) for v in (x, y, a))
    x32, y32, a32 = (jnp.asarray(v, jnp.float32) for v in (x, y, a))

    t0 = time.perf_counter()
    jax.block_until_ready(jaxik.ik(robot, xj, yj, aj))
    compile_s = time.perf_counter() - t0
    t = alternate({
        "jaxik f64": lambda: jaxik.ik(robot, xj, yj, aj).q,
        "jaxik f32": lambda: jaxik.ik(robot, x32, y32, a32).q,
        "numpy f64": lambda: ik_numpy(robot, x, y, a)[0],
    }, repeat=7)
    m = 2000
    t0 = time.perf_counter()
    for i in range(m):
        ik_scalar(robot, x[i], y[i], a[i])
    t["scalar python"] = (time.perf_counter() - t0) / m * n

    # Agreement with the NumPy formula, and float32 accuracy.
    q64 = np.asarray(jaxik.ik(robot, xj, yj, aj).q)
    qn, vn = ik_numpy(robot, x, y, a)
    both = vn & np.isfinite(q64[..., 0])
    d = np.abs(np.mod(q64 - qn + np.pi, 2 * np.pi) - np.pi)[both]
    s32 = jaxik.ik(robot, x32, y32, a32)
    v32 = np.asarray(s32.valid)
    res32 = np.abs(np.asarray(jaxik.closure_residual(robot, np.asarray(s32.q, float), *(
        np.repeat(np.asarray(v)[:, None], 8, 1) for v in (x32, y32, a32)))))[v32].max()
    res64 = np.abs(np.asarray(jaxik.closure_residual(robot, q64, *(np.repeat(v[:, None], 8, 1) for v in (x, y, a)))))
    res64 = res64[np.isfinite(res64)].max()
    print(f"# machine: {machine()}")
    print(f"# {n} poses, all 8 modes, (n, 8, 3) output; reachable share {vn[:, 0].mean():.3f}; "
          f"compile {compile_s:.2f} s (not included)")
    rows = [(k, f"{v * 1e3:.2f}", f"{n / v / 1e6:.2f}", f"{t['numpy f64'] / v:.1f}x", f"{t['scalar python'] / v:.0f}x")
            for k, v in t.items()]
    print(table(rows, ["variant", "ms", "Mposes/s", "vs numpy", "vs scalar"]))
    print(f"# max |q_jaxik - q_numpy| = {d.max():.2e} rad; max loop residual f64 {res64:.1e}, f32 {res32:.1e}")
    if args.scaling:
        rows = []
        for k in range(2, 8):
            nb = 10**k
            xs, ys, als = (jnp.asarray(rng.uniform(-1.5, 2.5, nb)) for _ in range(3))
            t0 = time.perf_counter()
            jax.block_until_ready(jaxik.ik(robot, xs, ys, als, mode=0))
            c = time.perf_counter() - t0
            tt = alternate({"x": lambda: jaxik.ik(robot, xs, ys, als, mode=0).q}, repeat=3)["x"]
            rows.append((f"1e{k}", f"{c:.2f}", f"{tt * 1e3:.3f}", f"{nb / tt / 1e6:.2f}"))
        print("# scaling, mode=0 (one mode, (n, 3) output), float64")
        print(table(rows, ["poses", "compile+first s", "run ms", "Mposes/s"]))
        if args.plot:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=(6, 4), layout="constrained")
            FigureCanvasAgg(fig)
            ax = fig.add_subplot(1, 1, 1)
            ax.semilogx([10 ** (k + 2) for k in range(len(rows))], [float(r[3]) for r in rows], "o-", label="run")
            ax.set(xlabel="poses per call", ylabel="Mposes/s", title=f"jaxik.ik scaling (float64, mode=0)\n{machine()[:60]}")
            ax.grid(True, alpha=0.3)
            fig.savefig(args.plot, dpi=100)
            print(f"# wrote {args.plot}")


if __name__ == "__main__":
    main()

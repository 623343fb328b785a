"""IK throughput: jaxik.ik (8 modes) against vectorised NumPy and a scalar-Python loop.

python benchmarks/ik.py [--n 100000] [--rounds 15] [--steady-heap] [--device gpu] [--scaling [--plot FILE.png]]

--steady-heap keeps freed memory in the process: the timed calls then measure the kernels, not
the OS's page faults on fresh output buffers (which dominate the write-only floor on a VM).

--scaling adds poses/s against batch size (10^2 ... 10^7) and against the number of forced
host devices (1, 2, 4; one subprocess each, the batch sharded over them).
"""

import argparse
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _common import (  # noqa: E402
    add_device_option,
    alternate,
    alternate_rounds,
    machine,
    module_at,
    positive_int,
    ratio_rounds,
    run,
    run_child,
    steady_heap,
    table,
    use_device,
)
from numpy_reference import ik_numpy, ik_scalar  # noqa: E402

import jaxik  # noqa: E402
from jaxik._io import atomic_path, output_target  # noqa: E402

_DEVICE_RUN = r"""
import json, sys, time
import jax
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_num_cpu_devices", int(sys.argv[1]))
import jax.numpy as jnp, numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
import jaxik
n, robot = 10**6, jaxik.Manipulator.paper()
mesh = Mesh(np.array(jax.devices()), ("i",))
put = lambda v: jax.device_put(jnp.asarray(v), NamedSharding(mesh, PartitionSpec("i")))
rng = np.random.default_rng(0)
x, y, a = (put(rng.uniform(-1.5, 2.5, n)) for _ in range(3))
t0 = time.perf_counter(); jax.block_until_ready(jaxik.ik(robot, x, y, a)); c = time.perf_counter() - t0
ts = []
for _ in range(5):
    t0 = time.perf_counter(); jax.block_until_ready(jaxik.ik(robot, x, y, a)); ts.append(time.perf_counter() - t0)
print(json.dumps({"devices": len(jax.devices()), "compile": c, "run": sorted(ts)[2], "n": n}))
"""


def batch_scaling(robot, rng):
    rows = []
    for k in range(2, 8):
        nb = 10**k
        xs, ys, als = (jnp.asarray(rng.uniform(-1.5, 2.5, nb)) for _ in range(3))
        t0 = time.perf_counter()
        jax.block_until_ready(jaxik.ik(robot, xs, ys, als))
        c = time.perf_counter() - t0
        run = lambda xs=xs, ys=ys, als=als: jaxik.ik(robot, xs, ys, als).q
        tt = alternate({"x": run}, repeat=5 if k < 7 else 3)["x"]
        rows.append((nb, c, tt))
    return rows


def device_scaling():
    """Forced host devices: a CPU-only experiment (each child on the CPU)."""
    return [run_child(_DEVICE_RUN, d, env={"JAX_PLATFORMS": "cpu"}) for d in (1, 2, 4)]


def plot(path, batch_rows, device_rows):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax, bx = fig.subplots(1, 2)
    ax.semilogx([r[0] for r in batch_rows], [r[0] / r[2] / 1e6 for r in batch_rows], "o-")
    ax.set(xlabel="poses per call", ylabel="Mposes/s (8 modes)", title="jaxik.ik, float64, 1 device")
    bx.plot([r["devices"] for r in device_rows], [r["n"] / r["run"] / 1e6 for r in device_rows], "o-")
    bx.set(xlabel="forced host devices", ylabel="Mposes/s (8 modes)", title="10^6 poses sharded",
           xticks=[r["devices"] for r in device_rows])
    for a in (ax, bx):
        a.grid(True, alpha=0.3)
        a.set_ylim(bottom=0)
    fig.suptitle(machine()[:90], fontsize=8)
    with atomic_path(path, suffix=".png") as tmp:  # nothing partial if interrupted
        fig.savefig(tmp, dpi=100, format="png")


def load_ik_at(rev):
    return module_at(rev, "_ik")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=positive_int, default=100_000)
    ap.add_argument("--scaling", action="store_true", help="also poses/s against batch size and device count")
    ap.add_argument("--plot", help="with --scaling: write the scaling plot to this PNG")
    ap.add_argument("--rounds", type=positive_int, default=15, help="alternating timing rounds (median reported)")
    ap.add_argument("--against", default=None,
                    help="git revision whose jaxik.ik is timed alongside, at --n poses and at 3000 (padded now)")
    ap.add_argument("--steady-heap", action="store_true",
                    help="keep freed buffers in the process (glibc), so that no timed call page-faults fresh memory")
    add_device_option(ap)
    args = ap.parse_args()
    use_device(args.device)
    if args.plot is not None:
        try:
            output_target(args.plot)
        except ValueError as err:
            ap.error(f"--plot: {err}")
    if args.steady_heap and not steady_heap():
        raise SystemExit("--steady-heap: glibc's mallopt is not available here")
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
    # The floor for any kernel with this output: no trigonometry, only the (n, 8, 3) float64 write.
    floor = jax.jit(lambda x, y, a: jnp.broadcast_to((x + y + a)[:, None, None], (n, 8, 3)) + jnp.arange(3.0))
    variants = {
        "jaxik f64": lambda: jaxik.ik(robot, xj, yj, aj).q,
        "floor: only write (n,8,3) f64": lambda: floor(xj, yj, aj),
        "jaxik f32": lambda: jaxik.ik(robot, x32, y32, a32).q,
        "numpy f64": lambda: ik_numpy(robot, x, y, a)[0],
    }
    if args.against:
        old = load_ik_at(args.against).ik
        k = 3000  # not a bucket size: padded to 3072 and sliced back
        xk, yk, ak = xj[:k], yj[:k], aj[:k]
        variants.update({f"{args.against} f64": lambda: old(robot, xj, yj, aj).q,
                         "jaxik f64, 3000 poses": lambda: jaxik.ik(robot, xk, yk, ak).q,
                         f"{args.against} f64, 3000 poses": lambda: old(robot, xk, yk, ak).q})
        for f in list(variants.values())[-3:]:
            jax.block_until_ready(f())  # compile
    rounds = alternate_rounds(variants, repeat=args.rounds)
    t = {k: statistics.median(v) for k, v in rounds.items()}
    # Timed apart: its two (n, 8, 3) outputs make glibc return memory to the OS, and the
    # next call of any variant then page-faults (see the README's Performance section).
    elbow = alternate({"e": lambda: jaxik.ik(robot, xj, yj, aj, elbow=True), "n": variants["numpy f64"]},
                      repeat=args.rounds)
    t["jaxik f64, elbow=True (scaled)"] = elbow["e"] * t["numpy f64"] / elbow["n"]  # to the first numpy time
    m = min(2000, n)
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
    q32 = np.asarray(s32.q, float)
    d32 = np.abs(np.mod(q32 - q64 + np.pi, 2 * np.pi) - np.pi)[v32 & np.isfinite(q64[..., 0])]
    res32 = np.abs(np.asarray(jaxik.closure_residual(robot, q32, *(
        np.repeat(np.asarray(v)[:, None], 8, 1) for v in (x32, y32, a32)))))[v32].max()
    res64 = np.abs(np.asarray(jaxik.closure_residual(robot, q64, *(np.repeat(v[:, None], 8, 1) for v in (x, y, a)))))
    res64 = res64[np.isfinite(res64)].max()
    print(f"# machine: {machine()}")
    print(f"# {n} poses, all 8 modes, (n, 8, 3) output; reachable share {vn[:, 0].mean():.3f}; "
          f"compile {compile_s:.2f} s (not included); median of {args.rounds} alternating runs"
          + ("; steady heap (no page faults in the timed calls)" if args.steady_heap else ""))
    size = lambda k: 3000 if "3000 poses" in k else n  # noqa: E731
    rows = [(k, f"{v * 1e3:.2f}", f"{size(k) / v / 1e6:.2f}", f"{t['numpy f64'] / v * size(k) / n:.1f}x",
             f"{t['scalar python'] / v * size(k) / n:.0f}x") for k, v in t.items()]
    print(table(rows, ["variant", "ms", "Mposes/s", "vs numpy", "vs scalar"]))
    print("# elbow=True is timed apart, alternating with numpy; its time is scaled by the ratio of the two numpy times")
    print(f"# max |q_jaxik - q_numpy| = {d.max():.2e} rad; max loop residual f64 {res64:.1e}, f32 {res32:.1e}; "
          f"max |q_f32 - q_f64| = {d32.max():.1e} rad")
    per_round = [("jaxik f64 / floor", ratio_rounds(rounds, "jaxik f64", "floor: only write (n,8,3) f64")),
                 ("numpy f64 / jaxik f64", ratio_rounds(rounds, "numpy f64", "jaxik f64")),
                 ("numpy f64 / jaxik f32", ratio_rounds(rounds, "numpy f64", "jaxik f32"))]
    if args.against:
        per_round += [(f"jaxik / {args.against}", ratio_rounds(rounds, "jaxik f64", f"{args.against} f64")),
                      (f"jaxik / {args.against}, 3000 poses",
                       ratio_rounds(rounds, "jaxik f64, 3000 poses", f"{args.against} f64, 3000 poses"))]
    print(f"# ratios within each round, median (min-max) of {args.rounds}: " + "; ".join(
        f"{k} {m:.2f}x ({lo:.2f}-{hi:.2f})" for k, (m, lo, hi) in per_round))
    if args.scaling:
        brows = batch_scaling(robot, rng)
        print("# scaling with batch size, all 8 modes, float64, 1 device")
        print(table([(f"1e{len(str(nb)) - 1}", f"{c:.2f}", f"{tt * 1e3:.3f}", f"{nb / tt / 1e6:.2f}")
                     for nb, c, tt in brows],
                    ["poses", "compile+first s", "run ms", "Mposes/s"]))
        drows = device_scaling()  # on the CPU whatever --device says
        print("# scaling with forced host devices (jax_num_cpu_devices), 10^6 poses sharded, float64")
        print(table([(r["devices"], f"{r['compile']:.2f}", f"{r['run'] * 1e3:.1f}", f"{r['n'] / r['run'] / 1e6:.2f}")
                     for r in drows], ["devices", "compile+first s", "run ms", "Mposes/s"]))
        if args.plot:
            plot(args.plot, brows, drows)
            print(f"# wrote {args.plot}")


if __name__ == "__main__":
    run(main)

"""Position-only IK: jaxik.ik_position(method="optimal") against the paper's approach (SciPy
COBYLA per point, scalar objective) and a NumPy brute-force sweep of 360 orientations.

python benchmarks/position.py [--n 2000] [--n-cobyla 100] [--n-rules 1000000]

The paper's rules (method="crank", "hold") are timed apart, on --n-rules points of the same box.
"""

import argparse
import math
import time

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402
from _common import machine, table  # noqa: E402
from numpy_reference import ik_numpy, position_error_scalar, positioning_error_numpy  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

import jaxik  # noqa: E402


def cobyla_point(robot, x, y, starts=(0.0,)):
    """The paper's optimiser: COBYLA on alpha, objective = least RMS error over modes (inf -> 1e6)."""
    best = (math.inf, math.nan)
    for a0 in starts:
        res = minimize(lambda a: min(position_error_scalar(robot, x, y, float(a[0])), 1e6), [a0], method="COBYLA",
                       options={"rhobeg": 0.5, "tol": 1e-8, "maxiter": 500})
        val = position_error_scalar(robot, x, y, float(res.x[0]))
        if val < best[0]:
            best = (val, float(res.x[0]))
    return best


def brute_numpy(robot, x, y, n_alpha=360):
    al = np.linspace(-np.pi, np.pi, n_alpha, endpoint=False)
    X, A = (v.ravel() for v in np.meshgrid(x, al, indexing="ij"))
    Y = np.repeat(y, n_alpha)
    q, v = ik_numpy(robot, X, Y, A)
    with np.errstate(all="ignore"):
        e = positioning_error_numpy(robot, np.where(v[..., None], q, 0.0), X[:, None], Y[:, None], A[:, None])
    return np.where(v, e, np.inf).reshape(len(x), -1).min(-1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--n-cobyla", type=int, default=100)
    ap.add_argument("--n-rules", type=int, default=1_000_000)
    args = ap.parse_args()
    robot = jaxik.Manipulator.paper()
    rng = np.random.default_rng(2)
    x, y = rng.uniform(-1.2, 2.2, args.n), rng.uniform(-1.2, 2.0, args.n)
    t0 = time.perf_counter()
    jax.block_until_ready(jaxik.ik_position(robot, x, y))
    compile_s = time.perf_counter() - t0
    ours = np.asarray(jaxik.ik_position(robot, x, y).cost)
    t0 = time.perf_counter()
    brute = brute_numpy(robot, x, y)
    t_brute = time.perf_counter() - t0
    # jaxik and COBYLA alternate in rounds (the machine's speed drifts): each round times jaxik on
    # all points and COBYLA on the next slice of its points; each is the median over the rounds.
    m, rounds = args.n_cobyla, 5
    cob, t_opt, t_cob = [], [], []
    for part in np.array_split(np.arange(m), rounds):
        t0 = time.perf_counter()
        jax.block_until_ready(jaxik.ik_position(robot, x, y).cost)
        t_opt.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        cob += [cobyla_point(robot, x[i], y[i])[0] for i in part]
        t_cob.append((time.perf_counter() - t0) / len(part) * args.n)
    cob = np.array(cob)
    ratios = np.array(t_cob) / np.array(t_opt)
    t_opt, t_cob = float(np.median(t_opt)), float(np.median(t_cob))
    per = lambda t: t / args.n * 1e3
    print(f"# machine: {machine()}")
    print(f"# {args.n} points; optimal compile {compile_s:.1f} s (not included); COBYLA timed on {m} points; "
          f"{rounds} alternating rounds, COBYLA/jaxik per round: {', '.join(f'{r:.0f}x' for r in ratios)}")
    print(table([("jaxik optimal", f"{per(t_opt):.4f}", "1x"),
                 ("numpy brute force, 360 alphas", f"{per(t_brute):.4f}", f"{t_brute / t_opt:.1f}x"),
                 ("scipy COBYLA per point (paper)", f"{per(t_cob):.3f}", f"{t_cob / t_opt:.0f}x")],
                ["method", "ms per point", "time vs optimal"]))
    share = lambda a, b, fin: (np.mean(a[fin] < b[fin] * (1 - 1e-9)), np.mean(np.abs(a[fin] - b[fin]) <= 1e-9 * b[fin]),
                               np.mean(a[fin] > b[fin] * (1 + 1e-9)))
    fin = np.isfinite(brute)
    better, equal, worse = share(ours, brute, fin)
    print(f"# vs 360-step brute force ({fin.sum()} reachable points): ours better {better:.1%}, equal {equal:.1%}, "
          f"worse {worse:.1%}; median relative gain {np.median((brute[fin] - ours[fin]) / brute[fin]):.2e}")
    fin_c = np.isfinite(ours[:m]) & (cob < 1e6)
    b2, e2, w2 = share(ours[:m], cob, fin_c)
    missed = np.sum(np.isfinite(ours[:m]) & ~(cob < 1e6))
    print(f"# vs COBYLA ({fin_c.sum()} points both found): ours better {b2:.1%}, equal {e2:.1%}, worse {w2:.1%}; "
          f"COBYLA found no configuration on {missed} reachable points")
    rules(robot, rng, args.n_rules)


def rules(robot, rng, n):
    """The paper's rules on n points: compile apart, then the best of 3 runs."""
    x, y = rng.uniform(-1.2, 2.2, n), rng.uniform(-1.2, 2.0, n)
    rows = []
    for name, kw in [("crank rule, rms", dict(method="crank")),
                     ("hold rule (q1 = 0.9), rms", dict(method="hold", q1=0.9)),
                     ("crank rule, cond", dict(method="crank", criterion="cond"))]:
        t0 = time.perf_counter()
        jax.block_until_ready(jaxik.ik_position(robot, x[:512], y[:512], **kw))
        compile_s = time.perf_counter() - t0
        ts = []
        for _ in range(3):
            t0 = time.perf_counter()
            sol = jax.block_until_ready(jaxik.ik_position(robot, x, y, **kw))
            ts.append(time.perf_counter() - t0)
        t = min(ts)
        rows.append((name, f"{t / n * 1e6:.2f}", f"{n / t / 1e6:.2f}", f"{np.mean(np.asarray(sol.valid)):.1%}",
                     f"{compile_s:.1f}"))
    print(f"# the paper's rules, {n} points")
    print(table(rows, ["method", "us per point", "Mpoints/s", "valid", "compile + first s"]))


if __name__ == "__main__":
    main()

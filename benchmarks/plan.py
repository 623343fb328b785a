"""plan_path on the paper robot: the time of a plan after compile, per case.

python benchmarks/plan.py [--rounds 3] [--lattice 40 40 36] [--samples 200]

Cases (mode 0 of jaxik.Manipulator.paper()): a detour around the island of det A < 0 at
alpha = 0.3 (the straight line crosses type II), the same with a type-II margin, and a move
that turns the platform by about 100 degrees. The first call (compiling) is reported apart; then
the median and range of ``--rounds`` calls. Each path is checked (status found, det A of the
start's sign at every sample, the margin held) before the times are printed.
"""

import argparse
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402
from _common import machine, positive_int, table  # noqa: E402

import jaxik  # noqa: E402

CASES = {
    "detour, margin 0": ((0.1, 0.45, 0.3), (1.1, 0.45, 0.3), 0.0),
    "detour, margin 0.03": ((0.1, 0.45, 0.3), (1.1, 0.45, 0.3), 0.03),
    "turn by 1.75 rad (straight)": ((0.3, 0.9, 0.3), (0.9, 0.8, -1.45), 0.02),
    "detour and turn by 0.8 rad": ((0.1, 0.45, 0.3), (1.1, 0.3, -0.5), 0.02),
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=positive_int, default=3)
    ap.add_argument("--lattice", type=positive_int, nargs=3, default=[40, 40, 36])
    ap.add_argument("--samples", type=positive_int, default=200)
    args = ap.parse_args()
    robot = jaxik.Manipulator.paper()
    n = tuple(args.lattice)
    print(machine())
    print(f"plan_path, paper robot, mode 0, lattice {n[0]}x{n[1]}x{n[2]}, {args.samples} samples")
    rows = []
    for name, (start, goal, margin) in CASES.items():
        run = lambda s=start, g=goal, m=margin: jaxik.plan_path(robot, s, g, 0, margin=m, n=n, samples=args.samples)
        t0 = time.perf_counter()
        res = run()
        first = time.perf_counter() - t0
        assert res.status == jaxik.PlanStatus.FOUND, res.message
        det = jaxik.singularity(robot, res.path.q, *np.asarray(res.poses).T).det_a
        assert np.all(np.asarray(det) > 0) and np.all(np.asarray(res.margin) >= margin)
        times = []
        for _ in range(args.rounds):
            t0 = time.perf_counter()
            jax.block_until_ready(run().poses)
            times.append(time.perf_counter() - t0)
        kind = "smoothed" if bool(res.smoothed) else "straight" if "straight" in res.message else "polyline"
        rows.append([name, kind, f"{float(res.length):.4f}",
                     f"{float(np.min(res.margin)):.4f}", f"{first:.1f}", f"{statistics.median(times):.2f}",
                     f"{min(times):.2f}-{max(times):.2f}"])
    print(table(rows, ["case", "path", "length", "least margin", "first call s", "after compile s", "range s"]))


if __name__ == "__main__":
    main()

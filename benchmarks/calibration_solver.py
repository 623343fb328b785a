"""calibrate's Levenberg-Marquardt against optimistix.LevenbergMarquardt on the same residuals.

python benchmarks/calibration_solver.py [--measurements 200]

Both minimise the loop-closure residuals of :func:`jaxik.calibrate` (21 parameters, the
benchmark's noisy measurements of a perturbed paper robot) from the same start, jitted, in
one process, timed alternately after compilation. Prints the machine, both times, their
ratio, the steps taken and the agreement of the estimates.
"""

import argparse

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import lineax as lx  # noqa: E402
import numpy as np  # noqa: E402
import optimistix as optx  # noqa: E402
from _common import alternate, block, calibration_measurements, machine, table  # noqa: E402

import jaxik  # noqa: E402
from jaxik import _calibration as C  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--measurements", type=int, default=200)
    args = ap.parse_args()
    robot = jaxik.Manipulator.paper()
    q, P = calibration_measurements(robot, args.measurements, np.random.default_rng(3))
    groups = tuple(C.PARAMETERS)
    qj, Pj, off = jnp.asarray(q), jnp.asarray(P), jnp.zeros(3)
    xtol = C.calibration_xtol(np.float64)

    def residual(theta, _):
        r, o, _a = C._unpack(theta, robot, off, groups, None)
        return C.loop_residuals(r, qj + o, Pj[:, 0], Pj[:, 1], Pj[:, 2]).ravel()

    ours = jax.jit(lambda: C._levenberg_marquardt(robot, off, qj, Pj, None, groups, 50, xtol, None))
    solver = optx.LevenbergMarquardt(rtol=xtol, atol=xtol, linear_solver=lx.Normal(lx.Cholesky()))
    theta0 = C._pack(robot, off, None, groups, None)
    def solve():
        sol = optx.least_squares(residual, solver, theta0, max_steps=50, throw=False)
        return sol.value, sol.stats["num_steps"]

    theirs = jax.jit(solve)
    a, b = block(ours()), block(theirs())
    est_a = C._pack(a[0], a[1], None, groups, None)
    agree = float(jnp.max(jnp.abs(est_a - b[0])))
    rms = lambda th: float(jnp.sqrt(jnp.mean(residual(th, None) ** 2)))
    t = alternate({"jaxik LM": lambda: ours()[0].crank, "optimistix LM": lambda: theirs()[0]}, repeat=7)
    rows = [("jaxik (hand-written LM)", f"{t['jaxik LM'] * 1e3:.2f} ms", int(a[5]), f"{rms(est_a):.3e}"),
            ("optimistix.LevenbergMarquardt (normal Cholesky)", f"{t['optimistix LM'] * 1e3:.2f} ms", int(b[1]),
             f"{rms(b[0]):.3e}")]
    print(f"# machine: {machine()}")
    print(f"# {args.measurements} measurements, 21 parameters, same start and residuals; median of alternating runs")
    print(table(rows, ["solver", "time", "steps", "rms residual"]))
    print(f"# optimistix / jaxik time: {t['optimistix LM'] / t['jaxik LM']:.2f}; estimates agree to {agree:.1e}")


if __name__ == "__main__":
    main()

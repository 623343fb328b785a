"""Trajectories and calibration: jaxik against NumPy versions of the same math and SciPy.

python benchmarks/trajectory.py [--paths 100] [--samples 1000] [--measurements 200]

- ik_path with joint rates and accelerations against the same formulas in NumPy
  (numpy_reference.path_rates_numpy, derived by hand);
- fk_path (continuation) against a NumPy Newton continuation vectorised over the paths;
- calibrate (21 parameters) against scipy.optimize.least_squares on NumPy residuals, with
  its default finite-difference Jacobian and the same start.
Each result is checked against its baseline before the times are printed.
"""

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402
from _common import alternate, calibration_measurements, machine, table  # noqa: E402
from numpy_reference import closure_residuals_numpy, fk_path_numpy, path_rates_numpy  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

import jaxik  # noqa: E402


def circles(n_paths, n_samples, rng):
    """n_paths circles of random centre near the base centroid with turning platforms: (P, T, 3) x 3."""
    t = np.linspace(0, 2 * np.pi, n_samples)
    c = np.array([0.5, 0.3]) + rng.uniform(-0.05, 0.05, (n_paths, 1, 2))
    r, w = 0.12, 0.3
    pose = np.concatenate([c + r * np.stack([np.cos(t), np.sin(t)], -1), w * np.sin(2 * t)[None, :, None]
                           + np.zeros((n_paths, 1, 1))], -1)
    dot = np.concatenate([r * np.stack([-np.sin(t), np.cos(t)], -1) + 0 * c, 2 * w * np.cos(2 * t)[None, :, None]
                          + np.zeros((n_paths, 1, 1))], -1)
    ddot = np.concatenate([-r * np.stack([np.cos(t), np.sin(t)], -1) + 0 * c, -4 * w * np.sin(2 * t)[None, :, None]
                           + np.zeros((n_paths, 1, 1))], -1)
    return pose, dot, ddot


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--paths", type=int, default=100)
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--measurements", type=int, default=200)
    args = ap.parse_args()
    robot = jaxik.Manipulator.paper()
    rng = np.random.default_rng(0)
    mode = 1
    pose, dot, ddot = circles(args.paths, args.samples, rng)
    flat = [v.reshape(-1, 3) for v in (pose, dot, ddot)]
    rows = []

    # ik_path with rates.
    t0 = time.perf_counter()
    jp = jax.block_until_ready(jaxik.ik_path(robot, pose, mode, dot, ddot))
    c_ik = time.perf_counter() - t0
    q, valid, qd, qdd = path_rates_numpy(robot, *flat, mode)
    assert np.array_equal(np.asarray(jp.valid).ravel(), valid) and valid.all()
    dq = np.abs(np.mod(np.asarray(jp.q).reshape(-1, 3) - q + np.pi, 2 * np.pi) - np.pi).max()
    e1 = np.abs(np.asarray(jp.q_dot).reshape(-1, 3) - qd).max() / np.abs(qd).max()
    e2 = np.abs(np.asarray(jp.q_ddot).reshape(-1, 3) - qdd).max() / np.abs(qdd).max()
    assert dq < 1e-12 and e1 < 1e-11 and e2 < 1e-10, (dq, e1, e2)
    t = alternate({"jaxik": lambda: jaxik.ik_path(robot, pose, mode, dot, ddot).q_ddot,
                   "numpy": lambda: path_rates_numpy(robot, *flat, mode)[3]}, repeat=7)
    n = pose.shape[0] * pose.shape[1]
    rows.append(("ik_path, q + q' + q''", f"{n:.0e} samples", f"{t['jaxik'] * 1e3:.2f} ms", f"{c_ik:.2f} s",
                 f"{t['numpy'] * 1e3:.1f} ms (NumPy, same formulas)", f"{t['numpy'] / t['jaxik']:.1f}x"))

    # fk_path.
    qj = jp.q
    t0 = time.perf_counter()
    pp = jax.block_until_ready(jaxik.fk_path(robot, qj, pose[:, 0]))
    c_fk = time.perf_counter() - t0
    ref = fk_path_numpy(robot, np.asarray(qj).swapaxes(0, 1), pose[:, 0]).swapaxes(0, 1)
    assert np.asarray(pp.converged).all()
    d_fk = max(np.abs(np.asarray(pp.pose) - pose).max(), np.abs(ref - pose).max())
    assert d_fk < 1e-11, d_fk
    t = alternate({"jaxik": lambda: jaxik.fk_path(robot, qj, pose[:, 0]).pose,
                   "numpy": lambda: fk_path_numpy(robot, np.asarray(qj).swapaxes(0, 1), pose[:, 0])}, repeat=5)
    rows.append(("fk_path (continuation)", f"{args.paths} x {args.samples}", f"{t['jaxik'] * 1e3:.2f} ms",
                 f"{c_fk:.2f} s", f"{t['numpy'] * 1e3:.1f} ms (NumPy Newton, loop over T)",
                 f"{t['numpy'] / t['jaxik']:.1f}x"))

    # calibrate.
    m = args.measurements
    qm, Pm = calibration_measurements(robot, m, rng)
    t0 = time.perf_counter()
    cal = jaxik.calibrate(robot, qm, Pm)
    c_cal = time.perf_counter() - t0
    groups = ("base", "crank", "coupler", "platform")
    theta0 = np.concatenate([np.ravel(getattr(robot, g)) for g in groups] + [np.zeros(3)])
    ls = least_squares(closure_residuals_numpy, theta0, args=(qm, Pm))
    est = np.concatenate([np.ravel(getattr(cal.robot, g)) for g in ("base", "crank", "coupler", "platform")]
                         + [np.asarray(cal.offsets)])
    std = np.concatenate([np.ravel(cal.std[g]) for g in ("base", "crank", "coupler", "platform", "offsets")])
    d_cal = np.abs(est - ls.x).max() / std.min()
    assert cal.converged and d_cal < 0.01, d_cal
    t = alternate({"jaxik": lambda: jaxik.calibrate(robot, qm, Pm).rms,
                   "scipy": lambda: least_squares(closure_residuals_numpy, theta0, args=(qm, Pm)).x}, repeat=5)
    rows.append((f"calibrate (21 parameters, {cal.iterations} LM steps)", f"{m} measurements",
                 f"{t['jaxik'] * 1e3:.2f} ms", f"{c_cal:.2f} s",
                 f"{t['scipy'] * 1e3:.1f} ms (SciPy least_squares, {ls.nfev} + {ls.njev} x 21 evaluations)",
                 f"{t['scipy'] / t['jaxik']:.1f}x"))

    print(f"# machine: {machine()}")
    print(f"# paths: circles of radius 0.12 with the platform turning by +-0.3 rad, mode {mode}; "
          f"median of alternating runs, compile apart")
    print(table(rows, ["what", "size", "jaxik", "compile + first", "baseline", "ratio"]))
    print(f"# agreement: ik_path q {dq:.1e} rad, q' {e1:.1e}, q'' {e2:.1e} (relative); fk_path pose {d_fk:.1e}; "
          f"calibrate vs SciPy {d_cal:.1e} standard deviations; rms residual {float(cal.rms):.2e}")


if __name__ == "__main__":
    main()

"""singularity_free_radius for many poses against a vectorised NumPy brute-force polar scan of
the same answer (tests/free_radius_reference.py: rays from the centre, the first failure of each
kind bisected, the best directions refined), in the same process.

The scan costs up to seconds per pose, so it runs on a subset (``--n-scan``) and the ratio is
per pose; the answers are checked against each other on that subset first.

    python benchmarks/free_radius.py [--n 100000] [--n-scan 8] [--rounds 3] [--limits]
"""

import argparse
import sys
import time
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _common import add_device_option, machine, positive_int, run, use_device  # noqa: E402
from free_radius_reference import Reference, geometry_of  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=positive_int, default=100_000, help="poses for jaxik")
    ap.add_argument("--n-scan", type=positive_int, default=8, help="poses for the NumPy scan")
    ap.add_argument("--rounds", type=positive_int, default=3)
    ap.add_argument("--limits", action="store_true", help="a robot with joint, elbow and platform joint limits")
    add_device_option(ap)
    args = ap.parse_args()
    use_device(args.device)
    jax.config.update("jax_enable_x64", True)
    import jaxik

    robot = jaxik.Manipulator.paper()
    if args.limits:
        robot = robot.replace(joint_limits=[[-2.5, 1.5]] * 3, elbow_limits=[[0.2, 2.9]] * 3,
                              platform_joint_limits=[[-2.8, 2.8]] * 3)
    mode = 0
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0.1, 0.9, args.n), rng.uniform(0.05, 0.8, args.n)
    alpha = rng.uniform(-0.5, 0.5, args.n)
    print(machine())
    t0 = time.perf_counter()
    fr = jaxik.singularity_free_radius(robot, x, y, alpha, mode)
    fr.radius.block_until_ready()
    print(f"compile + first call: {time.perf_counter() - t0:.1f} s")
    times = []
    for _ in range(args.rounds):
        t0 = time.perf_counter()
        jaxik.singularity_free_radius(robot, x, y, alpha, mode).radius.block_until_ready()
        times.append(time.perf_counter() - t0)
    t_jax = float(np.median(times))
    r = np.asarray(fr.radius)
    print(f"jaxik: {args.n} poses, median {t_jax:.3f} s ({1e6 * t_jax / args.n:.1f} us/pose); "
          f"{np.mean(r > 0):.0%} with a positive radius")
    ref = Reference(geometry_of(robot), jaxik.MODES[mode])
    idx = np.flatnonzero(r > 0)[:args.n_scan]
    t0 = time.perf_counter()
    scan = np.array([ref.radius(np.array([x[i], y[i]]), alpha[i])[0] for i in idx])
    t_scan = (time.perf_counter() - t0) / max(len(idx), 1)
    t0 = time.perf_counter()
    rays = 2 * np.pi * np.arange(720) / 720
    coarse = np.array([ref.first_failure(np.array([x[i], y[i]]), alpha[i], rays, 4.0, 200)[0].min() for i in idx])
    t_coarse = (time.perf_counter() - t0) / max(len(idx), 1)
    err = np.max(np.abs(r[idx] - scan) / scan)
    err_coarse = np.max(np.abs(coarse - scan) / scan)
    per_pose = t_jax / args.n
    print(f"NumPy scan, refined: {t_scan:.2f} s/pose, largest relative difference from jaxik {err:.1e}")
    print(f"NumPy scan, 720 rays without refinement: {t_coarse:.2f} s/pose, its own error {err_coarse:.1e}")
    print("| quantity | value |\n|---|---|")
    print(f"| jaxik, {args.n} poses | {t_jax:.3f} s ({1e6 * per_pose:.1f} us/pose) |")
    print(f"| NumPy refined scan | {t_scan:.2f} s/pose ({len(idx)} poses) |")
    print(f"| NumPy 720-ray scan | {t_coarse:.2f} s/pose |")
    print(f"| jaxik vs refined scan | {t_scan / per_pose:.3g}x |")
    print(f"| jaxik vs 720-ray scan | {t_coarse / per_pose:.3g}x |")


if __name__ == "__main__":
    run(main)

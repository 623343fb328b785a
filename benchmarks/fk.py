"""Direct kinematics throughput: jaxik.fk (batched, all assembly modes) against NumPy:
the same eliminant's sextic solved with numpy.roots point by point, then Newton-polished.

python benchmarks/fk.py [--n 20000]
"""

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import jaxik  # noqa: E402
from _common import machine, table, timeit  # noqa: E402


def fk_numpy_one(robot, q):
    B, p, l1, l2 = (np.asarray(v) for v in (robot.base, robot.platform, robot.crank, robot.coupler))
    A = B + l1[:, None] * np.stack([np.cos(q), np.sin(q)], -1)
    e, g = p[1:] - p[0], A[1:] - A[0]
    al = 2 * np.pi * np.arange(8) / 8
    c, s = np.cos(al), np.sin(al)
    Re = np.stack([c[:, None] * e[:, 0] - s[:, None] * e[:, 1], s[:, None] * e[:, 0] + c[:, None] * e[:, 1]], -1)
    M = 2 * (Re - g)
    b = l2[1:] ** 2 - l2[0] ** 2 - np.sum(e * e, -1) - np.sum(g * g, -1) + 2 * np.sum(g * Re, -1)
    det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    nx = M[:, 1, 1] * b[:, 0] - M[:, 0, 1] * b[:, 1]
    ny = -M[:, 1, 0] * b[:, 0] + M[:, 0, 0] * b[:, 1]
    F = nx ** 2 + ny ** 2 - l2[0] ** 2 * det ** 2
    f = np.fft.fft(F) / 8
    coef = np.array([f[-3], f[-2], f[-1], f[0], f[1], f[2], f[3]])   # ascending powers of z
    z = np.roots(coef[::-1])
    sols = []
    for zz in z[np.abs(np.abs(z) - 1) < 0.05]:
        a = np.angle(zz)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        Mm = 2 * (np.stack([R @ e[0], R @ e[1]]) - g)
        bb = l2[1:] ** 2 - l2[0] ** 2 - np.sum(e * e, -1) - np.sum(g * g, -1) + 2 * np.array([g[0] @ R @ e[0], g[1] @ R @ e[1]])
        u = np.linalg.solve(Mm, bb)
        S = A[0] + u - R @ p[0]
        sols.append((S[0], S[1], a))
    return sols


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20000)
    args = ap.parse_args()
    robot = jaxik.Manipulator.paper()
    rng = np.random.default_rng(1)
    n = args.n
    pose = np.stack([rng.uniform(0, 1, n), rng.uniform(0, 0.8, n), rng.uniform(-np.pi, np.pi, n)], -1)
    sol = jaxik.ik(robot, pose[:, 0], pose[:, 1], pose[:, 2], mode=0)
    q = np.asarray(sol.q)[np.asarray(sol.valid)]
    q = np.concatenate([q, rng.uniform(-np.pi, np.pi, (n - len(q), 3))])  # fill with random joint vectors
    t0 = time.perf_counter()
    jax.block_until_ready(jaxik.fk(robot, q))
    compile_s = time.perf_counter() - t0
    t_jax = timeit(lambda: jaxik.fk(robot, q).pose, repeat=3)
    m = 1000
    t0 = time.perf_counter()
    counts = [len(fk_numpy_one(robot, q[i])) for i in range(m)]
    t_np = (time.perf_counter() - t0) / m * n
    dk = jaxik.fk(robot, q[:m])
    agree = np.mean(np.asarray(dk.valid).sum(-1) == np.array(counts))
    print(f"# machine: {machine()}")
    print(f"# {n} joint vectors (IK of random poses + random); compile {compile_s:.1f} s (not included)")
    print(table([("jaxik.fk (batched, jit)", f"{t_jax:.3f}", f"{n / t_jax:.0f}", "1.0x"),
                 ("numpy.roots per point", f"{t_np:.3f}", f"{n / t_np:.0f}", f"{t_jax / t_np:.3f}x")],
                ["method", "seconds", "solves/s", "time ratio"]))
    print(f"# speed-up {t_np / t_jax:.1f}x; same number of assembly modes on {agree:.1%} of {m} points "
          f"(numpy without polishing or residual check)")


if __name__ == "__main__":
    main()

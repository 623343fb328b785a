"""Direct kinematics throughput: jaxik.fk (batched, all assembly modes) against two NumPy
versions of the same eliminant's sextic: all companion matrices' eigenvalues in one batched
numpy.linalg.eigvals call, and numpy.roots point by point. Neither NumPy version polishes the
roots or checks residuals (jaxik does both, and sorts and de-duplicates the modes).

python benchmarks/fk.py [--n 20000] [--rounds 5] [--against REV] [--device gpu]

--against REV also times jaxik.fk as of git revision REV (its jaxik/_fk.py loaded as a module
of this jaxik, in this process), alternating with the current one, and prints the ratio.
"""

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402
from _common import add_device_option, alternate, machine, module_at, run, table, use_device  # noqa: E402

import jaxik  # noqa: E402

_SAMPLES = 2 * np.pi * np.arange(8) / 8


def _geometry(robot, q):
    """Elbows A (n, 3, 2), e_i = p_i - p_1 (2, 2), g_i = A_i - A_1 (n, 2, 2)."""
    B, p, l1 = (np.asarray(v) for v in (robot.base, robot.platform, robot.crank))
    A = B + l1[:, None] * np.stack([np.cos(q), np.sin(q)], -1)
    return A, p[1:] - p[0], A[..., 1:, :] - A[..., :1, :]


def _linear(robot, e, g, c, s):
    """M (n, m, 2, 2) and b (n, m, 2) of the two linear equations at cos/sin c, s (n, m)."""
    l2 = np.asarray(robot.coupler)
    Re = np.stack([c[..., None] * e[:, 0] - s[..., None] * e[:, 1],
                   s[..., None] * e[:, 0] + c[..., None] * e[:, 1]], -1)
    M = 2 * (Re - g[:, None])
    b = l2[1:] ** 2 - l2[0] ** 2 - np.sum(e * e, -1) - np.sum(g * g, -1)[:, None] + 2 * np.sum(g[:, None] * Re, -1)
    return M, b


def _coefficients(robot, e, g):
    """Ascending coefficients (n, 7) of z^3 F(z) from 8 samples of the eliminant."""
    l2 = np.asarray(robot.coupler)
    n = g.shape[0]
    M, b = _linear(robot, e, g, np.broadcast_to(np.cos(_SAMPLES), (n, 8)), np.broadcast_to(np.sin(_SAMPLES), (n, 8)))
    det = M[..., 0, 0] * M[..., 1, 1] - M[..., 0, 1] * M[..., 1, 0]
    nx = M[..., 1, 1] * b[..., 0] - M[..., 0, 1] * b[..., 1]
    ny = -M[..., 1, 0] * b[..., 0] + M[..., 0, 0] * b[..., 1]
    f = np.fft.fft(nx ** 2 + ny ** 2 - l2[0] ** 2 * det ** 2, axis=-1) / 8
    return f[:, [-3, -2, -1, 0, 1, 2, 3]]


def _poses(robot, A, e, g, z):
    """(x, y, alpha) (n, k, 3) of roots z (n, k) by Cramer's rule on the linear equations."""
    p = np.asarray(robot.platform)
    a = np.angle(z)
    c, s = np.cos(a), np.sin(a)
    M, b = _linear(robot, e, g, c, s)
    det = M[..., 0, 0] * M[..., 1, 1] - M[..., 0, 1] * M[..., 1, 0]
    ux = (M[..., 1, 1] * b[..., 0] - M[..., 0, 1] * b[..., 1]) / det
    uy = (M[..., 0, 0] * b[..., 1] - M[..., 1, 0] * b[..., 0]) / det
    x = A[:, None, 0, 0] + ux - (c * p[0, 0] - s * p[0, 1])
    y = A[:, None, 0, 1] + uy - (s * p[0, 0] + c * p[0, 1])
    return np.stack([x, y, a], -1)


def fk_numpy_batched(robot, q):
    """Every real assembly mode of q (n, 3): poses (n, 6, 3) and near (n, 6), the roots within
    0.05 of the unit circle (the same test as jaxik's before polishing)."""
    A, e, g = _geometry(robot, q)
    coef = _coefficients(robot, e, g)
    comp = np.zeros((len(q), 6, 6), complex)
    comp[:, 0, :] = -coef[:, 5::-1] / coef[:, 6:]
    comp[:, np.arange(1, 6), np.arange(5)] = 1
    z = np.linalg.eigvals(comp)
    with np.errstate(divide="ignore", invalid="ignore"):
        return _poses(robot, A, e, g, z), np.abs(np.abs(z) - 1) < 0.05


def fk_numpy_one(robot, q):
    """The same for one joint vector (3,), with numpy.roots: a list of poses."""
    A, e, g = _geometry(robot, q[None])
    z = np.roots(_coefficients(robot, e, g)[0, ::-1])
    z = z[np.abs(np.abs(z) - 1) < 0.05]
    return list(_poses(robot, A, e, g, z[None])[0])


def track_numpy(robot, q, guess, iters=8):
    """Newton on the three closure equations from guess (n, 3), batched np.linalg.solve."""
    A, _, _ = _geometry(robot, q)
    p, l2 = np.asarray(robot.platform), np.asarray(robot.coupler)
    pose = np.array(guess, float)
    for _ in range(iters):
        c, s = np.cos(pose[:, 2:]), np.sin(pose[:, 2:])
        rx, ry = c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]             # (n, 3) per leg
        dx, dy = pose[:, :1] + rx - A[..., 0], pose[:, 1:2] + ry - A[..., 1]
        J = 2 * np.stack([dx, dy, rx * dy - ry * dx], -1)                        # (n, 3 legs, 3)
        pose = pose - np.linalg.solve(J, (dx * dx + dy * dy - l2 ** 2)[..., None])[..., 0]
    return pose


def load_fk_at(rev):
    return module_at(rev, "_fk")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--against", default=None, help="git revision whose jaxik.fk is timed alongside")
    add_device_option(ap)
    args = ap.parse_args()
    use_device(args.device)
    robot = jaxik.Manipulator.paper()
    rng = np.random.default_rng(1)
    n = args.n
    pose = np.stack([rng.uniform(0, 1, n), rng.uniform(0, 0.8, n), rng.uniform(-np.pi, np.pi, n)], -1)
    sol = jaxik.ik(robot, pose[:, 0], pose[:, 1], pose[:, 2], mode=0)
    q = np.asarray(sol.q)[np.asarray(sol.valid)]
    q = np.concatenate([q, rng.uniform(-np.pi, np.pi, (n - len(q), 3))])  # fill with random joint vectors
    qj = jax.device_put(q)
    t0 = time.perf_counter()
    dk = jax.block_until_ready(jaxik.fk(robot, qj))
    compile_s = time.perf_counter() - t0
    m = min(1000, n)
    per_point = lambda: [fk_numpy_one(robot, q[i]) for i in range(m)]
    t = alternate({"jaxik": lambda: jaxik.fk(robot, qj).pose, "batched": lambda: fk_numpy_batched(robot, q),
                   "roots": per_point}, repeat=args.rounds)
    t["roots"] *= n / m
    # Agreement in the number of modes (NumPy counts every root near the unit circle).
    np_pose, near = fk_numpy_batched(robot, q)
    valid = np.asarray(dk.valid)
    counts_np = near.sum(-1)
    agree = np.mean(valid.sum(-1) == counts_np)
    rows = [("jaxik.fk (batched, jit)", f"{t['jaxik']:.3f}", f"{n / t['jaxik']:.0f}", "1x"),
            ("numpy.linalg.eigvals, batched companion", f"{t['batched']:.3f}", f"{n / t['batched']:.0f}",
             f"{t['batched'] / t['jaxik']:.1f}x"),
            (f"numpy.roots per point (on {m}, scaled)", f"{t['roots']:.3f}", f"{n / t['roots']:.0f}",
             f"{t['roots'] / t['jaxik']:.1f}x")]
    print(f"# machine: {machine()}")
    print(f"# {n} joint vectors (IK of random poses + random), {args.rounds} alternating rounds, medians; "
          f"compile {compile_s:.1f} s (not included)")
    print(table(rows, ["method", "seconds", "solves/s", "time vs jaxik"]))
    print(f"# same number of assembly modes as NumPy's roots near the unit circle on {agree:.2%} of {n} points "
          f"(NumPy without polishing or residual check)")
    if args.against:
        old = load_fk_at(args.against)
        dk_old = jax.block_until_ready(old.fk(robot, qj))
        same = np.array_equal(np.asarray(dk_old.valid), valid)
        d = np.nanmax(np.abs(np.where(valid[..., None], np.asarray(dk.pose) - np.asarray(dk_old.pose), 0)))
        ratios = []
        for _ in range(3):  # alternating rounds, each a median of args.rounds calls
            t = alternate({"new": lambda: jaxik.fk(robot, qj).pose, "old": lambda: old.fk(robot, qj).pose},
                          repeat=args.rounds)
            ratios.append(t["new"] / t["old"])
        print(f"# jaxik.fk against {args.against}: time ratio new / old {np.median(ratios):.3f} "
              f"(3 alternating sets: {', '.join(f'{r:.3f}' for r in ratios)}); same valid masks: {same}, "
              f"poses within {d:.1e}; modes {int(valid.sum())} new, {int(np.asarray(dk_old.valid).sum())} old")
    # Tracking: Newton from a nearby pose (the reachable IK poses, perturbed), 8 steps each.
    k = int(np.sum(np.asarray(sol.valid)))
    guess = pose[np.asarray(sol.valid)] + rng.normal(0, 0.01, (k, 3))
    qk, gk = jax.device_put(q[:k]), jax.device_put(guess)
    tracked = jaxik.fk_track(robot, qk, gk)
    err = np.abs(track_numpy(robot, q[:k], guess) - np.asarray(tracked.pose))
    err[:, 2] = np.abs(np.remainder(err[:, 2] + np.pi, 2 * np.pi) - np.pi)  # alpha modulo 2 pi
    t = alternate({"jaxik": lambda: jaxik.fk_track(robot, qk, gk).pose,
                   "numpy": lambda: track_numpy(robot, q[:k], guess)}, repeat=args.rounds)
    print(table([("jaxik.fk_track (8 Newton steps, residual check)", f"{t['jaxik']:.4f}",
                  f"{k / t['jaxik']:.0f}", "1x"),
                 ("NumPy Newton, batched np.linalg.solve (8 steps)", f"{t['numpy']:.4f}", f"{k / t['numpy']:.0f}",
                  f"{t['numpy'] / t['jaxik']:.1f}x")], ["tracking", "seconds", "solves/s", "time vs jaxik"]))
    print(f"# {k} joint vectors, guesses 0.01 from the pose; {np.mean(np.asarray(tracked.converged)):.2%} converged, "
          f"NumPy's poses within {np.nanmax(err):.1e} of jaxik's")


if __name__ == "__main__":
    run(main)

"""Design optimisation: jaxik's batched gradient multi-start (jaxik.design.optimize) against
SciPy differential_evolution calling the same jitted objective (vectorised: one jitted call
per population), and against differential_evolution on a grid-counted objective (the
workspace volume counted on an (x, y, alpha) grid of IK validity, as the literature does).

python benchmarks/design.py [--quick]

Objective: the (x, y, alpha) workspace volume over alpha in [pi/6 - pi/4, pi/6 + pi/4]
(jaxik.orientation_volume, 8 x 4 Gauss-Legendre nodes) of the paper's layout with the
platform radius fixed at 0.3 and a link budget l1_i + l2_i = 2 per leg. Families:
  2 parameters: base side s in [0.2, 1.5], crank fraction f in [0.2, 0.8] (l1 = 2 f);
  4 parameters: s and one crank fraction per leg;
  15 parameters: a crank fraction per leg, base points within +-0.3 and platform points
  within +-0.15 of the nominal layout.
Reported: wall time and objective evaluations until the best value is within 0.5% (and
1e-6) of the best any method finds (gradient evaluations are value and gradient together;
their cost relative to a value is printed; the gradient's time to a target is its whole
run's time scaled by the share of steps taken, DE's is measured at the population that
first reaches it; compilation excluded for both), and the final optimum.
"""

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _common import machine, table  # noqa: E402
from scipy.optimize import differential_evolution  # noqa: E402

import jaxik  # noqa: E402

M = jaxik.Manipulator
ALPHA = (np.pi / 6 - np.pi / 4, np.pi / 6 + np.pi / 4)
PLATFORM = 0.3


def family2(theta):
    return M.symmetric(base_side=theta[0], crank=2 * theta[1], coupler=2 * (1 - theta[1]), platform_radius=PLATFORM)


def family4(theta):
    f = theta[1:4]
    return M.symmetric(base_side=theta[0], crank=2 * f, coupler=2 * (1 - f), platform_radius=PLATFORM)


_NOMINAL = M.symmetric(base_side=1.0, platform_radius=PLATFORM)


def family15(theta):
    """Free geometry: base points within +-0.3 and platform points within +-0.15 of the
    nominal layout (theta[3:9], theta[9:15]) and a crank fraction per leg (theta[0:3])."""
    f = theta[0:3]
    base = jnp.asarray(_NOMINAL.base) + theta[3:9].reshape(3, 2)
    platform = jnp.asarray(_NOMINAL.platform) + theta[9:15].reshape(3, 2)
    return M(base, 2 * f, 2 * (1 - f), platform)


def volume(robot):
    return jaxik.orientation_volume(robot, alpha_range=ALPHA, panels=8)


def grid_volume_fn(family, n_xy=48, n_alpha=8):
    """The volume counted on a cell-centred (x, y, alpha) grid with jaxik.ik validity."""
    x = jaxik.grid_axis(-2.3, 3.8, n_xy)
    y = jaxik.grid_axis(-2.3, 3.6, n_xy)
    a = jaxik.grid_axis(ALPHA[0], ALPHA[1], n_alpha)
    cell = (6.1 / n_xy) * (5.9 / n_xy) * ((ALPHA[1] - ALPHA[0]) / n_alpha)
    X, Y, A = (jnp.asarray(v) for v in np.meshgrid(x, y, a, indexing="ij"))

    def fn(theta):
        return jnp.count_nonzero(jaxik.ik(family(theta), X, Y, A).valid.any(-1)) * cell

    return fn


def run_de(batch_fn, bounds, seed, maxiter):
    """differential_evolution (vectorised, no gradient polish) maximising batch_fn; history of
    (evaluations, seconds, best value) after each population."""
    hist, count, best, t0 = [], [0], [-np.inf], time.perf_counter()

    def f(x):                                         # x: (P, S)
        v = np.asarray(batch_fn(jnp.asarray(x.T)))
        count[0] += v.size
        best[0] = max(best[0], float(np.max(v)))
        hist.append((count[0], time.perf_counter() - t0, best[0]))
        return -v

    res = differential_evolution(f, bounds, vectorized=True, updating="deferred", polish=False, seed=seed,
                                 maxiter=maxiter, tol=1e-10, atol=0)
    return res, hist, time.perf_counter() - t0


def first_reach(hist, target):
    for n, t, v in hist:
        if v >= target:
            return n, t
    return None, None


def bench(name, family, lo, hi, starts, steps, de_maxiter, grid_maxiter, seed=0):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    exact = jax.jit(jax.vmap(lambda t: volume(family(t))))
    vg = jax.jit(jax.vmap(jax.value_and_grad(lambda t: volume(family(t)))))
    probe = jnp.asarray(lo + (hi - lo) * np.random.default_rng(1).uniform(size=(64, lo.size)))
    jax.block_until_ready(exact(probe)), jax.block_until_ready(vg(probe))
    t0 = time.perf_counter()
    jax.block_until_ready(exact(probe))
    t_val = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(vg(probe))
    t_vg = time.perf_counter() - t0

    # Gradient: one run; history[k] is the best value after k + 1 evaluations per start, and
    # every step costs the same, so the time to reach it is the run's time * (k + 1) / steps.
    run = lambda: jaxik.design.optimize(volume, family, (lo, hi), starts=starts, steps=steps, seed=seed)
    t0 = time.perf_counter()
    jax.block_until_ready(run().value)
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        res = run()
        jax.block_until_ready(res.value)
        times.append(time.perf_counter() - t0)
    t_grad = float(np.median(times))
    hist_g = np.asarray(res.history)

    run_de(exact, list(zip(lo, hi, strict=True)), seed, 1)                 # compiles the population's batch shape
    de, hist_de, t_de = run_de(exact, list(zip(lo, hi, strict=True)), seed, de_maxiter)
    gridf = jax.jit(jax.vmap(grid_volume_fn(family)))
    run_de(gridf, list(zip(lo, hi, strict=True)), seed, 1)
    deg, hist_dg, t_dg = run_de(gridf, list(zip(lo, hi, strict=True)), seed, grid_maxiter)
    grid_opt_exact = float(exact(jnp.asarray(deg.x)[None])[0])

    best = max(float(res.value), -float(de.fun), grid_opt_exact)
    rows = []
    for label, rel in (("0.5%", 5e-3), ("1e-6", 1e-6)):
        target = best - rel * abs(best)
        hit = np.flatnonzero(hist_g >= target)
        n_g, t_g = (None, None) if hit.size == 0 else (starts * (hit[0] + 1), t_grad * (hit[0] + 1) / steps)
        n_de, t_de_reach = first_reach(hist_de, target)
        ratio = "-" if t_g is None or t_de_reach is None else f"{t_de_reach / t_g:.1f}x"
        fmt = lambda t: "not reached" if t is None else f"{t:.3f}"
        rows.append([label, n_g, fmt(t_g), n_de, fmt(t_de_reach), ratio])
    print(f"\n### {name}: best {best:.6f}")
    print(f"optimum: gradient {float(res.value):.6f} at {np.round(np.asarray(res.theta), 5).tolist()} "
          f"({starts} starts x {steps} steps, {t_grad:.3f} s); DE {-float(de.fun):.6f} at "
          f"{np.round(de.x, 5).tolist()} ({hist_de[-1][0]} evaluations, {t_de:.3f} s); DE on the grid-counted "
          f"volume: exact value {grid_opt_exact:.6f} at {np.round(deg.x, 5).tolist()} ({hist_dg[-1][0]} "
          f"evaluations, {t_dg:.3f} s)")
    print(f"one value+gradient costs {t_vg / t_val:.2f} values (64-design batch); "
          f"gradient compile and first run {compile_s:.1f} s (excluded)")
    print(table(rows, ["within", "gradient evaluations", "gradient s", "DE evaluations", "DE s",
                       "DE / gradient wall time"]))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    print(machine())
    q = args.quick
    bench("2 parameters (s, f)", family2, (0.2, 0.2), (1.5, 0.8), starts=8, steps=60 if q else 200,
          de_maxiter=30 if q else 200, grid_maxiter=5 if q else 40)
    bench("4 parameters (s, f1, f2, f3)", family4, (0.2, 0.2, 0.2, 0.2), (1.5, 0.8, 0.8, 0.8), starts=8,
          steps=60 if q else 200, de_maxiter=30 if q else 200, grid_maxiter=5 if q else 40)
    lo15 = np.r_[[0.2] * 3, [-0.3] * 6, [-0.15] * 6]
    hi15 = np.r_[[0.8] * 3, [0.3] * 6, [0.15] * 6]
    bench("15 parameters (free base and platform points, f1..f3)", family15, lo15, hi15, starts=8,
          steps=60 if q else 300, de_maxiter=30 if q else 1000, grid_maxiter=5 if q else 40)


if __name__ == "__main__":
    main()

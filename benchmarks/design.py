"""Design optimisation: jaxik's batched gradient multi-start (jaxik.design.optimize) against
SciPy differential_evolution calling the same jitted objective (vectorised: one jitted call
per population), and against differential_evolution on a grid-counted objective (the
workspace volume counted on an (x, y, alpha) grid of IK validity, as the literature does).

python benchmarks/design.py [--quick] [--only compile|constrained|unconstrained]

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

Constrained (--only constrained): 9 parameters (per-leg crank, coupler and platform radius,
the platform angles held), maximal volume under a GCI floor (jaxik.design.conditioning_index,
best mode, 32 x 32 cells, 3 orientations; the floor 0.02 above the start's index), by
jaxik.design.optimize (augmented Lagrangian), SciPy differential_evolution with a vectorised
NonlinearConstraint (the same jitted functions, one call per population) and multi-start
SLSQP given jaxik's gradients: the best feasible volume of each and the wall time to within
0.5% of the best feasible volume any finds.

Compile (--only compile): lower and compile times of jax.grad of "volume + GCI" (the exact
volume over [-pi/4, pi/4] at its default 64 x 4 nodes plus the GCI over 5 orientations in the
best of the 8 modes, n = 128), before (the GCI's former program: the inverse condition
written entry by entry, the modes unrolled) and after, in one process.
"""

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _common import machine, table  # noqa: E402
from scipy.optimize import NonlinearConstraint, differential_evolution, minimize  # noqa: E402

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


# -- compile time of grad(volume + GCI) ------------------------------------------------------------


def _former_inverse_condition(legs, plus, length):
    """The GCI's former inverse condition, entry by entry (the compile-time baseline)."""
    from jaxik._legs import leg, leg_row
    from jaxik._matrix3 import adjugate_det_rows
    from jaxik._numerics import safe_sqrt

    rows, b = [], []
    for i in range(3):
        row = leg_row(leg(legs, i), bool(plus[i]))
        rows.append((row.ax, row.ay, row.arot / length))
        b.append(row.b)
    adj, det = adjugate_det_rows(rows)
    b2 = [v * v for v in b]
    n2 = [sum(x * x for x in row) for row in rows]
    s1 = n2[0] * b2[1] * b2[2] + n2[1] * b2[0] * b2[2] + n2[2] * b2[0] * b2[1]
    s2 = sum(adj[r][c] * adj[r][c] * b2[c] for r in range(3) for c in range(3))
    tiny = jnp.finfo(det.dtype).tiny
    return 3 * jnp.abs(det * b[0] * b[1] * b[2]) / safe_sqrt(jnp.maximum(s1 * s2, tiny))


def _former_gci(robot, alpha, box, n):
    """The former conditioning_index(robot, alpha, None, box=box, n=n): the modes unrolled."""
    from jaxik._legs import leg_terms
    from jaxik._numerics import reach_margin, safe_sqrt

    x, y = jaxik.grid_axis(box[0], box[1], n), jaxik.grid_axis(box[2], box[3], n)
    X, Y = (jnp.asarray(v) for v in np.meshgrid(x, y, indexing="ij"))
    a = jnp.asarray(alpha).reshape(-1)[:, None, None]
    legs = leg_terms(robot, X[..., None], Y[..., None], jnp.sin(a)[..., None], jnp.cos(a)[..., None])
    margin = jnp.min(reach_margin(safe_sqrt(legs.r2), jnp.asarray(robot.crank), jnp.asarray(robot.coupler)), -1)
    weight = jax.nn.sigmoid(margin / max((box[1] - box[0]) / n, (box[3] - box[2]) / n))
    length = jaxik.characteristic_length(robot)
    inv = jnp.max(jnp.stack([_former_inverse_condition(legs, jaxik.MODES[m] > 0, length) for m in range(8)]), 0)
    inv = jnp.where(margin > 0, inv, 0.0)
    return jnp.sum(weight * inv) / jnp.sum(weight)


def compile_times():
    box = jaxik.default_box(M.paper())
    alphas = np.linspace(-np.pi / 4, np.pi / 4, 5)
    vol = lambda r: jaxik.orientation_volume(r, alpha_range=(-np.pi / 4, np.pi / 4))
    variants = {
        "before (GCI entry by entry, modes unrolled)": lambda r: vol(r) + _former_gci(r, alphas, box, 128),
        "after (jaxik.design.conditioning_index)": lambda r: vol(r) + jaxik.design.conditioning_index(
            r, alphas, None, box=box, n=128),
        "volume alone": vol,
    }
    theta = jnp.array([1.0, 1.0, 1.0, 0.3])
    rows = []
    for name, f in variants.items():
        g = jax.jit(jax.grad(lambda t, f=f: f(jaxik.design.symmetric_family(t))))
        t0 = time.perf_counter()
        lowered = g.lower(theta)
        t1 = time.perf_counter()
        compiled = lowered.compile()
        t2 = time.perf_counter()
        value = np.asarray(compiled(theta))
        rows.append([name, f"{t1 - t0:.2f}", f"{t2 - t1:.2f}", f"{t2 - t0:.2f}", np.round(value, 6).tolist()])
    print("\n### compile time of jax.grad(volume + GCI), symmetric family (4 parameters)")
    print(table(rows, ["program", "lower s", "compile s", "total s", "gradient"]))


# -- a constrained problem with 9 parameters ---------------------------------------------------------

_ANGLES = np.array(jaxik.design._families.PLATFORM_ANGLES)
_PER_LEG = jaxik.design.per_leg_family()


def family9(theta):
    """Per-leg crank, coupler and platform radius (theta (9,)); the platform angles held."""
    return _PER_LEG(jnp.concatenate([theta, jnp.asarray(_ANGLES, theta.dtype)]))


_BOX9 = (-2.5, 3.5, -2.5, 3.5)


def gci9(robot):
    return jaxik.design.conditioning_index(robot, np.array([0.0, np.pi / 6, np.pi / 3]), None, box=_BOX9, n=32)


def volume9(robot):
    return jaxik.orientation_volume(robot, alpha_range=ALPHA, panels=8)


def _feasible_trace(hist, best):
    """Seconds at which the best feasible value first comes within 0.5% of ``best``."""
    for t, v in hist:
        if v >= best - 5e-3 * abs(best):
            return t
    return None


def constrained(quick):
    lo = np.r_[[0.5] * 6, [0.1] * 3]
    hi = np.r_[[1.5] * 6, [0.5] * 3]
    start = np.r_[[1.0] * 6, [0.3] * 3]
    floor = float(gci9(family9(jnp.asarray(start)))) + 0.02
    g = lambda r: gci9(r) - floor
    both = jax.jit(jax.vmap(lambda t: (volume9(family9(t)), g(family9(t)))))
    vg_f = jax.jit(jax.value_and_grad(lambda t: volume9(family9(t))))
    vg_g = jax.jit(jax.value_and_grad(lambda t: g(family9(t))))
    starts, steps = 16, 100 if quick else 300

    # jaxik: compile once, then time a second run.
    run = lambda: jaxik.design.optimize(volume9, family9, (lo, hi), constraints={"gci_floor": g}, starts=starts,
                                        steps=steps, seed=0)
    t0 = time.perf_counter()
    res = run()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = run()
    jax.block_until_ready(res.value)
    t_j = time.perf_counter() - t0
    hist_j = [(t_j * (k + 1) / steps, v) for k, v in enumerate(np.nan_to_num(np.asarray(res.history), nan=-np.inf))]

    # differential_evolution: the same jitted functions, vectorised, the constraint's values cached.
    cache, hist_de, t_start = {}, [], [0.0]

    def evaluate(x):                                       # x (P, S): one jitted call per population
        x = np.atleast_2d(x.T).reshape(-1, 9)
        if "x" not in cache or cache["x"].shape != x.shape or not np.array_equal(cache["x"], x):
            cache["x"] = x.copy()
            cache["v"], cache["c"] = (np.asarray(a) for a in both(jnp.asarray(x)))
        return cache["v"], cache["c"]

    def f(x):
        v, c = evaluate(x)
        ok = c >= 0
        best = max([h[1] for h in hist_de[-1:]] + [float(np.max(v[ok])) if ok.any() else -np.inf])
        hist_de.append((time.perf_counter() - t_start[0], best))
        return -v

    def cons(x):
        return evaluate(x)[1][None]

    nlc = NonlinearConstraint(cons, 0.0, np.inf)
    both(jnp.asarray(np.tile(start, (9 * 15, 1))))          # compile the population's shape
    t_start[0] = time.perf_counter()
    differential_evolution(f, list(zip(lo, hi, strict=True)), constraints=(nlc,), vectorized=True,
                                updating="deferred", polish=False, seed=0, maxiter=40 if quick else 300,
                                tol=1e-10, atol=0)
    t_de = time.perf_counter() - t_start[0]
    de_best = hist_de[-1][1]

    # multi-start SLSQP with jaxik's gradients, the same starts as jaxik's.
    u0 = np.asarray(jax.random.uniform(jax.random.PRNGKey(0), (starts, 9), jnp.float64))
    vg_f(jnp.asarray(start)), vg_g(jnp.asarray(start))
    obj = lambda t: tuple(-np.asarray(a, float) for a in vg_f(jnp.asarray(t)))
    con = {"type": "ineq", "fun": lambda t: float(vg_g(jnp.asarray(t))[0]),
           "jac": lambda t: np.asarray(vg_g(jnp.asarray(t))[1])}
    hist_s, best_s, t0 = [], -np.inf, time.perf_counter()
    for u in u0:
        r = minimize(obj, lo + (hi - lo) * u, jac=True, method="SLSQP", bounds=list(zip(lo, hi, strict=True)),
                     constraints=[con], options={"maxiter": 100})
        if float(vg_g(jnp.asarray(r.x))[0]) >= -1e-6:
            best_s = max(best_s, -float(r.fun))
        hist_s.append((time.perf_counter() - t0, best_s))
    t_s = time.perf_counter() - t0

    best = max(float(res.value) if bool(res.feasible) else -np.inf, de_best, best_s)
    rows = []
    for name, value, total, hist in (("jaxik optimize (augmented Lagrangian)", float(res.value), t_j, hist_j),
                                     ("differential_evolution", de_best, t_de, hist_de),
                                     ("multi-start SLSQP (jaxik gradients)", best_s, t_s, hist_s)):
        reach = _feasible_trace(hist, best)
        rows.append([name, f"{value:.6f}", f"{total:.2f}", "not reached" if reach is None else f"{reach:.2f}"])
    print(f"\n### 9 parameters, max volume s.t. GCI >= {floor:.4f}: best feasible {best:.6f}")
    print(f"jaxik: feasible {bool(res.feasible)}, GCI - floor {float(res.constraints['gci_floor']):.2e}, "
          f"active bounds {np.asarray(res.active_bounds).tolist()}, {starts} starts x {steps} steps, compile and "
          f"first run {compile_s:.1f} s (excluded); DE: {hist_de and len(hist_de)} populations")
    print(table(rows, ["method", "best feasible volume", "wall s", "s to within 0.5% of the best"]))
    t_jr, t_der = _feasible_trace(hist_j, best), _feasible_trace(hist_de, best)
    if t_jr and t_der:
        print(f"DE / jaxik time to within 0.5%: {t_der / t_jr:.1f}x")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", choices=("compile", "constrained", "unconstrained"), default=None)
    args = ap.parse_args()
    print(machine())
    q = args.quick
    if args.only in (None, "compile"):
        compile_times()
    if args.only in (None, "constrained"):
        constrained(q)
    if args.only not in (None, "unconstrained"):
        return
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

"""Dtype handling, tolerances and NaN-safe primitives (the only place tolerances live)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

# Reach tolerance, in units of eps * (l1 + l2)**2 on the squared leg length:
# a pose within rounding of a stretched or folded leg counts as reachable.
REACH_TOL_ULPS = 64.0
#: A loop counts as closed where every |a_i - A_i| - l2_i <= CLOSURE_TOL_ULPS eps x robot size.
CLOSURE_TOL_ULPS = 1e4
#: Two poses (or crank angles) within SAME_ROOT_SQRT_EPS sqrt(eps) (x robot size for lengths)
#: are one solution: roots polished from a double root agree to about sqrt(eps).
SAME_ROOT_SQRT_EPS = 30.0
#: Roots of the direct kinematics' sextic within this distance of the unit circle are polished.
UNIT_CIRCLE_BAND = 0.05
#: Host-side reachability prefilter of ik_position: margin in eps x leg size, wide enough to keep
#: every point the kernel's reach tolerance could accept.
HOST_REACH_MARGIN_ULPS = 4096.0
#: fk_path rejects a step whose disagreement with the trapezoidal rule exceeds this share of it.
STEP_MISMATCH = 0.25

# Largest |joint limit| accepted, radians: at 1e6 rad, float64 rounding of the limit and of
# 2 pi shifts it by ~1e-10 rad modulo 2 pi; far beyond, its place on the circle is lost.
JOINT_LIMIT_MAX = 1e6

# Explicit grid points count as evenly spaced (a cell area exists) when every step is within
# this fraction of the mean step (plus rounding of the coordinates).
GRID_STEP_RTOL = 1e-6

# Direct kinematics (jaxik._fk). Where |det M| / |M|_F^2 of the two subtracted closure rows
# is below LINE_SINE the translation starts from the line-circle intersections, not Cramer's
# rule; two intersections whose other-row residuals differ by at most AMBIGUOUS_ROW x the
# row's scale both fit (a parallelogram leg pair), and of two such roots within PAIR_GAP rad
# (a double root, split by rounding up to about 1e-5) the second takes the other one. The
# eliminant vanishes identically (a self-motion) below SELF_MOTION_ULPS eps x a bound on its
# terms (on random joint vectors of the paper robot it stays above 1.5e-3 of the bound); a
# pose is uncertain where the scaled det A is below UNCERTAIN_SQRT_EPS sqrt(eps).
LINE_SINE = 1e-3
AMBIGUOUS_ROW = 1e-3
PAIR_GAP = 1e-3
SELF_MOTION_ULPS = 64.0
UNCERTAIN_SQRT_EPS = 10.0
# Robots larger than WIDE_RATIO x their shortest coupler get more Newton steps in fk.
WIDE_RATIO = 100.0
# fk's supported range: platform diameter <= RANGE_RATIO x shortest coupler. Up to 1e3 no mode
# was missed in 482 random robots with lengths over 1e-3..1e3 (14 of 118 beyond), but one
# robot at 990 misses a well-conditioned mode (roots within 1e-3 rad of each other:
# tests/test_fk_degenerate.py): the flag starts at 1e2, with that margin.
RANGE_RATIO = 1e2


def float_dtype(*arrays):
    """The floating dtype a computation on ``arrays`` runs in (float32 or float64).

    Python scalars are weakly typed and follow the arrays; integers become the
    default float dtype. Decided by JAX's standard promotion whatever
    ``jax_numpy_dtype_promotion`` says (the inputs are then cast to it explicitly), so an
    integer or mixed-precision input gives the same dtype under strict promotion.
    """
    with jax.numpy_dtype_promotion("standard"):
        dt = jnp.result_type(*arrays)
        if not jnp.issubdtype(dt, jnp.floating):
            dt = jnp.result_type(dt, float)
    return jnp.dtype(dt)


def pose_dtype(x, y, alpha, robot_dtype):
    """Dtype for a pose computation: the pose's own dtype; the robot's if all are Python scalars."""
    if all(isinstance(v, (int, float)) for v in (x, y, alpha)):
        return jnp.dtype(robot_dtype) if jnp.issubdtype(robot_dtype, jnp.floating) else float_dtype(0.0)
    return float_dtype(x, y, alpha)


def eps(dtype) -> float:
    return float(np.finfo(dtype).eps)


def reach_tol(dtype) -> float:
    """Relative tolerance on squared leg lengths when testing reach."""
    return REACH_TOL_ULPS * eps(dtype)


def closure_tol(dtype) -> float:
    """Tolerance on loop-closure residuals, relative to the robot's size."""
    return CLOSURE_TOL_ULPS * eps(dtype)


def same_root_tol(dtype) -> float:
    """Distance below which two polished solutions are one (relative)."""
    return SAME_ROOT_SQRT_EPS * float(np.sqrt(eps(dtype)))


def calibration_xtol(dtype) -> float:
    """Default relative step tolerance of the calibration: eps^0.75 (1.8e-12 in float64)."""
    return eps(dtype) ** 0.75


@jax.custom_jvp
def safe_sqrt(v):
    """sqrt(max(v, 0)) with a finite (zero) gradient where v <= 0; NaN stays NaN.

    One select feeding the sqrt, on purpose: XLA may evaluate a duplicated predicate in two
    fusions with different FMA contraction, and where(v > 0, sqrt(where(v > 0, v, 1)), 0) then
    leaks the 1 near v = 0. Not jnp.maximum: fused on CPU it may drop a NaN.
    """
    return jnp.sqrt(jnp.where(v < 0, 0.0, v))


@safe_sqrt.defjvp
def _safe_sqrt_jvp(primals, tangents):
    (v,), (dv,) = primals, tangents
    s = safe_sqrt(v)
    floor = np.sqrt(np.finfo(s.dtype).tiny)  # keeps 1 / floor**2 finite for second derivatives
    return s, 0.5 * dv * s / jnp.maximum(s * s, floor)  # dv / (2 s); 0 at s = 0


def pow2_scale(v):
    """An exact power of two s with s |v| in [1, 2) for |v| in [2^-1022, 2^1023) (float32:
    [2^-126, 2^127)), from the bits of v: scaling by it changes no rounding and keeps powers
    of v in range. s = 1 for v = 0 (and subnormals); NaN and inf give a non-finite s v.
    Only an AND and a subtraction on the bits: XLA keeps them in vector registers (an
    arithmetic shift and clip on int64 made the error maps 1.6x slower on AVX2, measured).
    A constant for differentiation: use it only where the result does not depend on s (a
    homogeneous formula scaled back exactly)."""
    v = jax.lax.stop_gradient(v)
    if v.dtype == jnp.float64:
        bits = jax.lax.bitcast_convert_type(v, jnp.int64) & 0x7FF0000000000000   # 2^floor(log2 |v|)
        s = jax.lax.bitcast_convert_type(0x7FE0000000000000 - bits, jnp.float64)
    else:
        bits = jax.lax.bitcast_convert_type(v, jnp.int32) & 0x7F800000
        s = jax.lax.bitcast_convert_type(0x7F000000 - bits, jnp.float32)
    return jnp.where(bits == 0, jnp.ones_like(s), s)


def safe_norm(v, axis=-1):
    """Euclidean norm along ``axis`` with a finite gradient at the origin."""
    return safe_sqrt(jnp.sum(v * v, axis=axis))


# Cephes atan (S. Moshier): atan(t) = t + t z P(z) / Q(z), z = t^2, for |t| <= 0.66.
_ATAN_P64 = (-8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
             -1.228866684490136173410e2, -6.485021904942025371773e1)
_ATAN_Q64 = (1.0, 2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
             4.853903996359136964868e2, 1.945506571482613964425e2)
_ATAN_P32 = (8.05374449538e-2, -1.38776856032e-1, 1.99777106478e-1, -3.33329491539e-1)
_MOREBITS = 6.123233995736765886130e-17  # pi/2 - float64(pi/2)


def horner(coef, z):
    acc = jnp.full_like(z, coef[0])
    for c in coef[1:]:
        acc = acc * z + c
    return acc


@jax.custom_jvp
def fast_atan2(y, x):
    """atan2(y, x) in [-pi, pi] from a range reduction and Cephes' rational approximation.

    Several times faster than XLA's atan2 on CPU; within 2 ulp of numpy.arctan2 in float64
    and float32 for finite inputs (tested). fast_atan2(0, 0) = 0; signed zeros follow atan2.
    """
    ax, ay = jnp.abs(x), jnp.abs(y)
    swap = ay > ax
    num, den = jnp.where(swap, ax, ay), jnp.where(swap, ay, ax)
    t = num / jnp.where(den == 0, 1.0, den)                   # in [0, 1]
    f64 = x.dtype == jnp.float64
    big = t > (0.66 if f64 else 0.4142135623730950)           # Cephes' ranges for atan / atanf
    t = jnp.where(big, (t - 1) / (t + 1), t)
    z = t * t
    if f64:
        r = t + t * (z * horner(_ATAN_P64, z) / horner(_ATAN_Q64, z))
        r = jnp.where(big, r + (jnp.pi / 4 + 0.5 * _MOREBITS), r)
        r = jnp.where(swap, (jnp.pi / 2 + _MOREBITS) - r, r)
    else:
        r = t + t * z * horner(_ATAN_P32, z)
        r = jnp.where(big, r + jnp.pi / 4, r)
        r = jnp.where(swap, jnp.pi / 2 - r, r)
    r = jnp.where(jnp.signbit(x), jnp.pi - r, r)
    return jnp.where(jnp.signbit(y), -r, r)


@fast_atan2.defjvp
def _fast_atan2_jvp(primals, tangents):
    y, x = primals
    dy, dx = tangents
    r2 = x * x + y * y
    return fast_atan2(y, x), (x * dy - y * dx) / jnp.where(r2 == 0, 1.0, r2)


# Cephes sin/cos (S. Moshier) on |r| <= pi/4: sin r = r + r z S(z), cos r = 1 - z/2 + z^2 C(z).
_SIN64 = (1.58962301576546568060e-10, -2.50507477628578072866e-8, 2.75573136213857245213e-6,
          -1.98412698295895385996e-4, 8.33333333332211858878e-3, -1.66666666666666307295e-1)
_COS64 = (-1.13585365213876817300e-11, 2.08757008419747316778e-9, -2.75573141792967388112e-7,
          2.48015872888517045348e-5, -1.38888888888730564116e-3, 4.16666666666665929218e-2)
_SIN32 = (-1.9515295891e-4, 8.3321608736e-3, -1.6666654611e-1)
_COS32 = (2.443315711809948e-5, -1.388731625493765e-3, 4.166664568298827e-2)
# pi/2 split so that k * part is exact for |k| below the limit (the last part is rounded):
# fdlibm's 33-bit parts for float64, 11-bit parts for float32.
_PIO2_64 = (1.57079632673412561417e+00, 6.07710050630396597660e-11, 2.02226624871116645580e-21,
            8.47842766036889956997e-32)
_PIO2_32 = (1.5703125, 4.837512969970703125e-4, 7.549533620476723e-08, 2.5633440682570896e-12)
#: |x| up to which fast_sincos reduces exactly; beyond it falls back to XLA's sin and cos.
SINCOS_LIMIT = {np.dtype(np.float64): 2.0**20 * np.pi / 2, np.dtype(np.float32): 8192.0}


@jax.custom_jvp
def sincos_cephes(x):
    """(sin x, cos x), accurate only for |x| <= SINCOS_LIMIT (see :func:`fast_sincos`)."""
    f64 = x.dtype == jnp.float64
    k = jnp.round(x * (2 / np.pi))
    r = x
    for part in (_PIO2_64 if f64 else _PIO2_32):
        r = r - k * part
    z = r * r
    s = r + r * z * horner(_SIN64 if f64 else _SIN32, z)
    c = 1 - 0.5 * z + z * z * horner(_COS64 if f64 else _COS32, z)
    quadrant = k.astype(jnp.int32) & 3
    swap = (quadrant & 1) == 1
    sin, cos = jnp.where(swap, c, s), jnp.where(swap, s, c)
    return jnp.where(quadrant >= 2, -sin, sin), jnp.where((quadrant == 1) | (quadrant == 2), -cos, cos)


@sincos_cephes.defjvp
def _sincos_cephes_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = sincos_cephes(x)
    return (s, c), (c * dx, -s * dx)


def sincos_xla(x):
    return jnp.sin(x), jnp.cos(x)


def with_fast_sincos(fn, alpha, *args):
    """fn(sincos, alpha, *args) with one batch-wide choice of sincos: the fast reduction
    when every |alpha| <= SINCOS_LIMIT, XLA's sin and cos otherwise.

    The branch is also a fusion boundary: XLA materialises fn's results instead of
    recomputing them inside whatever consumes them (8 modes, say).
    """
    small = jnp.all(jnp.abs(alpha) <= SINCOS_LIMIT[jnp.dtype(alpha.dtype)])
    return jax.lax.cond(small, functools.partial(fn, sincos_cephes), functools.partial(fn, sincos_xla),
                        alpha, *args)


def fast_sincos(x):
    """(sin x, cos x) from one Cody-Waite reduction by pi/2 and Cephes' polynomials.

    Several times faster than XLA's sin and cos on CPU; within 2 ulp of numpy in float64 and
    3 ulp in float32 (tested) while every |x| <= SINCOS_LIMIT; otherwise the whole batch
    falls back to XLA's sin and cos. Derivatives are exact: (cos x, -sin x) dx.
    """
    return with_fast_sincos(lambda sincos, v: sincos(v), jnp.asarray(x))


def safe_atan2(y, x):
    """Fast atan2, broadcast; at (0, 0) it returns +-0 or +-pi (as numpy) with a zero gradient."""
    return fast_atan2(*jnp.broadcast_arrays(y, x))


def wrap_angle(q):
    """Wrap angles to (-pi, pi] (exactly pi stays pi; -pi becomes pi)."""
    w = jnp.remainder(q + jnp.pi, 2 * jnp.pi) - jnp.pi
    return jnp.where(w <= -jnp.pi, w + 2 * jnp.pi, w)


def is_traced(*values) -> bool:
    """True where any leaf of ``values`` (arrays, robots, tuples, None) is a JAX tracer: the
    value is only known by shape (inside ``jit``, ``grad`` or ``vmap``), so checks on the values
    themselves must wait."""
    return any(isinstance(v, jax.core.Tracer) for v in jax.tree_util.tree_leaves(values))


def reach_margin(r, l1, l2):
    """The reach margin of a leg: min(r - |l1 - l2|, l1 + l2 - r) for the distance r = |d| from
    the base joint to the platform vertex; positive inside the annulus the leg reaches, 0 on its
    boundary. Broadcasts."""
    return jnp.minimum(r - jnp.abs(l1 - l2), (l1 + l2) - r)


def grid_axis(lo: float, hi: float, n: int) -> np.ndarray:
    """n cell centres of [lo, hi]: lo + (k + 1/2) (hi - lo) / n. Cell area = product of widths.

    >>> grid_axis(0.0, 1.0, 4).tolist()
    [0.125, 0.375, 0.625, 0.875]
    """
    lo, hi, n = float(lo), float(hi), int(n)
    if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
        raise ValueError(f"grid axis needs finite lo < hi, got [{lo}, {hi}]")
    if n < 1:
        raise ValueError(f"grid axis needs n >= 1 points, got {n}")
    return lo + (np.arange(n) + 0.5) * (hi - lo) / n

"""Independent references for the exact workspace area: vertical-slice integration (SciPy
quad on the length of the slice of three annuli, a union of intervals) and closed forms."""

import mpmath
import numpy as np
from scipy import integrate


def circles(robot, alpha):
    """Centres (3, 2), outer and inner radii (3,) of the leg annuli, in NumPy."""
    base, l1, l2, p = (np.asarray(v, float) for v in (robot.base, robot.crank, robot.coupler, robot.platform))
    c, s = np.cos(alpha), np.sin(alpha)
    return base - p @ np.array([[c, s], [-s, c]]), l1 + l2, np.abs(l1 - l2)


def _leg_intervals(x, c, ro, ri):
    dx = x - c[0]
    if abs(dx) > ro:
        return []
    so = np.sqrt(max(ro * ro - dx * dx, 0.0))
    if abs(dx) >= ri:
        return [(c[1] - so, c[1] + so)]
    si = np.sqrt(max(ri * ri - dx * dx, 0.0))
    return [(c[1] - so, c[1] - si), (c[1] + si, c[1] + so)]


def _slice_length(x, C, ro, ri):
    ivs = [(-np.inf, np.inf)]
    for i in range(3):
        ivs = [(max(a0, b0), min(a1, b1)) for a0, a1 in ivs for b0, b1 in _leg_intervals(x, C[i], ro[i], ri[i])
               if min(a1, b1) > max(a0, b0)]
    return sum(b - a for a, b in ivs)


def slice_area(robot, alpha):
    """Area of the intersection of the three annuli: integral over x of the slice length,
    split at every x where the slice changes structure (circle extremes, circle crossings)."""
    C, ro, ri = circles(robot, alpha)
    cs = [(C[i], r) for i in range(3) for r in (ro[i], ri[i])]
    knots = [c[0] + sgn * r for c, r in cs for sgn in (-1, 1)]
    for a in range(6):
        for b in range(a + 1, 6):
            (c1, r1), (c2, r2) = cs[a], cs[b]
            d = np.linalg.norm(c2 - c1)
            if d < 1e-14 or d > r1 + r2 or d < abs(r1 - r2):
                continue
            u = (c2 - c1) / d
            t = (r1 * r1 - r2 * r2 + d * d) / (2 * d)
            h = np.sqrt(max(r1 * r1 - t * t, 0))
            knots += [c1[0] + t * u[0] - h * u[1], c1[0] + t * u[0] + h * u[1]]
    lo, hi = np.max(C[:, 0] - ro), np.min(C[:, 0] + ro)
    if hi <= lo:
        return 0.0
    knots = [lo] + sorted(k for k in set(knots) if lo < k < hi) + [hi]
    total = 0.0
    for a, b in zip(knots[:-1], knots[1:], strict=True):
        if b - a < 1e-15:
            continue
        # x = a + (b - a)(1 - cos u)/2 removes the square-root endpoint singularities.
        f = lambda u, a=a, b=b: _slice_length(a + (b - a) * (1 - np.cos(u)) / 2, C, ro, ri) * (b - a) * np.sin(u) / 2
        total += integrate.quad(f, 0, np.pi, epsabs=1e-14, epsrel=1e-13, limit=200)[0]
    return total


def lens_area(r1, r2, d):
    """Area of the intersection of two discs (closed form, 40 digits)."""
    mpmath.mp.dps = 40
    r1, r2, d = mpmath.mpf(r1), mpmath.mpf(r2), mpmath.mpf(d)
    return float(r1 ** 2 * mpmath.acos((d * d + r1 * r1 - r2 * r2) / (2 * d * r1))
                 + r2 ** 2 * mpmath.acos((d * d + r2 * r2 - r1 * r1) / (2 * d * r2))
                 - mpmath.sqrt((-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2)) / 2)


def equilateral_three_discs(r, s):
    """Area common to three discs of radius r centred on an equilateral triangle of side s,
    for s / sqrt(3) <= r <= s: an equilateral curvilinear triangle (inner triangle of the
    three near crossings plus three circular segments), at 40 digits."""
    mpmath.mp.dps = 40
    r, s = mpmath.mpf(r), mpmath.mpf(s)
    rho = mpmath.sqrt(r * r - s * s / 4) - s / (2 * mpmath.sqrt(3))   # centroid to a vertex
    chord = mpmath.sqrt(3) * rho
    theta = 2 * mpmath.asin(chord / (2 * r))
    return float(3 * mpmath.sqrt(3) / 4 * rho ** 2 + 3 * r * r * (theta - mpmath.sin(theta)) / 2)

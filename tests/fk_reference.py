"""An independent direct-kinematics reference: a dense alpha scan of a different eliminant.

For each alpha, S lies on the circles |S + R p_1 - A_1| = l2_1 and |S + R p_2 - A_2| = l2_2;
their two intersections S_+-(alpha) are tested against leg 3:
h_+-(alpha) = |S_+- + R p_3 - A_3| - l2_3. Sign changes of h over a dense grid (plus the
exact edges where circles 1 and 2 stop meeting, where a root can hide), refined by Brent's
method (scipy), are the assembly modes, alpha in (-pi, pi]. NumPy float64, no jaxik code
involved. Where legs 1 and 2 have one coupler vector (a parallelogram pair) circles 1 and 2
coincide: give the scan such a pair as legs 2 and 3.
"""

import numpy as np
from scipy.optimize import brentq


def _h(alpha, A, rho, p, sign):
    """h and S for an array of alphas (NaN where circles 1 and 2 do not meet)."""
    alpha = np.asarray(alpha, float)
    c, s = np.cos(alpha)[..., None], np.sin(alpha)[..., None]
    rot = lambda v: np.concatenate([c * v[0] - s * v[1], s * v[0] + c * v[1]], -1)
    c1, c2 = A[0] - rot(p[0]), A[1] - rot(p[1])
    d = np.linalg.norm(c2 - c1, axis=-1)
    ok = (d > 0) & (d <= rho[0] + rho[1]) & (d >= abs(rho[0] - rho[1]))
    d = np.where(ok, d, 1.0)
    t = (rho[0] ** 2 - rho[1] ** 2 + d * d) / (2 * d)
    h = np.sqrt(np.maximum(rho[0] ** 2 - t * t, 0.0))
    u = (c2 - c1) / d[..., None]
    S = c1 + t[..., None] * u + sign * h[..., None] * np.stack([-u[..., 1], u[..., 0]], -1)
    val = np.linalg.norm(S + rot(p[2]) - A[2], axis=-1) - rho[2]
    return np.where(ok, val, np.nan), S


def _feasible_edge(f, a_in, a_out):
    """Bisect to the last alpha (from a_in toward a_out) where f is finite."""
    for _ in range(60):
        mid = 0.5 * (a_in + a_out)
        if np.isfinite(f(mid)):
            a_in = mid
        else:
            a_out = mid
    return a_in


def scan_solutions(base, crank, coupler, platform, q, n=20000):
    A = base + crank[:, None] * np.stack([np.cos(q), np.sin(q)], -1)
    # One turn starting off -pi by a fraction of a step, so that a root at alpha = +-pi lies
    # inside an interval (not on the grid's ends); roots are wrapped to (-pi, pi] at the end.
    start = -np.pi - 0.37 * 2 * np.pi / n
    grid = np.linspace(start, start + 2 * np.pi, n + 1)
    out = []
    for sign in (1.0, -1.0):
        f = lambda a, sign=sign: float(_h(a, A, coupler, platform, sign)[0])
        vals = _h(grid, A, coupler, platform, sign)[0]
        fin = np.isfinite(vals)
        edges = np.flatnonzero(fin[:-1] != fin[1:])
        extra = [_feasible_edge(f, grid[k + (not fin[k])], grid[k + fin[k]]) for k in edges]
        al = np.concatenate([grid, extra])
        order = np.argsort(al)
        al = al[order]
        vals = np.concatenate([vals, [f(a) for a in extra]])[order]
        v0, v1 = vals[:-1], vals[1:]
        for k in np.flatnonzero(np.isfinite(v0) & np.isfinite(v1) & (v0 * v1 <= 0) & (v1 != 0)):
            root = brentq(f, al[k], al[k + 1], xtol=1e-15) if v0[k] != 0 else al[k]
            S = _h(root, A, coupler, platform, sign)[1]
            out.append([S[0], S[1], np.pi - np.mod(np.pi - root, 2 * np.pi)])
    return np.array(out).reshape(-1, 3)

"""Level curves of a field sampled on a grid, as polylines (marching squares, NumPy only)."""

from __future__ import annotations

import numpy as np

# Marching squares: corners numbered 0 = (i, j), 1 = (i+1, j), 2 = (i+1, j+1), 3 = (i, j+1),
# bit k set where corner k is at or above the level; edges 0 = bottom (0-1), 1 = right (1-2),
# 2 = top (3-2), 3 = left (0-3). Each case lists the edge pairs its segments join; the two
# saddles (5, 10) are resolved by the mean of the corners (below the level: _SEGMENTS).
_SEGMENTS = {0: (), 1: ((3, 0),), 2: ((0, 1),), 3: ((3, 1),), 4: ((1, 2),), 5: ((3, 0), (1, 2)),
             6: ((0, 2),), 7: ((3, 2),), 8: ((2, 3),), 9: ((2, 0),), 10: ((0, 1), (2, 3)), 11: ((2, 1),),
             12: ((1, 3),), 13: ((1, 0),), 14: ((0, 3),), 15: ()}
# Saddles with the centre above: the corners above join through it, the other two are cut off.
_SADDLE = {5: ((0, 1), (2, 3)), 10: ((3, 0), (1, 2))}


def contour_lines(x, y, field, level: float = 0.0) -> list:
    """Polylines of ``field == level`` for a field (nx, ny) sampled at x (nx,), y (ny,).

    Linear interpolation along cell edges; cells with a NaN corner are skipped, so a curve
    stops where the field is undefined (an unreachable pose). Closed curves repeat their first
    point at the end. Returns a list of (k, 2) float64 arrays of (x, y) points, longest first.

    >>> import numpy as np
    >>> g = np.linspace(-1, 1, 41)
    >>> lines = contour_lines(g, g, g[:, None] ** 2 + g[None, :] ** 2, 0.25)
    >>> len(lines), bool(np.allclose(np.hypot(*lines[0].T), 0.5, atol=3e-3))
    (1, True)
    """
    x, y, f = (np.asarray(v, np.float64) for v in (x, y, field))
    if x.ndim != 1 or y.ndim != 1 or f.shape != (x.size, y.size):
        raise ValueError(f"contour_lines: field must have shape (len(x), len(y)) = {(x.size, y.size)}, got {f.shape}")
    if not np.isfinite(level):
        raise ValueError(f"contour_lines: level must be finite, got {level}")
    if x.size < 2 or y.size < 2:
        return []
    above = f >= level
    corners = (f[:-1, :-1], f[1:, :-1], f[1:, 1:], f[:-1, 1:])
    ok = np.all([np.isfinite(c) for c in corners], axis=0)
    case = sum((np.stack([above[:-1, :-1], above[1:, :-1], above[1:, 1:], above[:-1, 1:]])[k].astype(int) << k)
               for k in range(4))
    case = np.where(ok, case, 0)
    centre_above = np.mean(corners, axis=0) >= level

    def point(i, j, edge):
        """(key, (x, y)) of the crossing on edge ``edge`` of cell (i, j); the key is shared
        with the neighbouring cell."""
        if edge in (0, 2):                                  # along x at y[j] (bottom) or y[j+1] (top)
            jj = j + (edge == 2)
            a, b = f[i, jj], f[i + 1, jj]
            t = (level - a) / (b - a) if b != a else 0.5
            return ("h", i, jj), (x[i] + t * (x[i + 1] - x[i]), y[jj])
        ii = i + (edge == 1)                                # along y at x[i+1] (right) or x[i] (left)
        a, b = f[ii, j], f[ii, j + 1]
        t = (level - a) / (b - a) if b != a else 0.5
        return ("v", ii, j), (x[ii], y[j] + t * (y[j + 1] - y[j]))

    links: dict = {}
    where: dict = {}
    for i, j in zip(*np.nonzero((case != 0) & (case != 15)), strict=True):
        c = int(case[i, j])
        pairs = _SADDLE[c] if c in _SADDLE and centre_above[i, j] else _SEGMENTS[c]
        for e0, e1 in pairs:
            (k0, p0), (k1, p1) = point(i, j, e0), point(i, j, e1)
            where[k0], where[k1] = p0, p1
            links.setdefault(k0, []).append(k1)
            links.setdefault(k1, []).append(k0)
    lines = []
    unused = {k: list(v) for k, v in links.items()}

    def take(a, b):
        unused[a].remove(b)
        unused[b].remove(a)

    def walk(start):
        chain = [start]
        while unused[chain[-1]]:
            nxt = unused[chain[-1]][0]
            take(chain[-1], nxt)
            chain.append(nxt)
        return chain

    # Open curves start at an end (a key with one link), then the closed loops.
    for key in [k for k, v in links.items() if len(v) == 1] + list(links):
        if unused[key]:
            lines.append(np.array([where[k] for k in walk(key)], np.float64))
    return sorted(lines, key=len, reverse=True)

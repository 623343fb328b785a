"""Baselines: the same formulas in vectorised NumPy and in the paper's scalar-Python style."""

import itertools
import math

import numpy as np

MODES = np.array(list(itertools.product((1, -1), repeat=3)))


def ik_numpy(robot, x, y, alpha):
    """All 8 modes with the conventions' formula q = atan2(d) - sigma arccos(...): (n, 8, 3), (n, 8)."""
    B, p = np.asarray(robot.base), np.asarray(robot.platform)
    l1, l2 = np.asarray(robot.crank), np.asarray(robot.coupler)
    c, s = np.cos(alpha)[:, None], np.sin(alpha)[:, None]
    dx = x[:, None] + c * p[:, 0] - s * p[:, 1] - B[:, 0]
    dy = y[:, None] + s * p[:, 0] + c * p[:, 1] - B[:, 1]
    r2 = dx * dx + dy * dy
    r = np.sqrt(r2)
    arg = (l1 * l1 - l2 * l2 + r2) / (2 * l1 * r)
    ok = np.abs(arg) <= 1
    th = np.arccos(np.clip(arg, -1, 1))
    phi = np.arctan2(dy, dx)
    q = phi[:, None, :] - MODES * th[:, None, :]
    q = np.mod(q + np.pi, 2 * np.pi) - np.pi
    valid = np.broadcast_to(np.all(ok, -1)[:, None], q.shape[:2])
    return np.where(valid[..., None], q, np.nan), valid


def ik_scalar(robot, x, y, alpha):
    """One pose, all 8 modes, math module only (the paper's style). Returns a list of 8 (q or None)."""
    B, p = np.asarray(robot.base).tolist(), np.asarray(robot.platform).tolist()
    l1, l2 = np.asarray(robot.crank).tolist(), np.asarray(robot.coupler).tolist()
    c, s = math.cos(alpha), math.sin(alpha)
    legs = []
    for i in range(3):
        dx = x + c * p[i][0] - s * p[i][1] - B[i][0]
        dy = y + s * p[i][0] + c * p[i][1] - B[i][1]
        r = math.hypot(dx, dy)
        arg = (l1[i] ** 2 - l2[i] ** 2 + r * r) / (2 * l1[i] * r) if r > 0 else 2.0
        if abs(arg) > 1:
            return [None] * 8
        legs.append((math.atan2(dy, dx), math.acos(arg)))
    return [[legs[i][0] - sg[i] * legs[i][1] for i in range(3)] for sg in MODES.tolist()]


def jacobians_numpy(robot, q, x, y, alpha):
    """Rows of A (3 arrays (..., 3)) and diag(B) (..., 3), vectorised: q (..., 3), pose broadcast."""
    B0, p, l1 = np.asarray(robot.base), np.asarray(robot.platform), np.asarray(robot.crank)
    c, s = np.cos(alpha)[..., None], np.sin(alpha)[..., None]
    rpx, rpy = c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]
    ax, ay = x[..., None] + rpx, y[..., None] + rpy
    cx, cy = l1 * np.cos(q), l1 * np.sin(q)
    ux, uy = ax - B0[:, 0] - cx, ay - B0[:, 1] - cy
    rows = [np.stack([ux[..., i], uy[..., i], (rpx * uy - rpy * ux)[..., i]], -1) for i in range(3)]
    return rows, cx * uy - cy * ux


def positioning_error_numpy(robot, q, x, y, alpha):
    """RMS positioning error |J_S|_F from A and B, vectorised: q (..., 3), pose broadcast."""
    rows, b = jacobians_numpy(robot, q, x, y, alpha)
    cols = [np.cross(rows[1], rows[2]), np.cross(rows[2], rows[0]), np.cross(rows[0], rows[1])]  # adj(A)
    det = np.sum(rows[0] * cols[0], -1)
    num = sum(b[..., j] ** 2 * (cols[j][..., 0] ** 2 + cols[j][..., 1] ** 2) for j in range(3))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.sqrt(num) / np.abs(det)


def condition_numpy(robot, q, x, y, alpha, length):
    """cond(D J) by the same closed form as jaxik's sweep: eigenvalues of M^T M, M = B^-1 A D^-1."""
    rows, b = jacobians_numpy(robot, q, x, y, alpha)
    with np.errstate(divide="ignore", invalid="ignore"):
        m = np.stack(rows, -2) / b[..., :, None] * np.array([1.0, 1.0, 1.0 / length])
        g = np.einsum("...ki,...kj->...ij", m, m)
        mean = np.trace(g, axis1=-2, axis2=-1) / 3
        a = g - mean[..., None, None] * np.eye(3)
        p = np.sqrt(np.sum(a * a, axis=(-2, -1)) / 6)
        bm = a / np.where(p > 0, p, 1.0)[..., None, None]
        e = lambda i, j: bm[..., i, j]
        det = (e(0, 0) * (e(1, 1) * e(2, 2) - e(1, 2) * e(2, 1)) - e(0, 1) * (e(1, 0) * e(2, 2) - e(1, 2) * e(2, 0))
               + e(0, 2) * (e(1, 0) * e(2, 1) - e(1, 1) * e(2, 0)))  # by components: np.linalg.det is slower
        half = np.clip(det / 2, -1, 1)
        phi = np.arccos(half) / 3
        e1, e3 = mean + 2 * p * np.cos(phi), mean + 2 * p * np.cos(phi + 2 * np.pi / 3)
        return np.where(np.any(b == 0, -1), np.inf, np.sqrt(e1 / np.maximum(e3, 0.0)))


def position_error_scalar(robot, x, y, alpha):
    """min over modes of the RMS error at one (x, y, alpha), scalar style; inf if unreachable."""
    qs = ik_scalar(robot, x, y, alpha)
    if qs[0] is None:
        return math.inf
    q = np.array(qs)
    e = positioning_error_numpy(robot, q, np.full(8, x), np.full(8, y), np.full(8, alpha))
    return float(np.min(e))


def path_rates_numpy(robot, pose, dot, ddot, mode):
    """One mode's q, q_dot, q_ddot along samples (n, 3) in NumPy, the time derivatives of
    A pose' = B q' written out by hand (E the +90 degree rotation, R p the rotated platform point):
    u' = S' + alpha' E R p - q' E (A - B); row' = (u', u'.E R p - alpha' u.R p);
    B_ii' = u'.E (A - B) - q' u.(A - B)."""
    qs, valid = ik_numpy(robot, pose[:, 0], pose[:, 1], pose[:, 2])
    q = qs[:, mode]
    perp = lambda v: np.stack([-v[..., 1], v[..., 0]], -1)
    B0, p, l1 = np.asarray(robot.base), np.asarray(robot.platform), np.asarray(robot.crank)
    c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
    Rp = np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]], -1)          # (n, 3, 2)
    AB = l1[:, None] * np.stack([np.cos(q), np.sin(q)], -1)                            # A - B
    u = pose[:, None, :2] + Rp - B0 - AB
    rows = np.concatenate([u, np.sum(u * perp(Rp), -1, keepdims=True)], -1)            # (n, 3, 3)
    b = np.sum(u * perp(AB), -1)
    q_dot = np.sum(rows * dot[:, None, :], -1) / b
    du = dot[:, None, :2] + dot[:, 2, None, None] * perp(Rp) - q_dot[..., None] * perp(AB)
    drows = np.concatenate([du, (np.sum(du * perp(Rp), -1) - dot[:, 2, None] * np.sum(u * Rp, -1))[..., None]], -1)
    db = np.sum(du * perp(AB), -1) - q_dot * np.sum(u * AB, -1)
    q_ddot = (np.sum(drows * dot[:, None, :] + rows * ddot[:, None, :], -1) - db * q_dot) / b
    return q, valid[:, mode], q_dot, q_ddot


def fk_path_numpy(robot, q, start, iters=8):
    """Newton continuation along axis 0 of q (T, n, 3), vectorised over the n paths: (T, n, 3)."""
    B0, p = np.asarray(robot.base), np.asarray(robot.platform)
    l1, l2 = np.asarray(robot.crank), np.asarray(robot.coupler)
    pose, out = np.array(start, float), np.empty(q.shape)
    for t in range(q.shape[0]):
        A = B0 + l1[:, None] * np.stack([np.cos(q[t]), np.sin(q[t])], -1)                # (n, 3, 2)
        for _ in range(iters):
            c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
            Rp = np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]], -1)
            d = pose[:, None, :2] + Rp - A
            f = np.sum(d * d, -1) - l2 ** 2
            J = 2 * np.concatenate([d, (d[..., 1] * Rp[..., 0] - d[..., 0] * Rp[..., 1])[..., None]], -1)
            pose = pose - np.linalg.solve(J, f[..., None])[..., 0]
        out[t] = pose
    return out


def closure_residuals_numpy(theta, q, pose):
    """Loop-closure residuals (3N,) for calibration parameters theta = (base (6), crank (3),
    coupler (3), platform (6), offsets (3))."""
    B, l1, l2, p, off = theta[:6].reshape(3, 2), theta[6:9], theta[9:12], theta[12:18].reshape(3, 2), theta[18:]
    c, s = np.cos(pose[:, 2:3]), np.sin(pose[:, 2:3])
    a = np.stack([pose[:, :1] + c * p[:, 0] - s * p[:, 1], pose[:, 1:2] + s * p[:, 0] + c * p[:, 1]], -1)
    A = B + l1[:, None] * np.stack([np.cos(q + off), np.sin(q + off)], -1)
    return (np.linalg.norm(a - A, axis=-1) - l2).ravel()

"""Shared benchmark helpers: machine description, timing, tables."""

import json
import os
import platform
import statistics
import subprocess
import sys
import time

import jax
import numpy as np


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            names = [line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    import scipy

    return (f"{cpu}; {os.cpu_count()} cores; {jax.devices()[0].platform} x{len(jax.devices())}; "
            f"Python {sys.version.split()[0]}, jax {jax.__version__}, numpy {np.__version__}, scipy {scipy.__version__}")


def block(out):
    jax.block_until_ready(out)
    return out


def timeit(fn, repeat=5):
    """Median wall time of fn() over ``repeat`` runs (after one warm-up), seconds."""
    block(fn())
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        block(fn())
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def alternate(fns: dict, repeat=5):
    """Time several functions alternately in the same process (median each), seconds."""
    for fn in fns.values():
        block(fn())
    times = {k: [] for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            block(fn())
            times[k].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}


def table(rows, headers):
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(headers)]
    line = lambda r: "| " + " | ".join(str(v).ljust(w) for v, w in zip(r, widths)) + " |"
    out = [line(headers), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    return "\n".join(out + [line(r) for r in rows])


def run_child(code, *args, env=None):
    """Run ``python -c code *args`` in a fresh process; return the JSON its last line prints."""
    out = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True,
                         env=dict(os.environ, **(env or {})), check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def calibration_measurements(robot, m, rng):
    """m noisy measurements (q (m, 3), pose (m, 3)) of a robot 1% off ``robot`` with joint
    offsets of 0.02 rad (the measured angles are the true ones minus the offsets), in mode 0,
    poses in the middle of the paper robot's workspace, pose noise sigma 1e-4."""
    import jaxik

    true = jaxik.Manipulator(**{g: np.asarray(getattr(robot, g)) + rng.normal(0, 0.01, np.shape(getattr(robot, g)))
                                for g in ("base", "crank", "coupler", "platform")})
    offsets = rng.normal(0, 0.02, 3)
    P = np.stack([rng.uniform(0.2, 0.8, 10 * m), rng.uniform(0.1, 0.6, 10 * m), rng.uniform(-0.6, 0.6, 10 * m)], -1)
    sol = jaxik.ik(true, *P.T, mode=0)
    ok = np.asarray(sol.valid)
    return np.asarray(sol.q)[ok][:m] - offsets, P[ok][:m] + rng.normal(0, 1e-4, (m, 3))

"""Shared benchmark helpers: machine description, timing, tables."""

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import jax
import numpy as np


def module_at(rev, name):
    """jaxik/<name>.py as of git revision ``rev``, loaded as the module jaxik.<name>_at_rev
    (relative imports resolve against the current jaxik): the old code, timed in this process."""
    import importlib.util
    import tempfile

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    src = subprocess.run(["git", "show", f"{rev}:jaxik/{name}.py"], cwd=root, check=True, capture_output=True,
                         text=True).stdout
    path = os.path.join(tempfile.mkdtemp(), f"{name}_at_rev.py")
    with open(path, "w") as f:
        f.write(src)
    spec = importlib.util.spec_from_file_location(f"jaxik.{name}_at_rev", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            names = [line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    import scipy

    dev = jax.devices()[0]
    kind = "" if dev.platform == "cpu" else f" ({dev.device_kind})"
    return (f"{cpu}; {os.cpu_count()} cores; {dev.platform}{kind} x{len(jax.devices())}; "
            f"Python {sys.version.split()[0]}, jax {jax.__version__}, numpy {np.__version__}, "
            f"scipy {scipy.__version__}")


PLATFORMS = ("cpu", "gpu", "cuda", "rocm", "tpu")


def add_device_option(ap):
    """``--device PLATFORM``: run jaxik on that JAX platform; baselines stay on the CPU."""
    ap.add_argument("--device", default=None, metavar="PLATFORM", type=str.lower, choices=PLATFORMS,
                    help="JAX platform to run jaxik on: cpu, gpu (CUDA or ROCm), cuda, rocm, tpu "
                         "(default: JAX's default device)")


def positive_int(text):
    """argparse type: an int >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def use_device(platform_name):
    """Select the JAX platform before any array exists (a no-op for None); a platform that is
    missing here exits with a message instead of silently timing the CPU."""
    if platform_name is None:
        return
    jax.config.update("jax_platforms", platform_name)
    try:
        jax.devices()
    except (RuntimeError, AssertionError, ValueError) as err:  # jax raises AssertionError for 'cuda'
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        print(f"--device {platform_name}: this machine has no such JAX platform ({first})", file=sys.stderr)
        raise SystemExit(2) from None


def run(main):
    """Run a benchmark's main(): Ctrl-C ends it with one line and status 130, not a traceback."""
    try:
        main()
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        raise SystemExit(130) from None


def child_env(platform_name):
    """Environment for a benchmark's subprocesses so that they run on the same platform."""
    return {"JAX_PLATFORMS": platform_name} if platform_name else {}


def steady_heap():
    """Keep freed buffers in the process (glibc only; else a no-op), so that each timed call
    reuses memory instead of taking fresh pages from the OS.

    Without this, glibc hands buffers over 32 MiB (and trims the heap) back to the OS after each
    call, and the next call's first touches page-fault: on this project's VM that costs up to
    10x the write-only floor's compute and varies from run to run (measured in benchmarks/ik.py:
    0.7-10 ms for the floor's 19 MB). Returns whether it took effect.
    """
    import ctypes

    try:
        libc = ctypes.CDLL("libc.so.6")
        M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3
        return all(libc.mallopt(k, v) == 1 for k, v in (
            (M_TRIM_THRESHOLD, 2**30), (M_TOP_PAD, 2**26), (M_MMAP_THRESHOLD, 2**25)))
    except (OSError, AttributeError):
        return False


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
    return {k: statistics.median(v) for k, v in alternate_rounds(fns, repeat).items()}


def ratio_rounds(times: dict, num: str, den: str):
    """Median, min and max over rounds of times[num][r] / times[den][r] (from :func:`alternate_rounds`):
    each round's ratio comes from runs seconds apart, so a slow phase of a shared machine cancels."""
    r = [a / b for a, b in zip(times[num], times[den], strict=True)]
    return statistics.median(r), min(r), max(r)


def alternate_rounds(fns: dict, repeat=5):
    """Wall times (seconds) of several functions run alternately, ``repeat`` rounds: {name: [t per round]}."""
    for fn in fns.values():
        block(fn())
    times = {k: [] for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            block(fn())
            times[k].append(time.perf_counter() - t0)
    return times


def table(rows, headers):
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(headers)]
    line = lambda r: "| " + " | ".join(str(v).ljust(w) for v, w in zip(r, widths, strict=True)) + " |"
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

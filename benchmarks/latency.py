"""Time to the first answer: each command in a fresh process, cold (an empty compilation cache)
and warm (the cache filled by an earlier run), and the first call of each main public function
in a fresh process with a warm cache, against the floor of any JAX program measured in the same
run: ``python -c "import jax, jax.numpy as jnp; jnp.zeros(1).block_until_ready()"``.

    python benchmarks/latency.py [--repeat 3] [--no-figures]

Goals on a 2-core CPU: warm ``jaxik ik`` / ``jaxik fk`` for one pose within 2x the floor, cold
within 4x; warm ``jaxik figures`` at most 30 s; the first ``ik_position`` call of a process with
a warm cache at most 1.5 s. Each cache is a temporary folder (JAXIK_CACHE_DIR), never the user's.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

FLOOR = "import jax, jax.numpy as jnp; jnp.zeros(1).block_until_ready()"

COMMANDS = {  # name -> arguments of jaxik (the output folder is the working folder)
    "ik": ["ik", "0.5", "0.3", "pi/4"],
    "fk": ["fk", "-1.1234781432", "0.9109618645", "3.0115624031"],
    "position": ["position", "0.5", "0.3"],
    "sweep (20x20x8)": ["sweep", "--nx", "20", "--ny", "20", "--nalpha", "8", "--out", "s.npz", "--quiet"],
    "figures": ["figures", "--out", "figs", "--quiet"],
}

# A fresh process: import, set up as a user would (x64, the cache), then time one first call.
FIRST_CALL = """
import json, sys, time
t0 = time.perf_counter()
import jax, numpy as np
import jaxik
jaxik.enable_x64()
jaxik.enable_cache()
robot = jaxik.Manipulator.paper()
t1 = time.perf_counter()
call = {
    "ik": lambda: jaxik.ik(robot, 0.5, 0.3, 0.7).q,
    "fk": lambda: jaxik.fk(robot, np.array([-1.1234781432, 0.9109618645, 3.0115624031])).pose,
    "ik_position": lambda: jaxik.ik_position(robot, 0.5, 0.3).q,
    "sweep": lambda: jaxik.sweep(robot, x=(-0.5, 1.5, 20), y=(-0.5, 1.5, 20), alpha=(-3.0, 3.0, 8)).reachable,
    "jacobians": lambda: jaxik.jacobians(robot, np.array([-1.1234781432, 0.9109618645, 3.0115624031]),
                                         0.5, 0.3, np.pi / 4)[0],
}[sys.argv[1]]
jax.block_until_ready(call())
t2 = time.perf_counter()
print(json.dumps({"setup": t1 - t0, "call": t2 - t1}))
"""


def _jaxik():
    exe = Path(sys.executable).with_name("jaxik")  # the console script a user runs
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "jaxik"]


def _timed(argv, env, cwd):
    t = time.perf_counter()
    out = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=cwd)
    wall = time.perf_counter() - t
    if out.returncode != 0:
        raise SystemExit(f"failed ({out.returncode}): {' '.join(argv)}\n{out.stderr[-2000:]}")
    return wall, out.stdout


def _env(cache):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_COMPILATION_CACHE", "JAX_PERSISTENT"))}
    env.pop("JAXIK_NO_CACHE", None)
    env["JAXIK_CACHE_DIR"] = str(cache)
    return env


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per cold/warm measurement (default: 3; figures: 1)")
    ap.add_argument("--no-figures", action="store_true", help="leave out jaxik figures (about 1-2 minutes cold)")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="jaxik-latency-"))
    try:
        _run(args, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _run(args, work):
    from _common import machine

    print(machine())
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average at start: {load:.2f}")
    med = statistics.median
    floor = med(_timed([sys.executable, "-c", FLOOR], _env(work / "none"), work)[0] for _ in range(args.repeat))
    rows = []
    goals = {"ik": (2, 4), "fk": (2, 4)}
    for name, cmd in COMMANDS.items():
        if name == "figures" and args.no_figures:
            continue
        n = 1 if name == "figures" else args.repeat
        cold = []
        for k in range(n):
            cache = work / f"cold-{name.split()[0]}-{k}"
            cold.append(_timed(_jaxik() + cmd, _env(cache), work)[0])
        warm = [_timed(_jaxik() + cmd, _env(cache), work)[0] for _ in range(n)]
        rows.append((f"jaxik {name}", med(cold), med(warm), goals.get(name)))
    # The first call of each public function, in a fresh process, cold then warm.
    calls = []
    for name in ("ik", "fk", "ik_position", "sweep", "jacobians"):
        cache = work / f"call-{name}"
        cold = json.loads(_timed([sys.executable, "-c", FIRST_CALL, name], _env(cache), work)[1])
        warm = [json.loads(_timed([sys.executable, "-c", FIRST_CALL, name], _env(cache), work)[1])
                for _ in range(args.repeat)]
        calls.append((name, cold["call"], med(w["call"] for w in warm), med(w["setup"] for w in warm)))
    print(f"load average at end: {os.getloadavg()[0]:.2f}" if hasattr(os, "getloadavg") else "")
    print(f"\nfloor (import jax, one tiny kernel), fresh process: {floor:.2f} s (median of {args.repeat})\n")
    print("| command, one fresh process | cold (empty cache) | warm | cold / floor | warm / floor | goal |")
    print("|---|---|---|---|---|---|")
    for name, cold, warm, goal in rows:
        if goal:
            text = (f"warm <= {goal[0]}x: {'met' if warm <= goal[0] * floor else 'not met'}; "
                    f"cold <= {goal[1]}x: {'met' if cold <= goal[1] * floor else 'not met'}")
        elif name == "jaxik figures":
            text = f"warm <= 30 s: {'met' if warm <= 30 else 'not met'}"
        else:
            text = ""
        print(f"| `{name}` | {cold:.2f} s | {warm:.2f} s | {cold / floor:.1f}x | {warm / floor:.1f}x | {text} |")
    print("\n| first call in a fresh process | cold cache | warm cache | import + x64 + cache (warm) | goal |")
    print("|---|---|---|---|---|")
    for name, cold, warm, setup in calls:
        goal = f"<= 1.5 s: {'met' if warm <= 1.5 else 'not met'}" if name == "ik_position" else ""
        print(f"| `jaxik.{name}` | {cold:.2f} s | {warm:.2f} s | {setup:.2f} s | {goal} |")


if __name__ == "__main__":
    main()

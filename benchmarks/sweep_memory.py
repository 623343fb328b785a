"""Peak resident memory of the command-line sweep, run in a fresh process.

python benchmarks/sweep_memory.py [--nx 1000 --ny 1000 --nalpha 100] [--no-error-maps] [--repeat 1]

Runs ``python -m jaxik sweep ... --out FILE`` in a subprocess that reports its own peak
(VmHWM via jaxik._io.peak_rss_mb, at exit) and, from a sampler thread, the peak of each phase
(import, the sweep itself, saving, the summary). Not a timed test: the 10^8-pose default takes
a minute or more on 2 cores.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

from _common import machine, table

CHILD = r"""
import json, sys, threading, time
phase, peaks = ["import"], {}
def rss():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
def sample():
    while True:
        p = phase[0]
        peaks[p] = max(peaks.get(p, 0.0), rss())
        time.sleep(0.005)
threading.Thread(target=sample, daemon=True).start()
import jaxik._workspace as W, jaxik.cli as C
from jaxik._io import peak_rss_mb
def wrap(obj, name, label):
    f = getattr(obj, name)
    def g(*a, **k):
        phase[0] = label
        try:
            return f(*a, **k)
        finally:
            phase[0] = "rest"
    setattr(obj, name, g)
wrap(W, "_run_sweep", "sweep"); wrap(W.Workspace, "save", "save"); wrap(W.Workspace, "summary", "summary")
phase[0] = "start"
t0 = time.perf_counter()
code = C.main(sys.argv[1:])
wall = time.perf_counter() - t0
time.sleep(0.02)
print(json.dumps({"code": code, "wall_s": wall, "peak_mib": peak_rss_mb(), "phases": peaks}))
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--nx", type=int, default=1000)
    ap.add_argument("--ny", type=int, default=1000)
    ap.add_argument("--nalpha", type=int, default=100)
    ap.add_argument("--no-error-maps", action="store_true")
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    print(f"# machine: {machine()}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "big.npz")
        cmd = ["sweep", "--nx", str(args.nx), "--ny", str(args.ny), "--nalpha", str(args.nalpha), "--out", out,
               "--quiet"] + (["--no-error-maps"] if args.no_error_maps else [])
        for _ in range(args.repeat):
            res = subprocess.run([sys.executable, "-c", CHILD, *cmd], capture_output=True, text=True, check=True)
            r = json.loads(res.stdout.strip().splitlines()[-1])
            assert r["code"] == 0, res.stderr[-2000:]
            ph = r["phases"]
            rows.append((f"{args.nx} x {args.ny} x {args.nalpha}", not args.no_error_maps, f"{r['wall_s']:.1f}",
                         f"{r['peak_mib']:.0f}", *(f"{ph.get(k, float('nan')):.0f}" for k in ("start", "sweep", "save",
                                                                                                "summary"))))
            size = os.path.getsize(out) / 2 ** 20
    print(f"# jaxik sweep in a subprocess; peak RSS (VmHWM) and each phase's peak, MiB; file {size:.0f} MiB")
    print(table(rows, ["grid", "error maps", "wall s", "peak MiB", "imported", "sweep", "save", "summary"]))


if __name__ == "__main__":
    main()

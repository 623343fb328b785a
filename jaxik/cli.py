"""The ``jaxik`` command line: ik, fk, position, sweep, calibrate, figures.

Bad input exits with status 2 and a one-line message; nothing partial is written.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import re
import signal
import sys
import zipfile
import zlib
from pathlib import Path

#: jaxik.CALIBRATION_PARAMETERS, spelled out so that building the parser imports no JAX.
CALIBRATION_GROUPS = ("base", "crank", "coupler", "platform", "offsets")


class UsageError(Exception):
    """A user mistake: reported in one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2, no usage dump
        raise UsageError(message)

    def _parse_optional(self, arg_string):
        # A leading '-' that starts a number ('-pi/4', '-1e-3', '-.5') is a value, not an option.
        if arg_string.startswith("-") and arg_string not in self._option_string_actions:
            try:
                parse_number(arg_string, degrees=True)
            except ValueError:
                pass
            else:
                return None
        return super()._parse_optional(arg_string)


class _Version(argparse.Action):
    """--version, importing jaxik (and so JAX) only when asked."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from . import __version__

        print(f"jaxik {__version__}")
        parser.exit()


def _finite(text, degrees=False):
    try:
        v = parse_number(text, degrees=degrees)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return v


def _angle(text):
    """An angle: radians, or degrees with the suffix deg (30deg); returned in radians."""
    return _finite(text, degrees=True)


def _seconds(text):
    """A duration in seconds (a positive finite number)."""
    v = _finite(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return v


_NUMBER = r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
_TOKEN = re.compile(rf"\s*(?:({_NUMBER})|(pi|\u03c0)|([-+*/]))", re.ASCII | re.IGNORECASE)


_DEGREES = re.compile(r"\s*(?:deg|\u00b0)\s*\Z", re.ASCII | re.IGNORECASE)


def parse_number(text: str, degrees: bool = False) -> float:
    """A float written as a number or ``pi`` (also ``π``), with an optional sign on each factor,
    multiplied or divided: '0.5', '-1e-3', 'pi/4', '-3*pi/4', '2*pi/3'. Nothing else (no sums,
    no brackets, no '2pi': write '2*pi'); never evaluated as code. With ``degrees`` (an angle),
    a trailing ``deg`` (or ``°``; a space before it allowed) gives degrees, returned in
    radians: '30deg', '-45deg', '90/4deg', '30 deg'; without pi ('pi/6' is radians already).
    ValueError otherwise."""
    if not isinstance(text, str):
        raise ValueError(f"not a number: {text!r}")
    unit = _DEGREES.search(text)
    if unit is not None and unit.start() > 0:
        if not degrees:
            raise ValueError(f"not a number: {text!r} (deg is for angles; this is a length or a count)")
        body = text[:unit.start()]
        value = parse_number(body)
        if re.search(r"pi|\u03c0", body, re.IGNORECASE):
            raise ValueError(f"not an angle: {text!r} (write degrees or pi, not both: 30deg or pi/6)")
        return math.radians(value)
    pos, end, tokens = 0, len(text.rstrip()), []
    while pos < end:
        m = _TOKEN.match(text, pos)
        if not m:
            raise ValueError(f"not a number: {text!r} (write a number or pi, with * and /: -3*pi/4)")
        tokens.append(m.group(1) or m.group(2) or m.group(3))
        pos = m.end()
    value, i, op = 1.0, 0, "*"
    while True:
        sign = 1.0
        if i < len(tokens) and tokens[i] in "+-":
            sign = -1.0 if tokens[i] == "-" else 1.0
            i += 1
        if i == len(tokens) or tokens[i] in "+-*/":
            raise ValueError(f"not a number: {text!r} (write a number or pi, with * and /: -3*pi/4)")
        factor = sign * (math.pi if tokens[i].lower() in ("pi", "\u03c0") else float(tokens[i]))
        i += 1
        if op == "*":
            value *= factor
        elif factor == 0:
            raise ValueError(f"division by zero in {text!r}")
        else:
            value /= factor
        if i == len(tokens):
            return value
        if tokens[i] not in "*/":
            raise ValueError(f"not a number: {text!r} (products and quotients only, like -3*pi/4; "
                             "write 2*pi, not 2pi)")
        op, i = tokens[i], i + 1


def _positive_int(text):
    if not re.fullmatch(r"\s*[+-]?[0-9]+\s*", text, re.ASCII):
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}")
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be positive, got {v}")
    return v


#: figures --resolution bounds: contours need a few points; 1001 is already ~70x the default's work.
MIN_RESOLUTION, MAX_RESOLUTION = 5, 1001


def _resolution(text):
    v = _positive_int(text)
    if not MIN_RESOLUTION <= v <= MAX_RESOLUTION:
        raise argparse.ArgumentTypeError(f"must be in {MIN_RESOLUTION}..{MAX_RESOLUTION}, got {v}")
    return v


def _add_robot_args(p):
    g = p.add_argument_group("robot (default: the paper robot, s = l1 = l2 = 1, l3 = 0.3; lengths in any "
                             "one unit, used for every position too)")
    g.add_argument("--robot", metavar="TOML", help="geometry file (docs/robot-files.md; "
                   "default: none)")
    g.add_argument("--base-side", type=_finite, metavar="S", help="symmetric robot: base side s, length (default 1)")
    g.add_argument("--crank", type=_finite, metavar="L1", help="symmetric robot: crank length l1 (default 1)")
    g.add_argument("--coupler", type=_finite, metavar="L2", help="symmetric robot: coupler length l2 (default 1)")
    g.add_argument("--platform-radius", type=_finite, metavar="L3",
                   help="symmetric robot: platform circumradius l3, length (default 0.3)")
    p.add_argument("--float32", action="store_true", help="compute in float32 (default: float64)")


def load_robot(args):
    import jaxik

    flags = {k: getattr(args, k) for k in ("base_side", "crank", "coupler", "platform_radius")}
    given = {k: v for k, v in flags.items() if v is not None}
    try:
        if args.robot is not None:
            if given:
                raise UsageError("give either --robot or the symmetric-robot flags, not both")
            return robot_from_toml(args.robot)
        if given:
            return jaxik.Manipulator.symmetric(**given)
        return jaxik.Manipulator.paper()
    except ValueError as err:
        raise UsageError(str(err)) from None


def robot_from_toml(path):
    """A Manipulator from a robot file (see :meth:`jaxik.Manipulator.from_toml`); UsageError if bad."""
    import jaxik

    try:
        return jaxik.Manipulator.from_toml(path)
    except FileNotFoundError as err:
        raise UsageError(f"{err.strerror}: {err.filename}") from None
    except ValueError as err:
        raise UsageError(str(err)) from None


def _setup_jax(args):
    # One XLA device: its fused loops already use every core. Two forced host devices made the
    # 10^8-pose sweeps 8-22% faster on 2 cores but the figures job 56 -> 73 s slower
    # (benchmarks/README.md). XLA_FLAGS from the user still apply.
    import jax

    if not getattr(args, "float32", False):
        jax.config.update("jax_enable_x64", True)


def _fmt(v, f32=False):
    """A number of a table: float64 to 10 decimals, float32 to float32's shortest repr."""
    if v != v:
        return "nan"
    if f32:
        import numpy as np

        return str(np.float32(v))
    return f"{v: .10f}"


def _single(args, command):
    """One input row (1, k) from the positional values."""
    import numpy as np

    return np.array([[getattr(args, n) for n in INPUT_COLUMNS[command]]], float)


def _inputs(args, command):
    """The chunk iterator of --input, or of the one positional input."""
    if args.input is not None:
        return _input_chunks(args.input, INPUT_COLUMNS[command])
    return iter([_single(args, command)])


def cmd_ik(args):
    import numpy as np

    import jaxik

    _batch_args(args, "ik")
    robot = load_robot(args)
    if args.input is not None or _output_format(args) != "table" or args.out:
        return _run_rows(args, "ik", robot, _inputs(args, "ik"))
    f32 = bool(args.float32)
    sol = jaxik.ik(robot, args.x, args.y, args.alpha, reasons=True)
    print(f"# ik at x={args.x} y={args.y} alpha={args.alpha} (radians)")
    w = 14
    print(f"{'mode':>4} {'signs':>6} {'valid':>5} {'q1':>{w}} {'q2':>{w}} {'q3':>{w}}  reason")
    reasons = _reason_text(np.asarray(sol.failed))
    for m, signs in enumerate(jaxik.MODES):
        if (args.mode is not None and m != args.mode) or (args.valid_only and not bool(sol.valid[m])):
            continue
        s = "".join("+" if v > 0 else "-" for v in signs)
        q = np.asarray(sol.q[m])
        line = f"{m:>4} {s:>6} {str(bool(sol.valid[m])):>5} " + " ".join(f"{_fmt(v, f32):>{w}}" for v in q)
        print((line + ("  " + reasons[m] if reasons[m] else "")).rstrip())
    margin = ", ".join(f"{v:.6g}" for v in np.asarray(sol.margin))
    print(f"# reach margins per leg: {margin}")
    return 0


def cmd_fk(args):
    import numpy as np

    import jaxik

    _batch_args(args, "fk")
    robot = load_robot(args)
    if args.input is not None or _output_format(args) != "table" or args.out:
        return _run_rows(args, "fk", robot, _inputs(args, "fk"))
    f32 = bool(args.float32)
    dk = jaxik.fk(robot, np.array([args.q1, args.q2, args.q3]))
    exists = np.all(np.isfinite(np.asarray(dk.pose)), -1)
    valid = np.asarray(dk.valid)
    reasons = _reason_text(np.asarray(dk.failed))
    print(f"# fk at q=({args.q1}, {args.q2}, {args.q3}) (joint readings, radians): {int(exists.sum())} assembly "
          f"modes, {int(valid.sum())} valid")
    w = 14
    print(f"{'k':>2} {'x':>{w}} {'y':>{w}} {'alpha':>{w}} {'valid':>5}  reason")
    for k in np.flatnonzero(exists & valid if args.valid_only else exists):
        line = f"{k:>2} " + " ".join(f"{_fmt(v, f32):>{w}}" for v in np.asarray(dk.pose[k])) + f" {str(bool(valid[k])):>5}"
        print((line + ("  " + reasons[k] if reasons[k] else "")).rstrip())
    return 0


def _position_kwargs(args):
    kw = {"method": args.method, "mode": args.mode, "criterion": args.criterion}
    if args.method == "hold":
        kw["q1"] = args.q1
    if args.reference is not None:
        kw["reference"] = args.reference
    return kw


def cmd_position(args):
    import numpy as np

    import jaxik

    if args.method == "hold" and args.q1 is None:
        raise UsageError("--method hold needs --q1")
    if args.method != "hold" and args.q1 is not None:
        raise UsageError(f"--q1 applies to --method hold only (the {args.method} method chooses q1)")
    if args.criterion == "reference" and args.reference is None:
        raise UsageError("--criterion reference needs --reference ALPHA")
    if args.criterion != "reference" and args.reference is not None:
        raise UsageError("--reference applies to --criterion reference only")
    _batch_args(args, "position")
    robot = load_robot(args)
    try:
        from ._criteria import resolve_criterion

        resolve_criterion(args.criterion, robot)  # before any work
    except ValueError as err:
        raise UsageError(str(err)) from None
    if args.input is not None or _output_format(args) != "table" or args.out:
        return _run_rows(args, "position", robot, _inputs(args, "position"))
    try:
        pos = jaxik.ik_position(robot, args.x, args.y, **_position_kwargs(args))
    except ValueError as err:
        raise UsageError(str(err)) from None
    f32 = bool(args.float32)
    if not bool(pos.valid):
        if args.valid_only:
            return 0
        print(f"# position x={args.x} y={args.y} method={args.method}: no configuration: "
              f"{_position_reason(robot, args, args.x, args.y)}")
        return 0
    q = np.asarray(pos.q)
    print(f"# position x={args.x} y={args.y} method={args.method} rule={jaxik.RULES[int(pos.rule)]}")
    print(f"alpha {_fmt(float(pos.alpha), f32)}  mode {int(pos.mode)}  cost({args.criterion}) "
          f"{float(pos.cost):.{9 if f32 else 10}g}")
    print("q     " + " ".join(_fmt(v, f32) for v in q))
    return 0


def _position_reason(robot, args, x, y) -> str:
    """Why the position-only rule found nothing at (x, y), in words."""
    import numpy as np

    mode = "" if args.mode is None else f" in mode {args.mode}"
    if args.method == "optimal":
        return f"no orientation reaches this point{mode} (within the joint limits, if any)"
    b1, l1, l2 = np.asarray(robot.base[0]), float(robot.crank[0]), float(robot.coupler[0])
    l3 = float(np.linalg.norm(np.asarray(robot.platform[0])))
    lo, hi = abs(l2 - l3), l2 + l3
    s = np.array([x, y])
    d1 = float(np.linalg.norm(s - b1))
    crank_ok = lo <= abs(d1 - l1) <= hi
    ranges = [f"[{max(l1 - hi, 0):.4g}, {max(l1 - lo, 0):.4g}]", f"[{l1 + lo:.4g}, {l1 + hi:.4g}]"]
    crank = (f"the crank rule (crank 1 pointed at S) needs |S - B_1| in {' or '.join(ranges)} on this robot "
             f"(here {d1:.4g})" if not crank_ok else
             f"with crank 1 pointed at S, legs 2 and 3 reach at neither chain orientation{mode}")
    if args.method == "crank":
        return crank + "; --method optimal chooses the orientation freely"
    offset = 0.0 if robot.joint_offsets is None else float(np.asarray(robot.joint_offsets)[0])
    q1 = args.q1 + offset  # the crank's absolute angle
    a = b1 + l1 * np.array([np.cos(q1), np.sin(q1)])
    sa = float(np.linalg.norm(s - a))
    held = (f"crank 1 held at q1 = {args.q1:.6g} needs |S - A_1| in [{lo:.4g}, {hi:.4g}] (here {sa:.4g})"
            if not lo <= sa <= hi else f"with crank 1 held at q1, legs 2 and 3 do not reach{mode}")
    return f"{held}, and, as the fallback, {crank}; --method optimal chooses the orientation freely"


def _output_file(name, suffix) -> Path:
    """--out as a Path with ``suffix``: not a folder, in a writable folder (created if needed);
    checked before any work. A symlink is kept: the write replaces its target."""
    from ._io import output_target

    out = Path(name)
    if out.suffix != suffix:
        raise UsageError(f"--out must end in {suffix}, got {name}")
    try:
        output_target(out)
    except ValueError as err:
        raise UsageError(f"--out: {err}") from None
    return out


def cmd_sweep(args):
    import jaxik

    from ._workspace import default_box

    if args.alpha[1] - args.alpha[0] > 2 * math.pi * (1 + 1e-12):
        _check_orientation_range(*args.alpha, "sweep: --alpha")
    part = _start_distributed(args)  # before anything touches JAX's devices
    robot = load_robot(args)
    out = _output_file(args.out, ".npz")
    if part is not None:
        out = _part_path(out, *part)
    box = default_box(robot)  # the robot's whole reach, where --x / --y are not given
    x = args.x if args.x is not None else box[:2]
    y = args.y if args.y is not None else box[2:]
    try:
        ws = jaxik.sweep(robot, x=(x[0], x[1], args.nx), y=(y[0], y[1], args.ny),
                         alpha=(args.alpha[0], args.alpha[1], args.nalpha), modes=args.modes,
                         error_maps=not args.no_error_maps, progress=not args.quiet,
                         dtype="float32" if args.float32 else "float64", part=part)
    except ValueError as err:
        raise UsageError(str(err)) from None
    ws.save(out)
    s = ws.summary()
    per_mode = " ".join(f"{m}:{v:.3f}" for m, v in s["reachable_per_mode"].items())
    if math.isnan(ws.cell_area):
        areas = "areas undefined (one point along x or y: no cell width)"
    else:
        areas = f"maximal area {s['maximal_area']:.4g}, dexterous area {s['dexterous_area']:.4g}"
    print(f"sweep: {s['poses']} poses in {s['seconds']:.2f} s ({s['poses'] / max(s['seconds'], 1e-9):.3g} poses/s); "
          f"reachable any mode {s['reachable_any']:.3f}; per mode {per_mode}; {areas}; wrote {out}")
    if part is not None and part[0] == 0:
        print(f"sweep: part {part[0]} of {part[1]} (x rows {ws.part[2]}..{ws.part[2] + len(ws.x) - 1} of {ws.part[3]}); "
              f"join the parts with: jaxik merge {_part_path(args.out, '*', part[1])} --out {args.out}")
    if part is None and s["touches_edge"]:
        print(f"jaxik: warning: reachable cells touch the edge of the grid (x {x[0]:.4g}..{x[1]:.4g}, y {y[0]:.4g}.."
              f"{y[1]:.4g}): the maps and areas may be cut off; widen --x / --y", file=sys.stderr)
    return 0


#: sweep --connect-timeout: the default and the largest, seconds; JAX's own deadline is set this
#: much later, so that ours ends the wait.
CONNECT_TIMEOUT, MAX_CONNECT_TIMEOUT, CONNECT_GRACE = 60.0, 86400.0, 30


def _start_distributed(args):
    """Start jax.distributed for ``sweep --distributed`` / ``--coordinator``; return this
    process's (index, count), or None for a one-process sweep."""
    manual = (args.coordinator, args.num_processes, args.process_id)
    if not args.distributed and all(v is None for v in manual):
        if args.connect_timeout is not None:
            raise UsageError("--connect-timeout applies to --distributed or --coordinator only")
        return None
    if any(v is not None for v in manual) and any(v is None for v in manual):
        raise UsageError("--coordinator, --num-processes and --process-id go together (or use --distributed "
                         "alone, which finds them from SLURM and similar launchers)")
    if args.process_id is not None and not 0 <= args.process_id < args.num_processes:
        raise UsageError(f"--process-id must be in 0..{args.num_processes - 1}, got {args.process_id}")
    if args.connect_timeout is None:
        args.connect_timeout = CONNECT_TIMEOUT
    if not 0 < args.connect_timeout <= MAX_CONNECT_TIMEOUT:
        raise UsageError(f"--connect-timeout must be in (0, {MAX_CONNECT_TIMEOUT}] seconds, got "
                         f"{args.connect_timeout:g}")
    import threading

    import jax

    kw = {} if args.coordinator is None else dict(coordinator_address=args.coordinator,
                                                  num_processes=args.num_processes, process_id=args.process_id)
    # JAX's own deadline aborts the process (a C++ check failure, status 134), and its wait
    # blocks signals: wait in a thread instead, on a deadline of ours that comes first.
    kw["initialization_timeout"] = int(math.ceil(args.connect_timeout)) + CONNECT_GRACE
    done = {}

    def connect():
        try:
            jax.distributed.initialize(**kw)
        except BaseException as err:  # handed to the main thread
            done["error"] = err
        done["ok"] = True

    worker = threading.Thread(target=connect, name="jaxik-connect", daemon=True)
    worker.start()
    worker.join(args.connect_timeout)  # Ctrl-C and SIGTERM are handled while waiting
    if worker.is_alive():
        sys.stdout.flush()
        peers = "the coordinator and the other processes" if args.process_id != 0 else "the other processes"
        print(f"jaxik: error: sweep: {peers} did not connect within --connect-timeout {args.connect_timeout:g} s "
              f"(coordinator {args.coordinator or 'from the launcher'}); nothing written", file=sys.stderr)
        sys.stderr.flush()
        os._exit(1)  # the connecting thread cannot be stopped, and would abort the process later
    err = done.get("error")
    if isinstance(err, (ValueError, RuntimeError)):
        raise UsageError(f"jax.distributed.initialize: {err}") from None
    if err is not None:
        raise err
    return jax.process_index(), jax.process_count()


def _part_path(out, index, count):
    """The file process ``index`` of ``count`` writes for ``--out out``: NAME.partKofN.npz."""
    out = Path(out)
    return out.with_name(f"{out.stem}.part{index}of{count}{out.suffix or '.npz'}")


def cmd_merge(args):
    from ._workspace import Workspace

    out = _output_file(args.out, ".npz")
    parts = []
    for path in args.parts:
        if not Path(path).is_file():
            raise UsageError(f"part not found or not a file: {path}")
        try:
            parts.append(Workspace.load(path))
        except ValueError as err:
            raise UsageError(str(err)) from None
    try:
        ws = Workspace.merge(parts)
    except ValueError as err:
        raise UsageError(str(err)) from None
    ws.save(out)
    nx, ny, na = ws.reachable.shape
    print(f"merge: {len(parts)} parts, {nx} x {ny} x {na} poses, slowest part {ws.seconds:.2f} s; wrote {out}")
    return 0


def cmd_figures(args):
    try:
        from . import plot
    except ImportError as err:
        raise UsageError(f"figures need matplotlib (pip install 'jaxik[plot]'): {err}") from None
    import contextlib

    from ._io import output_folder, output_target

    robot = load_robot(args)
    with contextlib.ExitStack() as stack:  # a failed run leaves no folder it created
        try:
            folder = stack.enter_context(output_folder(args.out))
            for name, _ in plot.paper_figures(robot, args.resolution):
                output_target(folder / name)
        except ValueError as err:
            raise UsageError(f"--out: {err}") from None
        written = plot.write_all(robot, folder, resolution=args.resolution, progress=not args.quiet)
    print(f"figures: wrote {len(written)} files to {folder}")
    return 0


#: The longest line of a CSV input, in characters (newline included): a longer one (a binary
#: file, /dev/zero) is refused with its line number instead of being read on without bound.
MAX_LINE_CHARS = 1 << 20
#: The most rows a command that holds the whole file (calibrate, animate) reads.
MAX_WHOLE_FILE_ROWS = 10 ** 6

_CELL = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)


def _csv_columns(path, required, optional=(), max_rows=MAX_WHOLE_FILE_ROWS):
    """The columns ``required`` and those of ``optional`` the header names, (N, k), from a whole
    CSV, read by the batch reader (:func:`_input_chunks`: the same header, cell and line rules),
    at most ``max_rows`` rows."""
    import numpy as np

    chunks = _input_chunks(str(path), tuple(required), optional=tuple(optional), max_rows=max_rows)
    next(chunks)                                     # the header
    parts = list(chunks)
    return np.concatenate(parts) if parts else np.zeros((0, len(required)))


#: The most measurements ``jaxik calibrate`` reads: its Jacobian has 3 rows per measurement and a
#: column per parameter, plus one per measurement where only positions were measured (dense).
CALIBRATION_MAX_MEASUREMENTS = 100_000
CALIBRATION_MAX_POSITIONS_ONLY = 4000


def _npz_measurements(path):
    """(q, pose) of a measurement .npz, the headers checked (real numbers, sizes as stored, at
    most CALIBRATION_MAX_MEASUREMENTS rows) before anything is read."""
    import numpy as np

    zf, members = _npz_open(path, ("q", "pose"))
    try:
        shapes = {n: m[2] for n, m in members.items()}
        rows = max((s[0] if s else 1) for s in shapes.values())
        if rows > CALIBRATION_MAX_MEASUREMENTS:
            raise UsageError(f"{path}: {rows} measurements; at most {CALIBRATION_MAX_MEASUREMENTS} are read")
        out = []
        for n in ("q", "pose"):
            fh, dtype, shape, fortran = members[n]
            data = fh.read(math.prod(shape) * dtype.itemsize)
            if len(data) != math.prod(shape) * dtype.itemsize:
                raise UsageError(f"{path}: array {n} ends early (truncated file)")
            out.append(np.frombuffer(data, dtype).reshape(shape, order="F" if fortran else "C").astype(float))
        return out
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, zlib.error) as err:
        raise UsageError(f"{path}: not a readable .npz: {err}") from None
    finally:
        for fh, *_ in members.values():
            fh.close()
        zf.close()


def read_measurements(path):
    """(q (N, 3), pose (N, 3) or (N, 2)) from a CSV with a header naming q1 q2 q3 x y and, if
    measured, alpha (any order, other columns ignored; UTF-8, a byte-order mark allowed) or
    an .npz holding real arrays q and pose; at most CALIBRATION_MAX_MEASUREMENTS rows, or
    CALIBRATION_MAX_POSITIONS_ONLY without alpha."""
    path = Path(path)
    if not path.exists():
        raise UsageError(f"measurement file not found: {path}")
    if not path.is_file():
        raise UsageError(f"measurement file {path} is not a regular file")
    try:
        if path.suffix == ".npz":
            q, pose = _npz_measurements(path)
        else:
            table = _csv_columns(path, ("q1", "q2", "q3", "x", "y"), ("alpha",),
                                 max_rows=CALIBRATION_MAX_MEASUREMENTS)
            q, pose = table[:, :3], table[:, 3:]
    except OSError as err:
        raise UsageError(f"cannot read {path}: {err.strerror}") from None
    except UnicodeDecodeError:
        raise UsageError(f"{path}: not a UTF-8 text file (CSV) nor an .npz") from None
    except (ValueError, zipfile.BadZipFile) as err:
        raise UsageError(f"{path}: {err}") from None
    if pose.ndim == 2 and pose.shape[1] == 2 and len(pose) > CALIBRATION_MAX_POSITIONS_ONLY:
        raise UsageError(f"{path}: {len(pose)} measurements of positions only (no alpha); at most "
                         f"{CALIBRATION_MAX_POSITIONS_ONLY} are fitted (each adds an unknown orientation)")
    return q, pose


def robot_to_toml(robot, comments=()) -> str:
    """The TOML text :func:`robot_from_toml` reads back (floats written to round-trip exactly)."""
    return robot.to_toml(comments=comments)


#: A calibration corrects a design, it does not redraw it: a link length, base side or platform
#: side that changes by more than this factor from the nominal design is implausible.
CALIBRATION_MAX_LENGTH_FACTOR = 2.0
#: Base points closer than this fraction of the nominal base's smallest side coincide.
CALIBRATION_MIN_BASE_FRACTION = 1e-3
#: An RMS loop-closure residual above this fraction of the mean link length (crank, coupler)
#: is a failed fit, far above any measurement noise.
CALIBRATION_MAX_RELATIVE_RMS = 1e-2


def _sides(points):
    """(3,) distances between the three points of a (3, 2) array: 1-2, 2-3, 3-1."""
    import numpy as np

    return np.linalg.norm(points - np.roll(points, -1, axis=0), axis=1)


def calibration_problems(nominal, cal, q, pose) -> list:
    """Why a calibration result is not a plausible robot (empty if it is): not converged,
    lengths changed by more than CALIBRATION_MAX_LENGTH_FACTOR, base points coinciding, an RMS
    residual above CALIBRATION_MAX_RELATIVE_RMS of the mean link length; a crank or coupler
    length <= 0 (the fit is unconstrained) counts as infinitely far off. (A fit worse than the
    nominal design in absolute terms cannot happen: Levenberg-Marquardt takes descending steps
    only; a worse fit relative to the robot's size needs its lengths to shrink, caught above.)"""
    import numpy as np

    new = cal.robot
    problems = [] if cal.converged else [f"not converged after {cal.iterations} iterations"]
    for name, old_v, new_v in (("crank lengths", nominal.crank, new.crank),
                               ("coupler lengths", nominal.coupler, new.coupler),
                               ("base sides", _sides(np.asarray(nominal.base)), _sides(np.asarray(new.base))),
                               ("platform sides", _sides(np.asarray(nominal.platform)),
                                _sides(np.asarray(new.platform)))):
        old_v, new_v = np.asarray(old_v, float), np.asarray(new_v, float)
        ok = old_v > 0
        with np.errstate(divide="ignore", invalid="ignore"):  # a length <= 0 is infinitely off
            ratio = np.where(new_v[ok] > 0, new_v[ok] / old_v[ok], np.inf)
            factor = float(np.max(np.maximum(ratio, 1 / ratio), initial=1.0))
        if not factor <= CALIBRATION_MAX_LENGTH_FACTOR:
            problems.append(f"{name} off the nominal by a factor of {factor:.3g}")
    base_sides = _sides(np.asarray(new.base, float))
    if np.min(base_sides) < CALIBRATION_MIN_BASE_FRACTION * np.min(_sides(np.asarray(nominal.base, float))):
        problems.append("base points coincide")
    scale = float(np.mean(np.concatenate([np.asarray(new.crank, float), np.asarray(new.coupler, float)])))
    relative = float(cal.rms) / scale if scale > 0 else math.inf
    if not relative <= CALIBRATION_MAX_RELATIVE_RMS:
        problems.append(f"rms residual {float(cal.rms):.3g}, {100 * relative:.3g}% of the mean link length")
    hint = _degrees_hint(q, pose)
    if problems and hint:
        problems.append(hint)
    return problems


def _degrees_hint(q, pose) -> str:
    """'angles up to ... read: degrees? ...' where the measured angles exceed a turn, else ''."""
    import numpy as np

    angles = np.abs(np.concatenate([np.ravel(q), np.ravel(np.asarray(pose)[:, 2:])]))
    if np.max(angles, initial=0.0) > 2 * math.pi + 0.5:
        return f"angles up to {np.max(angles):.4g} read: degrees? angles are radians"
    return ""


def cmd_calibrate(args):
    import numpy as np

    import jaxik

    from ._io import atomic_path

    robot = load_robot(args)
    out = _output_file(args.out, ".toml")
    q, pose = read_measurements(args.data)
    try:
        cal = jaxik.calibrate(robot, q.astype(np.float32) if args.float32 else q,
                              pose.astype(np.float32) if args.float32 else pose, params=args.params)
    except ValueError as err:
        if str(err).startswith("calibrate:"):  # the inputs, checked before the fit
            raise UsageError(str(err)) from None
        # The fit itself left the robots (a length <= 0, base points coinciding): a refused
        # result, like an implausible one, that not even --force can write.
        hint = _degrees_hint(q, pose)
        sys.stdout.flush()
        print(f"jaxik: error: implausible calibration: the fit is no robot ({err})"
              + (f"; {hint}" if hint else "") + "; nothing written (not even with --force)", file=sys.stderr)
        return 1
    if cal.rank < len(cal.singular_values):
        raise UsageError(f"the measurements determine only {cal.rank} of {len(cal.singular_values)} parameter "
                         "combinations (vary the orientation and the configurations, or estimate fewer groups "
                         "with --params); nothing written")
    offsets = np.asarray(cal.offsets, float)
    problems = calibration_problems(robot, cal, q, pose)
    if cal.alpha is not None:
        print(f"calibrate: positions only: {len(q)} orientations estimated too (median std "
              f"{float(np.median(cal.std['alpha'])):.2g} rad)")
    print(f"calibrate: {len(q)} measurements, {cal.iterations} iterations, converged {cal.converged}, "
          f"rank {cal.rank} of {len(cal.singular_values)}, rms residual {float(cal.rms):.3g}")
    for g, std in ((g, v) for g, v in cal.std.items() if g != "alpha"):
        value = offsets if g == "offsets" else np.asarray(getattr(cal.robot, g))
        print(f"  {g:<9} " + " ".join(f"{v: .9f}" for v in np.ravel(value))
              + "  (std " + " ".join(f"{s:.2g}" for s in np.ravel(std)) + ")")
    if problems and not args.force:
        sys.stdout.flush()
        print(f"jaxik: error: implausible calibration: {'; '.join(problems)}; nothing written "
              "(--force writes it anyway)", file=sys.stderr)
        return 1
    notes = [f"calibrated by jaxik {jaxik.__version__} from {len(q)} measurements in {Path(args.data).name}",
             f"estimated: {', '.join(args.params)}; rank {cal.rank} of {len(cal.singular_values)}; "
             f"rms closure residual {float(cal.rms):.3g}",
             "joint_offsets: crank angle = joint reading + offset (used by every command with --robot)"]
    if problems:
        notes.append(f"IMPLAUSIBLE, written with --force: {'; '.join(problems)}")
    with atomic_path(out) as tmp:
        tmp.write_text(robot_to_toml(cal.robot, notes))
    if problems:
        sys.stdout.flush()
        print(f"jaxik: warning: implausible calibration: {'; '.join(problems)}; written anyway (--force)",
              file=sys.stderr)
    print(f"wrote {out}")
    return 0


#: jaxik design's --starts and --steps bounds: every start holds about 2 MB of the volume's
#: work at once (5000 starts asked for 10.8 GB); steps cost time only.
MAX_DESIGN_STARTS, MAX_DESIGN_STEPS = 256, 100_000
#: jaxik design's --budget, relative to the --base-side-range: links longer than this many base
#: sides (or shorter than its inverse) are not a design, and their areas overflow.
MAX_DESIGN_BUDGET_RATIO = 1e6
#: What each optional robot field models, for jaxik design's refusals.
_FIELD_MEANING = {"link_width": "link interference", "elbow_limits": "the elbow angle limits",
                  "platform_joint_limits": "the platform joint limits", "joint_limits": "the joint limits"}


def _design_fields(robot):
    """(carried, refused) optional fields of ``robot`` for jaxik design: those the volume
    objective honours, or that do not depend on the lengths (joint offsets, actuator limits),
    go to the designed robot; those it does not model are refused."""
    from ._manipulator import OPTIONAL

    try:
        from ._area import UNMODELLED  # the fields the exact areas refuse
    except ImportError:
        UNMODELLED = ("link_width", "elbow_limits", "platform_joint_limits")
    present = [n for n in OPTIONAL if getattr(robot, n) is not None]
    return {n: getattr(robot, n) for n in present if n not in UNMODELLED}, [n for n in present if n in UNMODELLED]


def _is_symmetric(robot) -> bool:
    """Whether ``robot`` is ``Manipulator.symmetric`` of its base side, crank, coupler and
    platform radius (to rounding)."""
    import numpy as np

    import jaxik

    base, platform = np.asarray(robot.base, float), np.asarray(robot.platform, float)
    side = float(np.linalg.norm(base[1] - base[0]))
    radius = float(np.sqrt(np.mean(np.sum(platform ** 2, -1))))
    crank, coupler = float(np.mean(robot.crank)), float(np.mean(robot.coupler))
    sym = jaxik.Manipulator.symmetric(base_side=side, crank=crank, coupler=coupler, platform_radius=radius)
    scale = max(side, crank, coupler, radius)
    same = all(np.allclose(np.asarray(getattr(robot, n), float), np.asarray(getattr(sym, n), float),
                           rtol=1e-9, atol=1e-9 * scale) for n in ("base", "crank", "coupler", "platform"))
    return same


def _check_orientation_range(lo, hi, option):
    """LO < HI and HI - LO <= 2 pi (a longer range is not one turn of the platform: most likely
    degrees read as radians); UsageError otherwise."""
    if not lo < hi:
        raise UsageError(f"{option} needs LO < HI, got {lo:.6g} {hi:.6g}")
    if hi - lo > 2 * math.pi * (1 + 1e-12):
        raise UsageError(f"{option} spans {hi - lo:.6g} rad, more than one turn (2 pi): degrees? write 30deg "
                         "(angles are radians unless suffixed deg)")


def cmd_design(args):
    import jax.numpy as jnp
    import numpy as np

    import jaxik

    from ._io import atomic_path

    robot = load_robot(args)
    out = _output_file(args.out, ".toml")
    lo, hi = args.alpha
    _check_orientation_range(lo, hi, "design: --alpha")
    for option, value, limit in (("--starts", args.starts, MAX_DESIGN_STARTS), ("--steps", args.steps, MAX_DESIGN_STEPS)):
        if value > limit:
            raise UsageError(f"design: {option} must be at most {limit}, got {value}"
                             + (" (each start holds about 2 MB at once)" if option == "--starts" else ""))
    carried, refused = _design_fields(robot)
    if refused:
        field = refused[0]
        raise UsageError(f"design: the robot has {field}, which the volume objective does not model "
                         f"({_FIELD_MEANING.get(field, field)}); remove it to design, then check the design "
                         "with 'jaxik sweep'")
    if not _is_symmetric(robot):
        raise UsageError("design: the robot is not of the symmetric layout design optimises (equilateral base "
                         "and platform, S at the centroid, equal legs), and design does not substitute one for "
                         "it; give a symmetric robot (--robot with [symmetric], or --base-side, --crank, "
                         "--coupler, --platform-radius)")
    budget = float(np.mean(np.asarray(robot.crank) + np.asarray(robot.coupler))) if args.budget is None \
        else args.budget
    if not (np.isfinite(budget) and budget > 0):
        raise UsageError(f"design: --budget must be a positive length, got {budget}")
    (s_lo, s_hi), (r_lo, r_hi) = args.base_side_range, args.platform_radius_range
    if not (0 < s_lo < s_hi and 0 < r_lo < r_hi):
        raise UsageError("design: each range needs 0 < LO < HI")
    if not s_lo / MAX_DESIGN_BUDGET_RATIO <= budget <= s_hi * MAX_DESIGN_BUDGET_RATIO:
        raise UsageError(f"design: --budget {budget:.6g} is not within {MAX_DESIGN_BUDGET_RATIO:.0e} times the "
                         f"base side range [{s_lo:.6g}, {s_hi:.6g}]")
    if r_hi > MAX_DESIGN_BUDGET_RATIO * s_lo or s_hi > MAX_DESIGN_BUDGET_RATIO * r_lo:
        raise UsageError(f"design: the base side and platform radius ranges differ by more than a factor of "
                         f"{MAX_DESIGN_BUDGET_RATIO:.0e}")
    side = float(np.linalg.norm(np.asarray(robot.base)[1] - np.asarray(robot.base)[0]))
    radius = float(np.sqrt(np.mean(np.sum(np.asarray(robot.platform) ** 2, -1))))
    bounds = (np.array([s_lo, 0.05, r_lo]), np.array([s_hi, 0.95, r_hi]))
    try:
        base_family = jaxik.design.budget_family(budget)
        if carried:
            def family(theta):
                return base_family(theta).replace(**carried)
        else:
            family = base_family  # cached per budget: its compiled code is reused
        for corner in np.array(np.meshgrid(*zip(*bounds))).reshape(3, -1).T:  # every design is a valid robot
            family(corner)
        objective = lambda r: jaxik.orientation_volume(r, (lo, hi))
        start = np.clip([side, float(np.asarray(robot.crank).mean()) / budget, radius], bounds[0], bounds[1])
        before = float(objective(family(jnp.asarray(start))))
        res = jaxik.design.optimize(objective, family, bounds, starts=args.starts, steps=args.steps,
                                    seed=args.seed, init=np.vstack([start, np.random.default_rng(args.seed).uniform(
                                        bounds[0], bounds[1], (args.starts - 1, 3))]))
    except ValueError as err:
        raise UsageError(f"design: {err}") from None
    theta = np.asarray(res.theta, float)
    print(f"design: maximise the (x, y, alpha) workspace volume over alpha in [{lo:.6g}, {hi:.6g}] rad, "
          f"symmetric layout, crank + coupler = {budget:.6g}; {args.starts} starts x {args.steps} Adam steps"
          + (f"; kept from the robot: {', '.join(carried)}" if carried else ""))
    print(f"  before: volume {before:.6g}  (base side {start[0]:.6g}, crank {start[1] * budget:.6g}, "
          f"coupler {(1 - start[1]) * budget:.6g}, platform radius {start[2]:.6g}; clipped to the ranges)")
    print(f"  after:  volume {float(res.value):.6g}  (base side {theta[0]:.6g}, crank {theta[1] * budget:.6g}, "
          f"coupler {(1 - theta[1]) * budget:.6g}, platform radius {theta[2]:.6g})")
    if not math.isfinite(float(res.value)):
        print("jaxik: error: design: the volume is not finite at any design evaluated; nothing written",
              file=sys.stderr)
        return 1
    notes = [f"designed by jaxik {jaxik.__version__}: maximal (x, y, alpha) workspace volume over alpha in "
             f"[{lo:.12g}, {hi:.12g}] with crank + coupler = {budget:.12g}",
             f"volume {float(res.value):.12g} (start {before:.12g})"]
    if carried:
        notes.append(f"kept from the robot designed from: {', '.join(carried)}")
    with atomic_path(out) as tmp:
        tmp.write_text(robot_to_toml(res.robot.replace(length_unit=robot.length_unit), notes))
    print(f"wrote {out}")
    return 0


def cmd_area(args):
    import numpy as np

    import jaxik

    robot = load_robot(args)
    alpha = np.asarray(args.alpha, np.float32 if args.float32 else np.float64)
    try:
        area = np.asarray(jaxik.constant_orientation_area(robot, alpha), float)
        perimeter = np.asarray(jaxik.workspace_perimeter(robot, alpha), float)
    except ValueError as err:
        raise UsageError(str(err)) from None
    f32 = bool(args.float32)
    unit = robot.length_unit or "length"
    print("# exact constant-orientation workspace: the points S every leg reaches at orientation alpha "
          f"(any working mode, within the robot's joint limits); alpha in rad, area in {unit}^2, "
          f"perimeter in {unit}")
    rows = [[_fmt(v, f32) for v in vals] for vals in zip(alpha.tolist(), area.tolist(), perimeter.tolist())]
    w = max([14] + [len(c) for r in rows for c in r])
    print(f"{'alpha':>{w}} {'area':>{w}} {'perimeter':>{w}}")
    for r in rows:
        print(" ".join(f"{c:>{w}}" for c in r))
    return 0


def cmd_loci(args):
    import json

    import numpy as np

    import jaxik

    from ._io import atomic_path

    robot = load_robot(args)
    out = None if args.out is None else Path(args.out)
    if out is not None:
        if out.suffix not in (".json", ".csv"):
            raise UsageError(f"--out must end in .json or .csv, got {args.out}")
        out = _output_file(args.out, out.suffix)
    box = jaxik.default_box(robot)
    try:
        loci = jaxik.singularity_loci(robot, args.alpha, args.mode, x=(box[0], box[1], args.resolution),
                                      y=(box[2], box[3], args.resolution))
    except ValueError as err:
        raise UsageError(str(err)) from None
    curves = {kind: loci.curves(kind) for kind in ("type2", "edge")}
    unit = robot.length_unit or "length unit"
    print(f"# singularity loci of working mode {args.mode} at alpha = {args.alpha:.12g} rad on a "
          f"{args.resolution} x {args.resolution} grid; x, y in {unit}")
    print("# type2: det A = 0 (parallel singularity); edge: where the mode stops being valid "
          "(type I at the reach boundary, or a constraint)")
    for kind, lines in curves.items():
        print(f"{kind}: {len(lines)} curve(s), {sum(len(c) for c in lines)} points")
    if out is not None:
        with atomic_path(out) as tmp:
            if out.suffix == ".json":
                doc = {"alpha": args.alpha, "mode": args.mode, "length_unit": robot.length_unit,
                       **{k: [np.asarray(c).tolist() for c in v] for k, v in curves.items()}}
                tmp.write_text(json.dumps(doc) + "\n")
            else:
                rows = ["kind,curve,x,y"] + [f"{kind},{k},{x!r},{y!r}" for kind, lines in curves.items()
                                            for k, c in enumerate(lines) for x, y in np.asarray(c).tolist()]
                tmp.write_text("\n".join(rows) + "\n")
        print(f"wrote {out}")
    return 0


def _plot_module():
    try:
        from . import plot
    except ImportError as err:
        raise UsageError(f"this command needs matplotlib (pip install 'jaxik[plot]'): {err}") from None
    return plot


def cmd_plot(args):
    plot = _plot_module()
    import contextlib

    from ._io import output_folder, output_target
    from ._workspace import Workspace

    if not Path(args.sweep).is_file():
        raise UsageError(f"sweep file not found or not a file: {args.sweep}")
    try:
        Workspace.load(args.sweep)
    except (OSError, ValueError) as err:
        raise UsageError(str(err)) from None
    with contextlib.ExitStack() as stack:  # after the input is known good; a failed run leaves no folder it created
        try:
            folder = stack.enter_context(output_folder(args.out))
            output_target(folder / "sweep_maps.png")
        except ValueError as err:
            raise UsageError(f"--out: {err}") from None
        written = plot.write_sweep_figures(args.sweep, folder)
    print("plot: wrote " + ", ".join(str(p) for p in written))
    return 0


def cmd_animate(args):
    import numpy as np

    import jaxik

    plot = _plot_module()
    robot = load_robot(args)
    out = _output_file(args.out, Path(args.out).suffix if Path(args.out).suffix in (".gif", ".mp4") else ".gif")
    path = Path(args.poses)
    if not path.is_file():
        raise UsageError(f"pose file not found or not a file: {path}")
    try:
        pose = _csv_columns(path, ("x", "y", "alpha"))
    except OSError as err:
        raise UsageError(f"cannot read {path}: {err.strerror}") from None
    except UnicodeDecodeError:
        raise UsageError(f"{path}: not a UTF-8 text file (CSV)") from None
    if len(pose) < 2:
        raise UsageError(f"{path}: a path needs at least 2 poses, got {len(pose)}")
    jp = jaxik.ik_path(robot, pose, args.mode)
    valid = np.asarray(jp.valid)
    try:
        plot.animate_path(robot, jp, out, pose=pose, fps=args.fps, stride=args.stride)
    except ValueError as err:
        raise UsageError(str(err)) from None
    print(f"animate: {len(pose)} poses, reachable in mode {args.mode} at {int(valid.sum())}, "
          f"type-II crossings at {int(np.asarray(jp.type2_crossing).sum())}; wrote {out}")
    return 0


# -- batch and machine-readable output (ik, fk, position) -----------------------------------

#: Inputs solved together: every chunk (the last one padded) has this shape, so one compiled
#: kernel serves a whole file, and memory stays bounded whatever the file's length.
BATCH_CHUNK = 8192
#: Input columns (CSV header names, .npz array names) of each command.
INPUT_COLUMNS = {"ik": ("x", "y", "alpha"), "fk": ("q1", "q2", "q3"), "position": ("x", "y")}
#: Output columns of each command, with their kinds (see docs/command-line.md).
OUTPUT_COLUMNS = {
    "ik": (("row", "int"), ("x", "float"), ("y", "float"), ("alpha", "float"), ("mode", "int"), ("signs", "str"),
           ("valid", "bool"), ("q1", "float"), ("q2", "float"), ("q3", "float"), ("reason", "str")),
    "fk": (("row", "int"), ("q1", "float"), ("q2", "float"), ("q3", "float"), ("k", "int"), ("valid", "bool"),
           ("uncertain", "bool"), ("x", "float"), ("y", "float"), ("alpha", "float"), ("reason", "str")),
    "position": (("row", "int"), ("x", "float"), ("y", "float"), ("valid", "bool"), ("alpha", "float"),
                 ("mode", "int"), ("q1", "float"), ("q2", "float"), ("q3", "float"), ("cost", "float"),
                 ("rule", "str"), ("reason", "str")),
}
FORMATS = ("table", "csv", "json", "npz")


def _float_text(f32):
    """Number -> text: float64 to its shortest round-trip repr (up to 17 digits), float32 to
    float32's (up to 9), never digits beyond the computation's precision."""
    import numpy as np

    if f32:
        return lambda v: str(np.float32(v))
    return repr


def _reason_text(failed):
    """(n, 3) uint8 Failure bits -> n strings (describe_failures; computed once per distinct code)."""
    import numpy as np

    from ._constraints import describe_failures

    failed = np.asarray(failed, np.int64).reshape(-1, 3)
    code = failed[:, 0] | (failed[:, 1] << 8) | (failed[:, 2] << 16)
    uniq, inv = np.unique(code, return_inverse=True)
    names = [describe_failures([(c >> s) & 255 for s in (0, 8, 16)]) for c in uniq.tolist()]
    return [names[i] for i in inv.reshape(-1).tolist()]


def _ik_rows(robot, data, start, args):
    """Output columns (dict name -> list) of ik at the chunk's poses (n, 3)."""
    import numpy as np

    import jaxik

    n = len(data)
    sol = jaxik.ik(robot, *(_padded(data[:, k], start) for k in range(3)), reasons=True)
    q = np.asarray(sol.q)[:n].reshape(-1, 3)
    valid = np.asarray(sol.valid)[:n].reshape(-1)
    reason = _reason_text(np.asarray(sol.failed)[:n])
    rep = lambda v: np.repeat(v, 8)
    signs = ["".join("+" if s > 0 else "-" for s in m) for m in jaxik.MODES]
    return {"row": rep(np.arange(start, start + n)), "x": rep(data[:, 0]), "y": rep(data[:, 1]),
            "alpha": rep(data[:, 2]), "mode": np.tile(np.arange(8), n), "signs": signs * n, "valid": valid,
            "q1": q[:, 0], "q2": q[:, 1], "q3": q[:, 2], "reason": reason}


def _fk_rows(robot, data, start, args):
    """Output columns of fk at the chunk's joint readings (n, 3): a row per assembly mode, or
    one row (k = -1) saying 'no assembly mode'."""
    import numpy as np

    import jaxik

    n = len(data)
    dk = jaxik.fk(robot, _padded(data, start))
    pose = np.asarray(dk.pose)[:n]
    exists = np.all(np.isfinite(pose), -1)
    keep = exists | ((np.sum(exists, 1) == 0)[:, None] & (np.arange(6) == 0))
    i, k = np.nonzero(keep)
    ok = exists[i, k]
    reason = _reason_text(np.asarray(dk.failed)[:n][i, k])
    reason = [r if e else "no assembly mode" for r, e in zip(reason, ok.tolist())]
    p = pose[i, k]
    return {"row": start + i, "q1": data[i, 0], "q2": data[i, 1], "q3": data[i, 2], "k": np.where(ok, k, -1),
            "valid": np.asarray(dk.valid)[:n][i, k], "uncertain": np.asarray(dk.uncertain)[:n][i, k],
            "x": p[:, 0], "y": p[:, 1], "alpha": p[:, 2], "reason": reason}


def _position_rows(robot, data, start, args):
    """Output columns of position-only IK at the chunk's points (n, 2)."""
    import numpy as np

    import jaxik

    n = len(data)
    # (ik_position pads to its own blocks: one compiled kernel for every chunk)
    pos = jaxik.ik_position(robot, data[:, 0], data[:, 1], **_position_kwargs(args))
    q = np.asarray(pos.q)[:n]
    valid = np.asarray(pos.valid)[:n]
    reason = ["" if v else _position_reason(robot, args, x, y) for v, x, y in
              zip(valid.tolist(), data[:, 0].tolist(), data[:, 1].tolist())]
    rule = [jaxik.RULES[r] if v else "" for r, v in zip(np.asarray(pos.rule)[:n].tolist(), valid.tolist())]
    return {"row": np.arange(start, start + n), "x": data[:, 0], "y": data[:, 1], "valid": valid,
            "alpha": np.asarray(pos.alpha)[:n], "mode": np.asarray(pos.mode)[:n], "q1": q[:, 0], "q2": q[:, 1],
            "q3": q[:, 2], "cost": np.asarray(pos.cost)[:n], "rule": rule, "reason": reason}


_ROWS = {"ik": _ik_rows, "fk": _fk_rows, "position": _position_rows}


def _padded(v, start):
    """v (n, ...) of a chunk after the first (start > 0) padded to BATCH_CHUNK rows with its first
    row: every chunk of a file then has one shape (one compilation). A first chunk is the
    whole input when shorter, and is solved as it is."""
    import numpy as np

    n = len(v)
    if start == 0 or n == BATCH_CHUNK:
        return v
    return np.concatenate([v, np.broadcast_to(v[:1], (BATCH_CHUNK - n,) + v.shape[1:])])


class _NpzWriter:
    """Collects the output rows and writes them as one .npz (a 1-D array per column, text
    columns as unicode; no pickles) when closed: unlike the text formats it holds every row in
    memory until then."""

    def __init__(self, path, command, f32):
        self.path, self.columns, self.f32 = path, OUTPUT_COLUMNS[command], f32
        self.parts = {c: [] for c, _ in self.columns}
        self.count = 0

    def write(self, cols):
        import numpy as np

        kinds = {"str": np.str_, "bool": np.bool_, "int": np.int64, "float": np.float32 if self.f32 else np.float64}
        for c, k in self.columns:
            self.parts[c].append(np.asarray(cols[c], kinds[k]))
        self.count += len(self.parts[self.columns[0][0]][-1])

    def close(self):
        import numpy as np

        arrays = {c: (np.concatenate(v) if v else np.zeros(0)) for c, v in self.parts.items()}
        with open(self.path, "wb") as fh:
            np.savez(fh, **arrays)


class _Writer:
    """Writes the output rows of one command as a table, CSV or JSON to a text stream."""

    def __init__(self, stream, command, fmt, f32, preamble=()):
        self.stream, self.fmt, self.command = stream, fmt, command
        self.columns = OUTPUT_COLUMNS[command]
        self.num = _float_text(f32)
        self.count = 0
        if fmt == "csv":
            stream.write(",".join(c for c, _ in self.columns) + "\n")
        elif fmt == "json":
            import json

            stream.write('{"command": %s, "columns": %s, "rows": [' % (
                json.dumps(command), json.dumps([c for c, _ in self.columns])))
        else:
            self._align = [(">" if k != "str" or c == "signs" else "<", w)
                           for (c, k), w in zip(self.columns, self._widths())]
            for line in preamble:
                stream.write(f"# {line}\n")
            stream.write(self._line(c for c, _ in self.columns))

    def _widths(self):
        """Each column's width in a table: every cell of a column is padded to it (a text
        column to its longest possible cell, the last one not at all), so that rows with
        empty cells stay aligned."""
        import jaxik

        text = {"signs": 5, "rule": max(len(r) for r in jaxik.RULES)}
        return [max(len(c), {"int": 6, "bool": 5, "float": 14}[k] if k != "str" else text.get(c, 0))
                if c not in ("signs", "mode", "k") else 5 for c, k in self.columns]

    def _line(self, cells):
        """One table line: numbers right-aligned, text left-aligned (signs right), padded to the widths."""
        return " ".join(f"{v:{a}{w}}" for v, (a, w) in zip(cells, self._align)).rstrip() + "\n"

    def _texts(self, name, kind, values):
        """The column's cells as text."""
        import numpy as np

        if kind == "str":
            return list(values)
        if kind == "bool":
            words = ("false", "true") if self.fmt == "json" else ("False", "True")
            return [words[v] for v in np.asarray(values, bool).tolist()]
        if kind == "int":
            return [str(v) for v in np.asarray(values, np.int64).tolist()]
        num = self.num
        if self.fmt == "json":
            return [num(v) if v - v == 0 else "null" for v in np.asarray(values, float).tolist()]
        if self.fmt == "table" and num is repr:
            return ["nan" if v != v else f"{v: .10f}" for v in np.asarray(values, float).tolist()]
        return [num(v) for v in np.asarray(values, float).tolist()]

    def write(self, cols):
        import json

        cells = [self._texts(c, k, cols[c]) for c, k in self.columns]
        if not cells[0]:
            return
        if self.fmt == "csv":
            quote = lambda s: '"' + s.replace('"', '""') + '"' if ("," in s or '"' in s) else s
            for j, (c, k) in enumerate(self.columns):
                if k == "str":
                    cells[j] = [quote(s) for s in cells[j]]
            text = "\n".join(",".join(row) for row in zip(*cells)) + "\n"
        elif self.fmt == "json":
            for j, (c, k) in enumerate(self.columns):
                if k == "str":
                    cells[j] = [json.dumps(s) for s in cells[j]]
            keys = [json.dumps(c) + ": " for c, _ in self.columns]
            lead = "\n" if self.count == 0 else ",\n"
            text = lead + ",\n".join("{" + ", ".join(k + v for k, v in zip(keys, row)) + "}" for row in zip(*cells))
        else:
            text = "".join(self._line(row) for row in zip(*cells))
        self.count += len(cells[0])
        self.stream.write(text)

    def close(self):
        if self.fmt == "json":
            self.stream.write(("\n" if self.count else "") + "]}\n")


_INPUT_CELL = _CELL



def _bounded_lines(fh, name):
    """The lines of a text stream, each at most MAX_LINE_CHARS characters; UsageError naming
    the first longer one."""
    number = 0
    while True:
        line = fh.readline(MAX_LINE_CHARS + 1)
        if not line:
            return
        number += 1
        if len(line) > MAX_LINE_CHARS:
            raise UsageError(f"{name}, line {number}: longer than {MAX_LINE_CHARS} characters (not a CSV of numbers)")
        yield line


def _input_chunks(source, columns, chunk=BATCH_CHUNK, optional=(), max_rows=None):
    """Chunks (k <= chunk, len(columns)) float arrays of the inputs: a CSV (named header
    columns, any order, other columns ignored; '-' standard input) or an .npz (1-D arrays of
    those names, streamed). The header (or the arrays' headers) are checked before the first
    chunk is yielded (None); a bad cell raises UsageError naming its line. A CSV's chunks also
    hold the columns of ``optional`` its header names, after ``columns``.

    The one rule of every CSV input: lines before the header that are empty or start with
    ``#`` are comments; after the header every line is a data row (a ``#`` in a cell is text,
    refused in a number column), except empty lines at the end of the file. A row of empty
    cells, an empty line between rows, a line over MAX_LINE_CHARS characters and more than
    ``max_rows`` rows are refused."""
    import numpy as np

    if source != "-" and Path(source).suffix == ".npz":
        yield from _npz_chunks(source, columns, chunk, max_rows)
        return
    fh = sys.stdin if source == "-" else _open_text(source)
    name = "standard input" if source == "-" else source
    reader = None
    try:
        reader = csv.reader(_bounded_lines(fh, name))
        header = None
        for r in reader:
            if r and "".join(r).strip() and not r[0].lstrip().startswith("#"):
                header = [h.strip().lower().lstrip("\ufeff") for h in r]
                break
        if header is None:
            raise UsageError(f"{name}: empty (expected a header naming {', '.join(columns)})")
        columns = tuple(columns) + tuple(c for c in optional if c in header)
        missing = [c for c in columns if c not in header]
        if missing:
            raise UsageError(f"{name}: the header must name {', '.join(columns)}; missing {', '.join(missing)} "
                             f"(got {', '.join(header)})")
        twice = [c for c in columns if header.count(c) > 1]
        if twice:
            raise UsageError(f"{name}: the header names {', '.join(twice)} more than once")
        idx = [header.index(c) for c in columns]
        width, match = len(header), _INPUT_CELL.fullmatch
        buf, rows_seen, blank = [], 0, None
        yield None                                   # the header is good: the caller may start work
        for r in reader:
            if not "".join(r).strip():
                if len(r) > 1:
                    raise UsageError(f"{name}, line {reader.line_num}: a row of empty cells (a missing input? "
                                     "remove the line)")
                blank = reader.line_num if blank is None else blank  # empty lines may only end the file
                continue
            if blank is not None:
                raise UsageError(f"{name}, line {blank}: an empty line between rows (empty lines may only "
                                 "end the file)")
            if len(r) != width:
                raise UsageError(f"{name}, line {reader.line_num}: {len(r)} cells for a header of {width}")
            try:
                cells = [r[i].strip() for i in idx]
                if not all(match(c) for c in cells):
                    raise ValueError
                values = [float(c) for c in cells]
            except ValueError:
                values = None
            if values is not None and not all(math.isfinite(v) for v in values):
                bad = next(c for c, v in zip(columns, values) if not math.isfinite(v))
                raise UsageError(f"{name}, line {reader.line_num}, column {bad}: "
                                 f"{r[idx[columns.index(bad)]].strip()!r} overflows")
            if values is None:
                bad = next(c for i, c in zip(idx, columns) if not match(r[i].strip()))
                raise UsageError(f"{name}, line {reader.line_num}, column {bad}: bad number "
                                 f"{_shown(r[idx[columns.index(bad)]])} (plain decimals only)") from None
            buf.append(values)
            if max_rows is not None and rows_seen + len(buf) > max_rows:
                raise UsageError(f"{name}: more than {max_rows} rows (this command holds them all in memory)")
            if len(buf) == chunk:
                yield np.array(buf, float)
                rows_seen += len(buf)
                buf = []
        if buf:
            yield np.array(buf, float)
    except UnicodeDecodeError:
        raise UsageError(f"{name}: not a UTF-8 text file (CSV)") from None
    except csv.Error as err:
        line = f", line {reader.line_num}" if reader is not None else ""
        what = (f"a cell longer than {csv.field_size_limit()} characters" if "field limit" in str(err)
                else f"not a readable CSV row: {err}")
        raise UsageError(f"{name}{line}: {what}") from None
    finally:
        if fh is not sys.stdin:
            fh.close()


def _shown(cell, limit=40):
    """A cell for a message: its repr, cut to ``limit`` characters."""
    return repr(cell) if len(cell) <= limit else repr(cell[:limit]) + f"... ({len(cell)} characters)"


def _open_text(path):
    p = Path(path)
    if not p.exists():
        raise UsageError(f"input file not found: {path}")
    if p.is_dir():  # a pipe (--input <(cmd)) or a device streams like standard input
        raise UsageError(f"input file {path} is a folder")
    try:
        return open(p, newline="", encoding="utf-8-sig")
    except OSError as err:
        raise UsageError(f"cannot read {path}: {err.strerror}") from None


def _npy_member(zf, path, name):
    """(open member, dtype, shape, Fortran order) of array ``name`` of an open .npz, its header read and
    checked against the member's stored size: nothing is allocated for the data."""
    from ._io import open_npy_member

    infos = {i.filename: i for i in zf.infolist()}
    info = infos.get(f"{name}.npy", infos.get(name))
    if info is None:
        return None
    try:
        fh, head = open_npy_member(zf, info)
    except ValueError as err:
        raise UsageError(f"{path}: array {name}: {err}") from None
    dtype, shape, fortran = head.dtype, head.shape, head.fortran
    if dtype.hasobject or dtype.kind not in "iuf":
        fh.close()
        raise UsageError(f"{path}: array {name} must hold real numbers, got {dtype}")
    return fh, dtype, shape, fortran


def _npz_open(path, names, optional=()):
    """{name: (member, dtype, shape, Fortran order)} of an .npz's arrays ``names`` (and those of ``optional``
    it holds), headers checked; the ZipFile to close. UsageError naming what is wrong."""
    p = Path(path)
    if not p.is_file():
        raise UsageError(f"input file not found or not a file: {path}")
    try:
        zf = zipfile.ZipFile(p)
    except (OSError, zipfile.BadZipFile) as err:
        raise UsageError(f"{path}: not a readable .npz: {err}") from None
    members = {}
    try:
        for n in tuple(names) + tuple(optional):
            m = _npy_member(zf, path, n)
            if m is not None:
                members[n] = m
        missing = [n for n in names if n not in members]
        if missing:
            have = sorted(i.filename.removesuffix(".npy") for i in zf.infolist())
            listed = ", ".join(names[:-1]) + " and " + names[-1] if len(names) > 1 else names[0]
            raise UsageError(f"{path}: expected arrays {listed}; missing {', '.join(missing)} "
                             f"(got {', '.join(have)})")
    except BaseException as err:
        for fh, *_ in members.values():
            fh.close()
        zf.close()
        if isinstance(err, (OSError, ValueError, zipfile.BadZipFile, EOFError, zlib.error)):
            raise UsageError(f"{path}: not a readable .npz: {err}") from None
        raise
    return zf, members


def _npz_chunks(path, columns, chunk, max_rows=None):
    """The chunks of :func:`_input_chunks` from an .npz of 1-D real arrays of one length,
    ``chunk`` values of each array at a time (a compressed file is never held whole)."""
    import numpy as np

    zf, members = _npz_open(path, columns)
    try:
        for c in columns:
            if len(members[c][2]) != 1:
                raise UsageError(f"{path}: array {c} must be 1-D real numbers, got {members[c][1]} of shape "
                                 f"{members[c][2]}")
        lengths = [members[c][2][0] for c in columns]
        if len(set(lengths)) != 1:
            raise UsageError(f"{path}: arrays {', '.join(columns)} differ in length: {lengths}")
        n = lengths[0]
        if max_rows is not None and n > max_rows:
            raise UsageError(f"{path}: more than {max_rows} rows (this command holds them all in memory)")
        yield None
        for k in range(0, n, chunk):
            m = min(chunk, n - k)
            parts = []
            for c in columns:
                fh, dtype, *_ = members[c]
                data = fh.read(m * dtype.itemsize)
                if len(data) != m * dtype.itemsize:
                    raise UsageError(f"{path}: array {c} ends early (truncated file)")
                parts.append(np.frombuffer(data, dtype).astype(float))
            out = np.stack(parts, -1)
            finite = np.all(np.isfinite(out), -1)
            if not np.all(finite):
                raise UsageError(f"{path}: non-finite value at index {k + int(np.flatnonzero(~finite)[0])}")
            yield out
    except (OSError, zipfile.BadZipFile, EOFError, zlib.error) as err:
        raise UsageError(f"{path}: not a readable .npz: {err}") from None
    finally:
        for fh, *_ in members.values():
            fh.close()
        zf.close()


def _output_format(args):
    fmt = args.format
    if fmt is None:  # from --out's suffix, else a table
        suffix = Path(args.out).suffix.lower() if args.out else ""
        fmt = {".csv": "csv", ".json": "json", ".npz": "npz"}.get(suffix, "table")
    return fmt


def _run_rows(args, command, robot, inputs, preamble=()):
    """Stream ``inputs`` (an iterator of chunks, see :func:`_input_chunks`) through the command
    and write every row, to --out (atomically: nothing there unless every row is written) or
    standard output."""
    import contextlib

    import numpy as np

    from ._io import atomic_path

    fmt = _output_format(args)
    f32 = bool(args.float32)
    dtype = np.float32 if f32 else np.float64
    rows = _ROWS[command]
    first = next(inputs)                            # header checked (None) or the single chunk
    chunks = inputs if first is None else iter([first])
    with contextlib.ExitStack() as stack:
        if args.out:
            tmp = stack.enter_context(atomic_path(Path(args.out)))
        if fmt == "npz":
            writer = _NpzWriter(tmp, command, f32)
        else:
            stream = stack.enter_context(open(tmp, "w", newline="")) if args.out else sys.stdout
            writer = _Writer(stream, command, fmt, f32, preamble)
        start = 0
        for data in chunks:
            data = np.asarray(data, dtype)
            try:
                cols = rows(robot, data, start, args)
            except ValueError as err:  # refused by the library (checked up front where knowable)
                raise UsageError(str(err)) from None
            writer.write(_kept_rows(cols, command, args))
            start += len(data)
        writer.close()
    if args.out:
        print(f"{command}: {start} input{'' if start == 1 else 's'}; wrote {args.out}", file=sys.stderr)
    return 0


def _kept_rows(cols, command, args):
    """The output columns of the rows --valid-only (and ik's --mode) keep."""
    import numpy as np

    keep = np.ones(len(cols["row"]), bool)
    if args.valid_only:
        keep &= np.asarray(cols["valid"], bool)
    if command == "ik" and args.mode is not None:
        keep &= np.asarray(cols["mode"]) == args.mode
    if keep.all():
        return cols
    index = np.flatnonzero(keep).tolist()
    return {c: (np.asarray(v)[keep] if isinstance(v, np.ndarray) else [v[i] for i in index])
            for c, v in cols.items()}


def _batch_args(args, command):
    """Positional values or --input, not both; --out and --format checked (before any work)."""
    names = INPUT_COLUMNS[command]
    given = [getattr(args, n) for n in names]
    if args.input is not None and any(v is not None for v in given):
        raise UsageError(f"give either {' '.join(names)} or --input, not both")
    if args.input is None and any(v is None for v in given):
        raise UsageError(f"the arguments {' '.join(names)} are required (or --input FILE)")
    if args.format == "npz" and (args.out is None or Path(args.out).suffix.lower() != ".npz"):
        raise UsageError("--format npz needs --out FILE.npz (a binary file, not standard output)")
    if args.out is not None:
        suffix = Path(args.out).suffix.lower()
        if suffix not in (".csv", ".json", ".txt", ".npz"):
            raise UsageError(f"--out must end in .csv, .json, .npz or .txt (a table), got {args.out}")
        if args.format is not None and suffix != ".txt" and suffix != f".{args.format}":
            raise UsageError(f"--format {args.format} does not match --out {args.out}")
        _output_file(args.out, Path(args.out).suffix)
        if args.input not in (None, "-") and Path(args.input).exists() and Path(args.out).exists() \
                and os.path.samefile(args.input, args.out):
            raise UsageError(f"--out {args.out} is the --input file: the results would replace the inputs")


def _add_batch_args(p, columns):
    g = p.add_argument_group("batch input and output (docs/command-line.md)")
    g.add_argument("--input", metavar="FILE", help=f"solve every row of FILE: a CSV whose header names {columns} "
                   "(other columns ignored; lines before the header that are empty or start with # are comments, "
                   "after it every line is a row, empty lines only at the end; lines of at most "
                   f"{MAX_LINE_CHARS} characters), '-' for standard input, or an .npz with 1-D arrays of those "
                   "names; read, solved and written in chunks (default: none, the positional values)")
    g.add_argument("--format", choices=FORMATS, default=None,
                   help="output: a text table, CSV, JSON (NaN as null) or .npz (with --out; one array per column, "
                   "held in memory until written); one row per input and mode with its "
                   "validity and the reason when invalid (default: from --out's suffix, else table)")
    g.add_argument("--out", metavar="FILE", help="write to FILE (.csv, .json, .npz, or .txt for a table; atomically: "
                   "nothing there unless complete) instead of standard output (default: standard output)")
    g.add_argument("--valid-only", action="store_true", help="write only the rows whose valid is true "
                   "(default: every row, with the reason where invalid)")


def build_parser(batch=False):
    """The parser; ``batch`` (--input given) makes the positional inputs of ik, fk and position
    optional. (Always optional, argparse would take ``ik 0.5 0.3 --float32 -pi`` as two
    positionals and refuse the third: optional positionals are matched before the option.)"""
    p = _Parser(prog="jaxik", description="Kinematics of planar 3-RRR parallel manipulators. Numbers may be "
                "written with pi, * and / (-3*pi/4); angles are radians, or degrees with the suffix deg "
                "(30deg, -45deg, 90/4deg; not with pi); an orientation range spans at most one turn (2 pi); "
                "negative values need no '--'. Exit status: 0 done, 1 result refused (calibrate, design) "
                "or sweep's processes not connected in time, 2 bad input (one line on stderr, nothing "
                "written), 130 interrupted, 143 terminated (temporary files removed).")
    p.add_argument("--version", action=_Version, help="print the version and exit")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, required=True)
    point = "platform point S, length units of the robot; a number, pi allowed"
    opt = "?" if batch else None
    angle = "radians, or degrees with the suffix deg: -3*pi/4, -135deg"

    s = sub.add_parser("ik", help="inverse kinematics of a pose (or a file of poses), all 8 working modes")
    s.add_argument("x", type=_finite, nargs=opt, help=f"x of the {point} (or --input)")
    s.add_argument("y", type=_finite, nargs=opt, help=f"y of the {point}")
    s.add_argument("alpha", type=_angle, nargs=opt, help=f"platform orientation, {angle}")
    _add_batch_args(s, "x, y, alpha (length, length, radians)")
    s.add_argument("--mode", type=int, default=None, choices=range(8), metavar="M",
                   help="only working mode M, 0..7 (CONVENTIONS.md: 0 = +++, 1 = ++-, ..., 7 = ---; "
                   "default: all 8)")
    _add_robot_args(s)
    s.set_defaults(func=cmd_ik)

    s = sub.add_parser("fk", help="direct kinematics: every assembly mode for joint angles q")
    for i in (1, 2, 3):
        s.add_argument(f"q{i}", type=_angle, nargs=opt, help=f"joint reading of leg {i} (the crank angle less "
                       f"the robot's joint_offsets), {angle}" + (" (or --input)" if i == 1 else ""))
    _add_batch_args(s, "q1, q2, q3 (radians)")
    _add_robot_args(s)
    s.set_defaults(func=cmd_fk)

    s = sub.add_parser("position", help="position-only IK: the orientation is chosen")
    s.add_argument("x", type=_finite, nargs=opt, help=f"x of the {point} (or --input)")
    s.add_argument("y", type=_finite, nargs=opt, help=f"y of the {point}")
    _add_batch_args(s, "x, y (length)")
    s.add_argument("--method", default="optimal", choices=["optimal", "crank", "hold"],
                   help="optimal: the orientation minimising --criterion; crank: the paper's rule, crank 1 "
                   "aimed at S; hold: crank 1 held at --q1 (default: %(default)s)")
    s.add_argument("--mode", type=int, default=None, choices=range(8), metavar="M",
                   help="working mode 0..7 (default: the best under --criterion)")
    s.add_argument("--q1", type=_angle, help=f"held joint 1 reading for --method hold only, {angle} (no default)")
    s.add_argument("--criterion", default="rms", help="what --method optimal minimises: rms, rms_safe, worst, "
                   "cond, type2, limits, reference (see jaxik.CRITERIA; default: %(default)s)")
    s.add_argument("--reference", type=_angle, metavar="ALPHA",
                   help=f"the orientation --criterion reference stays close to, {angle} (required there)")
    _add_robot_args(s)
    s.set_defaults(func=cmd_position)

    s = sub.add_parser("sweep", help="sweep an (x, y, alpha) grid and write workspace maps (.npz)")
    s.add_argument("--nx", type=_positive_int, default=200, help="cells along x (default: %(default)s)")
    s.add_argument("--ny", type=_positive_int, default=200, help="cells along y (default: %(default)s)")
    s.add_argument("--nalpha", type=_positive_int, default=36,
                   help="orientations, ends included (default: %(default)s)")
    s.add_argument("--x", type=_finite, nargs=2, default=None, metavar=("LO", "HI"),
                   help="x window, length (default: the robot's whole reach)")
    s.add_argument("--y", type=_finite, nargs=2, default=None, metavar=("LO", "HI"),
                   help="y window, length (default: the robot's whole reach)")
    s.add_argument("--alpha", type=_angle, nargs=2, default=(-math.pi, math.pi), metavar=("LO", "HI"),
                   help=f"orientation range, at most one turn (2 pi), {angle} (default: -pi pi)")
    s.add_argument("--modes", type=int, nargs="+", default=None, help="working modes 0..7 (default: all)")
    s.add_argument("--no-error-maps", action="store_true",
                   help="skip the positioning-error and condition maps (default: computed)")
    s.add_argument("--out", default="sweep.npz", help="output .npz, written atomically (default: %(default)s)")
    s.add_argument("--quiet", action="store_true", help="no progress bar (default: shown)")
    g = s.add_argument_group("several processes (jax.distributed; each writes OUT's stem.partKofN.npz, joined by "
                             "'jaxik merge')")
    g.add_argument("--distributed", action="store_true", help="start jax.distributed with what the launcher "
                   "(SLURM, Open MPI, ...) provides (default: one process)")
    g.add_argument("--coordinator", metavar="HOST:PORT", help="manual launch: process 0's address (no default)")
    g.add_argument("--num-processes", type=_positive_int, metavar="N", help="manual launch: process count")
    g.add_argument("--process-id", type=int, metavar="K", help="manual launch: this process, 0..N-1")
    g.add_argument("--connect-timeout", type=_seconds, default=None, metavar="SECONDS",
                   help="how long to wait for the coordinator and every process to connect; then exit with "
                   f"status 1 and one line, nothing written (Ctrl-C ends the wait at once; default: "
                   f"{CONNECT_TIMEOUT:g})")
    _add_robot_args(s)
    s.set_defaults(func=cmd_sweep)

    s = sub.add_parser("merge", help="join the parts of a sweep run over several processes into one .npz")
    s.add_argument("parts", nargs="+", help="the files the processes wrote (NAME.partKofN.npz, any order)")
    s.add_argument("--out", required=True, help="output .npz, written atomically (no default)")
    s.set_defaults(func=cmd_merge)

    s = sub.add_parser("calibrate", help="estimate the geometry and joint offsets from measured (q, pose) pairs")
    s.add_argument("data", help="CSV with a header naming q1,q2,q3,x,y (and alpha if measured; radians; the CSV "
                   "rules of --input), or .npz with arrays q and pose; at most "
                   f"{CALIBRATION_MAX_MEASUREMENTS} measurements ({CALIBRATION_MAX_POSITIONS_ONLY} without alpha)")
    s.add_argument("--params", nargs="+", default=list(CALIBRATION_GROUPS), choices=CALIBRATION_GROUPS,
                   help="parameter groups to estimate (default: all); the robot options give the nominal values")
    s.add_argument("--out", default="calibrated.toml",
                   help="calibrated robot file (.toml, written atomically; default: %(default)s)")
    s.add_argument("--force", action="store_true", help="write the result even when it is implausible "
                   "(not converged, lengths changed by over 2x, base points coinciding, rms over 1%% of "
                   "the link length); default: refuse with exit status 1")
    _add_robot_args(s)
    s.set_defaults(func=cmd_calibrate)

    s = sub.add_parser("design", help="optimise a symmetric robot's dimensions for workspace volume, by gradients",
                       description="Optimise the symmetric layout's base side, crank share and platform radius at "
                       "a fixed crank + coupler length for the largest (x, y, alpha) workspace volume. The robot "
                       "options give the start; it must be symmetric. Its joint limits (crank, elbow and "
                       "platform joint limits, which the volume honours), joint_offsets, torque_limits and "
                       "speed_limits are kept in the designed robot; link_width is refused (the volume does not "
                       "model interference: check a design with 'jaxik sweep').")
    s.add_argument("--alpha", type=_angle, nargs=2, default=(-math.pi / 4, math.pi / 4), metavar=("LO", "HI"),
                   help=f"orientation range whose (x, y, alpha) volume is maximised, at most one turn, {angle} "
                   "(default: -pi/4 pi/4)")
    s.add_argument("--budget", type=_finite, default=None,
                   help="crank + coupler length, held fixed (default: the robot options' mean l1 + l2)")
    s.add_argument("--base-side-range", type=_finite, nargs=2, default=(0.3, 3.0), metavar=("LO", "HI"),
                   help="allowed base side, length (default: 0.3 3)")
    s.add_argument("--platform-radius-range", type=_finite, nargs=2, default=(0.05, 1.0), metavar=("LO", "HI"),
                   help="allowed platform circumradius, length (default: 0.05 1)")
    s.add_argument("--starts", type=_positive_int, default=16, help=f"initial designs, the robot options' first, "
                   f"at most {MAX_DESIGN_STARTS} (default: %(default)s)")
    s.add_argument("--steps", type=_positive_int, default=200, help=f"Adam steps per start, at most "
                   f"{MAX_DESIGN_STEPS} (default: %(default)s)")
    s.add_argument("--seed", type=_positive_int, default=1, help="seed of the random starts (default: %(default)s)")
    s.add_argument("--out", default="designed.toml",
                   help="designed robot file (.toml, written atomically, loadable by --robot; default: %(default)s)")
    _add_robot_args(s)
    s.set_defaults(func=cmd_design)

    s = sub.add_parser("area", help="exact area and perimeter of the constant-orientation workspace")
    s.add_argument("--alpha", type=_angle, nargs="+", required=True, metavar="ALPHA",
                   help=f"one or more platform orientations, {angle} (no default)")
    _add_robot_args(s)
    s.set_defaults(func=cmd_area)

    s = sub.add_parser("loci", help="singularity loci of one working mode at one orientation, as polylines")
    s.add_argument("--alpha", type=_angle, required=True, help=f"platform orientation, {angle} (no default)")
    s.add_argument("--mode", type=int, choices=range(8), required=True, metavar="M", help="working mode 0..7")
    s.add_argument("--resolution", type=_resolution, default=241,
                   help="grid cells per side over the robot's reach (default: %(default)s)")
    s.add_argument("--out", help="write the polylines: .json (type2 and edge: lists of [x, y] points) or .csv "
                   "(columns kind, curve, x, y); written atomically")
    _add_robot_args(s)
    s.set_defaults(func=cmd_loci)

    s = sub.add_parser("plot", help="draw the workspace, error and condition maps of a saved sweep (.npz)")
    s.add_argument("sweep", help="a file written by 'jaxik sweep'")
    s.add_argument("--out", default="out", help="folder for sweep_maps.png (default: %(default)s)")
    s.set_defaults(func=cmd_plot)

    s = sub.add_parser("animate", help="animate the mechanism along a pose path (GIF, or MP4 with ffmpeg)")
    s.add_argument("poses", help="CSV whose header names x, y, alpha (length, radians), one pose per row (the CSV "
                   f"rules of ik --input), at most {MAX_WHOLE_FILE_ROWS}")
    s.add_argument("--mode", type=int, choices=range(8), default=0, metavar="M",
                   help="working mode 0..7 followed along the path (default: %(default)s)")
    s.add_argument("--fps", type=_positive_int, default=12, help="frames per second (default: %(default)s)")
    s.add_argument("--stride", type=_positive_int, default=1, help="a frame every STRIDE poses (default: %(default)s)")
    s.add_argument("--out", default="path.gif", help="output .gif or .mp4, written atomically (default: %(default)s)")
    _add_robot_args(s)
    s.set_defaults(func=cmd_animate)

    s = sub.add_parser("figures", help="write the paper's figures (Figs. 5-14) and extra maps as PNG")
    s.add_argument("--out", default="figures", help="output folder, created if needed (default: %(default)s)")
    s.add_argument("--resolution", type=_resolution, default=121,
                   help=f"grid points per axis, {MIN_RESOLUTION}..{MAX_RESOLUTION} (default: %(default)s)")
    s.add_argument("--quiet", action="store_true", help="no progress bar (default: shown)")
    _add_robot_args(s)
    s.set_defaults(func=cmd_figures)
    return p


def _stop(code) -> None:
    """Remove the temporary files of unfinished writes, say why, flush, and end the process at
    once: the interpreter's teardown while XLA's threads still run can crash (SIGSEGV)."""
    from ._io import remove_pending

    remove_pending()
    for stream, text in ((sys.stdout, ""), (sys.stderr, f"jaxik: {'terminated' if code == 143 else 'interrupted'}\n")):
        try:
            stream.write(text)
            stream.flush()
        except (OSError, ValueError, RuntimeError):  # a closed pipe, or a write it interrupted
            pass
    os._exit(code)


def _on_signal(signum, frame):
    # Not by raising KeyboardInterrupt: code that runs at that moment may swallow it (a JAX
    # garbage-collector callback did, in 1 of 5 tries, and the sweep ran on to the end).
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)
    _stop(130 if signum == signal.SIGINT else 143)


def _install_signal_handlers():
    import threading

    if threading.current_thread() is not threading.main_thread():
        return
    from ._entry import early_exit

    # Not where ignored (a background job); the console script's early handler is replaced.
    if signal.getsignal(signal.SIGINT) in (signal.default_int_handler, early_exit):
        signal.signal(signal.SIGINT, _on_signal)
    if signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, early_exit):
        signal.signal(signal.SIGTERM, _on_signal)


def _stdout_to_devnull():
    """After a broken pipe: point stdout at /dev/null so the interpreter's last flush is quiet."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def main(argv=None, *, standalone=None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); return the exit status.

    ``standalone`` (default: ``argv is None``, as in the ``jaxik`` console script) means this
    call owns the process: SIGINT and SIGTERM, at any moment, remove the temporary files of
    unfinished writes and end the process with ``os._exit`` (130, 143), because tearing the
    interpreter down while XLA's threads still run can crash it. Otherwise a KeyboardInterrupt
    returns 130. A broken pipe on stdout (``jaxik ... | head``) ends quietly with status 141;
    another OSError (a full disk) is one line and status 1.
    """
    standalone = argv is None if standalone is None else standalone
    if standalone:
        _install_signal_handlers()
    try:
        try:
            words = sys.argv[1:] if argv is None else list(argv)
            batch = any(w == "--input" or w.startswith("--input=") for w in words)
            args = build_parser(batch).parse_args(words)
            _setup_jax(args)
            code = args.func(args)
        finally:  # inside the try: a closed pipe shows here, not in the interpreter's last flush
            sys.stdout.flush()
        return code
    except UsageError as err:
        print(f"jaxik: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        if standalone:
            _stdout_to_devnull()
        return 141
    except OSError as err:  # the file system, not the user: a full disk, a folder gone
        where = f": {err.filename}" if err.filename else ""
        print(f"jaxik: error: {err.strerror or err}{where}; nothing written", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        if standalone:  # a KeyboardInterrupt raised by other means than the signal handler
            _stop(130)
        print("jaxik: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

"""The ``jaxik`` command line: ik, fk, position, sweep, calibrate, figures.

Bad input exits with status 2 and a one-line message; nothing partial is written.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import zipfile
from pathlib import Path


#: jaxik.CALIBRATION_PARAMETERS, spelled out so that building the parser imports no JAX.
CALIBRATION_GROUPS = ("base", "crank", "coupler", "platform", "offsets")


class UsageError(Exception):
    """A user mistake: reported in one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2, no usage dump
        raise UsageError(message)


def _finite(text):
    try:
        v = float(eval_number(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return v


def eval_number(text: str) -> float:
    """A float, also written with pi: '0.5', 'pi/4', '-pi', '2*pi/3'."""
    t = text.strip().lower().replace(" ", "")
    allowed = set("0123456789.e+-*/()pi")
    if not t or not set(t) <= allowed:
        raise ValueError(text)
    try:
        return float(eval(t, {"__builtins__": {}}, {"pi": math.pi}))  # noqa: S307 - filtered above
    except Exception:
        raise ValueError(text) from None


def _positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be positive, got {v}")
    return v


def _add_robot_args(p):
    g = p.add_argument_group("robot (default: the paper robot, s = l1 = l2 = 1, l3 = 0.3)")
    g.add_argument("--robot", metavar="TOML", help="geometry file (see README, 'Robot files')")
    g.add_argument("--base-side", type=_finite, help="symmetric robot: base side s")
    g.add_argument("--crank", type=_finite, help="symmetric robot: crank length l1")
    g.add_argument("--coupler", type=_finite, help="symmetric robot: coupler length l2")
    g.add_argument("--platform-radius", type=_finite, help="symmetric robot: platform circumradius l3")
    p.add_argument("--float32", action="store_true", help="compute in float32 (default float64)")


def load_robot(args):
    import jaxik

    flags = {k: getattr(args, k) for k in ("base_side", "crank", "coupler", "platform_radius")}
    given = {k: v for k, v in flags.items() if v is not None}
    try:
        if args.robot:
            if given:
                raise UsageError("give either --robot or the symmetric-robot flags, not both")
            return robot_from_toml(args.robot)
        if given:
            return jaxik.Manipulator.symmetric(**given)
        return jaxik.Manipulator.paper()
    except ValueError as err:
        raise UsageError(str(err)) from None


def robot_from_toml(path):
    """A Manipulator from a TOML file: either a [symmetric] table or base/crank/coupler/platform."""
    import jaxik

    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            raise UsageError("reading TOML needs Python >= 3.11 or the tomli package") from None
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except FileNotFoundError:
        raise UsageError(f"robot file not found: {path}") from None
    except tomllib.TOMLDecodeError as err:
        raise UsageError(f"malformed TOML in {path}: {err}") from None
    except OSError as err:
        raise UsageError(f"cannot read {path}: {err.strerror}") from None
    if "symmetric" in doc:
        extra = set(doc) - {"symmetric"}
        table = doc["symmetric"]
        known = {"base_side", "crank", "coupler", "platform_radius", "joint_limits"}
        if extra or not isinstance(table, dict) or set(table) - known:
            raise UsageError(f"{path}: [symmetric] takes only {sorted(known)}; unknown: "
                             f"{sorted(extra | (set(table) - known if isinstance(table, dict) else set()))}")
        try:
            return jaxik.Manipulator.symmetric(**table)
        except (TypeError, ValueError) as err:
            raise UsageError(f"{path}: {err}") from None
    known = {"base", "crank", "coupler", "platform", "joint_limits"}
    if set(doc) - known or not {"base", "crank", "coupler", "platform"} <= set(doc):
        raise UsageError(f"{path}: expected keys base, crank, coupler, platform (and joint_limits) "
                         f"or a [symmetric] table; got {sorted(doc)}")
    try:
        return jaxik.Manipulator(**doc)
    except (TypeError, ValueError) as err:
        raise UsageError(f"{path}: {err}") from None


def _setup_jax(args):
    # One XLA device: its fused loops already use every core. Two forced host devices made the
    # 10^8-pose sweeps 8-22% faster on 2 cores but the figures job 56 -> 73 s slower
    # (benchmarks/README.md). XLA_FLAGS from the user still apply.
    import jax

    if not args.float32:
        jax.config.update("jax_enable_x64", True)


def _fmt(v):
    return "nan" if v != v else f"{v: .10f}"


def cmd_ik(args):
    import numpy as np

    import jaxik

    robot = load_robot(args)
    sol = jaxik.ik(robot, args.x, args.y, args.alpha)
    print(f"# ik at x={args.x} y={args.y} alpha={args.alpha} (radians)")
    print(f"{'mode':>4} {'signs':>6} {'valid':>5} {'q1':>14} {'q2':>14} {'q3':>14}")
    for m, signs in enumerate(jaxik.MODES):
        s = "".join("+" if v > 0 else "-" for v in signs)
        q = np.asarray(sol.q[m])
        print(f"{m:>4} {s:>6} {str(bool(sol.valid[m])):>5} " + " ".join(f"{_fmt(v):>14}" for v in q))
    margin = ", ".join(f"{v:.6g}" for v in np.asarray(sol.margin))
    print(f"# reach margins per leg: {margin}")
    return 0


def cmd_fk(args):
    import numpy as np

    import jaxik

    robot = load_robot(args)
    dk = jaxik.fk(robot, np.array([args.q1, args.q2, args.q3]))
    print(f"# fk at q=({args.q1}, {args.q2}, {args.q3}): {int(np.sum(dk.valid))} assembly modes")
    print(f"{'k':>2} {'x':>14} {'y':>14} {'alpha':>14}")
    for k in np.flatnonzero(np.asarray(dk.valid)):
        print(f"{k:>2} " + " ".join(f"{_fmt(v):>14}" for v in np.asarray(dk.pose[k])))
    return 0


def cmd_position(args):
    import numpy as np

    import jaxik

    robot = load_robot(args)
    kw = {"q1": args.q1} if args.method == "hold" else {}
    if args.method == "hold" and args.q1 is None:
        raise UsageError("--method hold needs --q1")
    try:
        pos = jaxik.ik_position(robot, args.x, args.y, method=args.method, mode=args.mode,
                                criterion=args.criterion, **kw)
    except ValueError as err:
        raise UsageError(str(err)) from None
    if not bool(pos.valid):
        print(f"# position x={args.x} y={args.y}: unreachable")
        return 0
    q = np.asarray(pos.q)
    print(f"# position x={args.x} y={args.y} method={args.method} rule={jaxik.RULES[int(pos.rule)]}")
    print(f"alpha {_fmt(float(pos.alpha))}  mode {int(pos.mode)}  cost({args.criterion}) {float(pos.cost):.10g}")
    print("q     " + " ".join(_fmt(v) for v in q))
    return 0


def _output_file(name, suffix) -> Path:
    """--out as a Path with ``suffix`` in a writable folder (checked before any work)."""
    from ._io import check_writable_dir

    out = Path(name)
    if out.suffix != suffix:
        raise UsageError(f"--out must end in {suffix}, got {name}")
    try:
        check_writable_dir(out.parent if str(out.parent) else ".")
    except ValueError as err:
        raise UsageError(str(err)) from None
    return out


def cmd_sweep(args):
    import jaxik
    from ._workspace import default_box

    robot = load_robot(args)
    out = _output_file(args.out, ".npz")
    box = default_box(robot)  # the robot's whole reach, where --x / --y are not given
    x = args.x if args.x is not None else box[:2]
    y = args.y if args.y is not None else box[2:]
    try:
        ws = jaxik.sweep(robot, x=(x[0], x[1], args.nx), y=(y[0], y[1], args.ny),
                         alpha=(args.alpha[0], args.alpha[1], args.nalpha), modes=args.modes,
                         error_maps=not args.no_error_maps, progress=not args.quiet,
                         dtype="float32" if args.float32 else "float64")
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
    if s["touches_edge"]:
        print(f"jaxik: warning: reachable cells touch the edge of the grid (x {x[0]:.4g}..{x[1]:.4g}, y {y[0]:.4g}.."
              f"{y[1]:.4g}): the maps and areas may be cut off; widen --x / --y", file=sys.stderr)
    return 0


def cmd_figures(args):
    try:
        from . import plot
    except ImportError as err:
        raise UsageError(f"figures need matplotlib (pip install 'jaxik[plot]'): {err}") from None
    from ._io import check_writable_dir

    robot = load_robot(args)
    try:
        folder = check_writable_dir(args.out)
    except ValueError as err:
        raise UsageError(str(err)) from None
    written = plot.write_all(robot, folder, resolution=args.resolution, progress=not args.quiet)
    print(f"figures: wrote {len(written)} files to {folder}")
    return 0


def read_measurements(path):
    """(q (N, 3), pose (N, 3) or (N, 2)) from a CSV with a header naming q1 q2 q3 x y and, if
    measured, alpha (any order, other columns ignored) or an .npz holding arrays q and pose."""
    import numpy as np

    path = Path(path)
    if not path.is_file():
        raise UsageError(f"measurement file not found: {path}")
    try:
        if path.suffix == ".npz":
            with np.load(path) as data:
                if not {"q", "pose"} <= set(data.files):
                    raise UsageError(f"{path}: expected arrays q and pose, got {sorted(data.files)}")
                q, pose = np.asarray(data["q"], float), np.asarray(data["pose"], float)
        else:
            with open(path, newline="") as fh:
                rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
            if not rows:
                raise UsageError(f"{path}: empty file")
            header = [h.strip().lower() for h in rows[0]]
            need = ("q1", "q2", "q3", "x", "y") + (("alpha",) if "alpha" in header else ())
            missing = [h for h in need if h not in header]
            if missing:
                raise UsageError(f"{path}: the header must name q1, q2, q3, x, y (and alpha if measured); "
                                 f"missing {', '.join(missing)}")
            cols = [header.index(h) for h in need]
            try:
                table = np.array([[float(r[c]) for c in cols] for r in rows[1:]], float).reshape(-1, len(need))
            except (ValueError, IndexError) as err:
                raise UsageError(f"{path}: bad number or short row: {err}") from None
            q, pose = table[:, :3], table[:, 3:]
    except OSError as err:
        raise UsageError(f"cannot read {path}: {err.strerror}") from None
    except (ValueError, zipfile.BadZipFile) as err:
        raise UsageError(f"{path}: {err}") from None
    return q, pose


def robot_to_toml(robot, comments=()) -> str:
    """The TOML text :func:`robot_from_toml` reads back (floats written to round-trip exactly)."""
    import numpy as np

    fmt = lambda v: "[" + ", ".join(fmt(w) for w in v) + "]" if np.ndim(v) else repr(float(v))
    lines = [f"# {c}" for c in comments]
    for name, value in robot.to_dict().items():
        lines.append(f"{name} = {fmt(np.asarray(value))}")
    return "\n".join(lines) + "\n"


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
        raise UsageError(str(err)) from None
    if cal.rank < len(cal.singular_values):
        raise UsageError(f"the measurements determine only {cal.rank} of {len(cal.singular_values)} parameter "
                         "combinations (vary the orientation and the configurations, or estimate fewer groups "
                         "with --params); nothing written")
    offsets = np.asarray(cal.offsets, float)
    notes = [f"calibrated by jaxik {jaxik.__version__} from {len(q)} measurements in {Path(args.data).name}",
             f"estimated: {', '.join(args.params)}; rank {cal.rank} of {len(cal.singular_values)}; "
             f"rms closure residual {float(cal.rms):.3g}",
             "joint offsets (crank angle = measured + offset): " + ", ".join(f"{v:.12g}" for v in offsets)]
    with atomic_path(out) as tmp:
        tmp.write_text(robot_to_toml(cal.robot, notes))
    if cal.alpha is not None:
        print(f"calibrate: positions only: {len(q)} orientations estimated too (median std "
              f"{float(np.median(cal.std['alpha'])):.2g} rad)")
    print(f"calibrate: {len(q)} measurements, {cal.iterations} iterations, converged {cal.converged}, "
          f"rank {cal.rank} of {len(cal.singular_values)}, rms residual {float(cal.rms):.3g}")
    for g, std in ((g, v) for g, v in cal.std.items() if g != "alpha"):
        value = offsets if g == "offsets" else np.asarray(getattr(cal.robot, g))
        print(f"  {g:<9} " + " ".join(f"{v: .9f}" for v in np.ravel(value))
              + "  (std " + " ".join(f"{s:.2g}" for s in np.ravel(std)) + ")")
    print(f"wrote {out}")
    return 0


def build_parser():
    p = _Parser(prog="jaxik", description="Kinematics of planar 3-RRR parallel manipulators.")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, required=True)

    s = sub.add_parser("ik", help="inverse kinematics of a pose, all 8 working modes")
    s.add_argument("x", type=_finite)
    s.add_argument("y", type=_finite)
    s.add_argument("alpha", type=_finite, help="orientation, radians (pi allowed: pi/4)")
    _add_robot_args(s)
    s.set_defaults(func=cmd_ik)

    s = sub.add_parser("fk", help="direct kinematics: every assembly mode for joint angles q")
    for name in ("q1", "q2", "q3"):
        s.add_argument(name, type=_finite)
    _add_robot_args(s)
    s.set_defaults(func=cmd_fk)

    s = sub.add_parser("position", help="position-only IK: the orientation is chosen")
    s.add_argument("x", type=_finite)
    s.add_argument("y", type=_finite)
    s.add_argument("--method", default="optimal", choices=["optimal", "crank", "hold"])
    s.add_argument("--mode", type=int, default=None, help="working mode 0..7 (default: best)")
    s.add_argument("--q1", type=_finite, help="held crank angle for --method hold")
    s.add_argument("--criterion", default="rms", help="criterion name (see jaxik.CRITERIA)")
    _add_robot_args(s)
    s.set_defaults(func=cmd_position)

    s = sub.add_parser("sweep", help="sweep an (x, y, alpha) grid and write workspace maps (.npz)")
    s.add_argument("--nx", type=_positive_int, default=200)
    s.add_argument("--ny", type=_positive_int, default=200)
    s.add_argument("--nalpha", type=_positive_int, default=36)
    s.add_argument("--x", type=_finite, nargs=2, default=None, metavar=("LO", "HI"),
                   help="x window (default: the robot's whole reach)")
    s.add_argument("--y", type=_finite, nargs=2, default=None, metavar=("LO", "HI"),
                   help="y window (default: the robot's whole reach)")
    s.add_argument("--alpha", type=_finite, nargs=2, default=(-math.pi, math.pi), metavar=("LO", "HI"))
    s.add_argument("--modes", type=int, nargs="+", default=None, help="working modes (default all)")
    s.add_argument("--no-error-maps", action="store_true", help="skip positioning-error/condition maps")
    s.add_argument("--out", default="sweep.npz", help="output .npz (written atomically)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_robot_args(s)
    s.set_defaults(func=cmd_sweep)

    s = sub.add_parser("calibrate", help="estimate the geometry and joint offsets from measured (q, pose) pairs")
    s.add_argument("data", help="CSV with a header naming q1,q2,q3,x,y (and alpha if measured), or .npz with "
                   "arrays q and pose")
    s.add_argument("--params", nargs="+", default=list(CALIBRATION_GROUPS), choices=CALIBRATION_GROUPS,
                   help="parameter groups to estimate (default all); the robot options give the nominal values")
    s.add_argument("--out", default="calibrated.toml", help="calibrated robot file (.toml, written atomically)")
    _add_robot_args(s)
    s.set_defaults(func=cmd_calibrate)

    s = sub.add_parser("figures", help="write the paper's figures (Figs. 5-14) and extra maps as PNG")
    s.add_argument("--out", default="figures", help="output folder")
    s.add_argument("--resolution", type=_positive_int, default=121, help="grid points per axis")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_robot_args(s)
    s.set_defaults(func=cmd_figures)
    return p


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        _setup_jax(args)
        return args.func(args)
    except UsageError as err:
        print(f"jaxik: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("jaxik: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

"""design: a symmetric robot's dimensions optimised for the (x, y, alpha) workspace volume."""

from __future__ import annotations

import math
import sys

from ._numbers import ANGLE_HELP, angle, finite, positive_int
from ._robot import add_robot_args, load_robot, robot_to_toml
from ._usage import UsageError, check_orientation_range, output_file

#: jaxik design's --starts and --steps bounds: every start holds about 2 MB of the volume's
#: work at once (5000 starts asked for 10.8 GB); steps cost time only.
MAX_DESIGN_STARTS, MAX_DESIGN_STEPS = 256, 100_000
#: jaxik design's --budget, relative to the --base-side-range: links longer than this many base
#: sides (or shorter than its inverse) are not a design, and their areas overflow.
MAX_DESIGN_BUDGET_RATIO = 1e6
#: What each optional robot field models, for jaxik design's refusals.
FIELD_MEANING = {"link_width": "link interference", "elbow_limits": "the elbow angle limits",
                 "platform_joint_limits": "the platform joint limits", "joint_limits": "the joint limits"}


def add_parsers(sub):
    """The design sub-parser."""
    s = sub.add_parser("design", help="optimise a symmetric robot's dimensions for workspace volume, by gradients",
                       description="Optimise the symmetric layout's base side, crank share and platform radius at "
                       "a fixed crank + coupler length for the largest (x, y, alpha) workspace volume. The robot "
                       "options give the start; it must be symmetric. Its joint limits (crank, elbow and "
                       "platform joint limits, which the volume honours), joint_offsets, torque_limits and "
                       "speed_limits are kept in the designed robot; link_width is refused (the volume does not "
                       "model interference: check a design with 'jaxik sweep').")
    s.add_argument("--alpha", type=angle, nargs=2, default=(-math.pi / 4, math.pi / 4), metavar=("LO", "HI"),
                   help=f"orientation range whose (x, y, alpha) volume is maximised, at most one turn, {ANGLE_HELP} "
                   "(default: -pi/4 pi/4)")
    s.add_argument("--budget", type=finite, default=None,
                   help="crank + coupler length, held fixed (default: the robot options' mean l1 + l2)")
    s.add_argument("--base-side-range", type=finite, nargs=2, default=(0.3, 3.0), metavar=("LO", "HI"),
                   help="allowed base side, length (default: 0.3 3)")
    s.add_argument("--platform-radius-range", type=finite, nargs=2, default=(0.05, 1.0), metavar=("LO", "HI"),
                   help="allowed platform circumradius, length (default: 0.05 1)")
    s.add_argument("--starts", type=positive_int, default=16, help=f"initial designs, the robot options' first, "
                   f"at most {MAX_DESIGN_STARTS} (default: %(default)s)")
    s.add_argument("--steps", type=positive_int, default=200, help=f"Adam steps per start, at most "
                   f"{MAX_DESIGN_STEPS} (default: %(default)s)")
    s.add_argument("--seed", type=positive_int, default=1, help="seed of the random starts (default: %(default)s)")
    s.add_argument("--out", default="designed.toml",
                   help="designed robot file (.toml, written atomically, loadable by --robot; default: %(default)s)")
    add_robot_args(s)
    s.set_defaults(func=cmd_design)


def _check_robot(robot):
    """The optional fields the design keeps (name -> value); UsageError where the robot is not
    one that design optimises."""
    import jaxik

    kept, refused = jaxik.design.volume_fields(robot)
    if refused:
        field = refused[0]
        raise UsageError(f"design: the robot has {field}, which the volume objective does not model "
                         f"({FIELD_MEANING.get(field, field)}); remove it to design, then check the design "
                         "with 'jaxik sweep'")
    if not jaxik.design.is_symmetric(robot):
        raise UsageError("design: the robot is not of the symmetric layout design optimises (equilateral base "
                         "and platform, S at the centroid, equal legs), and design does not substitute one for "
                         "it; give a symmetric robot (--robot with [symmetric], or --base-side, --crank, "
                         "--coupler, --platform-radius)")
    return kept


def _check_ranges(args, robot):
    """The link budget, the options checked against it; UsageError otherwise."""
    import numpy as np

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
    return budget


def _optimise(args, robot, budget, kept):
    """(start, its volume, the DesignResult) of the multi-start optimisation."""
    import jax.numpy as jnp
    import numpy as np

    import jaxik

    lo, hi = args.alpha
    (s_lo, s_hi), (r_lo, r_hi) = args.base_side_range, args.platform_radius_range
    bounds = (np.array([s_lo, 0.05, r_lo]), np.array([s_hi, 0.95, r_hi]))
    base_family = jaxik.design.budget_family(budget)
    if kept:
        def family(theta):
            return base_family(theta).replace(**kept)
    else:
        family = base_family  # cached per budget: its compiled code is reused
    for corner in np.array(np.meshgrid(*zip(*bounds, strict=True))).reshape(3, -1).T:  # every design is a robot
        family(corner)
    objective = lambda r: jaxik.orientation_volume(r, alpha_range=(lo, hi))
    start = np.clip(jaxik.design.budget_parameters(robot, budget), bounds[0], bounds[1])
    before = float(objective(family(jnp.asarray(start))))
    init = np.vstack([start, np.random.default_rng(args.seed).uniform(bounds[0], bounds[1], (args.starts - 1, 3))])
    res = jaxik.design.optimize(objective, family, bounds, starts=args.starts, steps=args.steps, seed=args.seed,
                                init=init)
    return start, before, res


def cmd_design(args):
    robot = load_robot(args)
    out = output_file(args.out, ".toml")
    check_orientation_range(*args.alpha, "design: --alpha")
    for option, value, limit in (("--starts", args.starts, MAX_DESIGN_STARTS),
                                 ("--steps", args.steps, MAX_DESIGN_STEPS)):
        if value > limit:
            raise UsageError(f"design: {option} must be at most {limit}, got {value}"
                             + (" (each start holds about 2 MB at once)" if option == "--starts" else ""))
    kept = _check_robot(robot)
    budget = _check_ranges(args, robot)
    try:
        start, before, res = _optimise(args, robot, budget, kept)
    except ValueError as err:
        raise UsageError(f"design: {err}") from None
    return _report(args, robot, out, budget, kept, start, before, res)


def _report(args, robot, out, budget, kept, start, before, res):
    import numpy as np

    import jaxik

    from .._io import atomic_path

    lo, hi = args.alpha
    theta = np.asarray(res.theta, float)
    print(f"design: maximise the (x, y, alpha) workspace volume over alpha in [{lo:.6g}, {hi:.6g}] rad, "
          f"symmetric layout, crank + coupler = {budget:.6g}; {args.starts} starts x {args.steps} Adam steps"
          + (f"; kept from the robot: {', '.join(kept)}" if kept else ""))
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
    if kept:
        notes.append(f"kept from the robot designed from: {', '.join(kept)}")
    with atomic_path(out) as tmp:
        tmp.write_text(robot_to_toml(res.robot.replace(length_unit=robot.length_unit), notes))
    print(f"wrote {out}")
    return 0

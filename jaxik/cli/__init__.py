"""The ``jaxik`` command line: ik, fk, position, sweep, merge, area, loci, calibrate, design,
plot, animate, figures.

Bad input exits with status 2 and a one-line message; nothing partial is written. One module
per family of subcommands, each holding its sub-parsers beside their handlers
(``_kinematics``: ik, fk, position; ``_sweep``: sweep, merge, area, loci; ``_calibrate``;
``_design``; ``_figures``: plot, animate, figures), on shared modules: ``_numbers`` (the number
grammar), ``_usage`` (UsageError, the parser class, --out checks), ``_robot`` (the robot
options), ``_readers`` (CSV and .npz inputs), ``_batch`` (batch rows and their writers);
``_app`` assembles the parser and runs :func:`main`. Importing it imports no JAX.
"""

from ._app import build_parser, main
from ._calibrate import read_measurements
from ._numbers import parse_number
from ._robot import robot_from_toml, robot_to_toml
from ._usage import UsageError

__all__ = ["main", "build_parser", "parse_number", "UsageError", "robot_from_toml", "robot_to_toml",
           "read_measurements"]

"""What every subcommand shares about refusing input: the UsageError (one line, exit status
2), the parser that raises it, --version, and the checks of --out and orientation ranges."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ._numbers import parse_number


class UsageError(Exception):
    """A user mistake: reported in one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are UsageErrors and that reads '-pi/4' as a value."""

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


class VersionAction(argparse.Action):
    """--version, importing jaxik's modules (and so JAX) only when asked."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from .. import __version__

        print(f"jaxik {__version__}")
        parser.exit()


def output_file(name, suffix, option: str = "--out") -> Path:
    """``option``'s file (--out) as a Path with ``suffix``: not a folder, in a writable folder
    (created if needed); checked before any work. A symlink is kept: the write replaces its
    target."""
    from .._io import output_target

    out = Path(name)
    if out.suffix != suffix:
        raise UsageError(f"{option} must end in {suffix}, got {name}")
    try:
        output_target(out)
    except ValueError as err:
        raise UsageError(f"{option}: {err}") from None
    return out


def check_orientation_range(lo, hi, option):
    """LO < HI and HI - LO <= 2 pi (a longer range is not one turn of the platform: most likely
    degrees read as radians); UsageError otherwise."""
    if not lo < hi:
        raise UsageError(f"{option} needs LO < HI, got {lo:.6g} {hi:.6g}")
    if hi - lo > 2 * math.pi * (1 + 1e-12):
        raise UsageError(f"{option} spans {hi - lo:.6g} rad, more than one turn (2 pi): degrees? write 30deg "
                         "(angles are radians unless suffixed deg)")

"""The number grammar of the command line: numbers with pi, * and /, the deg suffix of angles,
the argparse types built on it (finite, angle, seconds, positive_int, resolution), and how
numbers are written back (table cells, round-trip text)."""

from __future__ import annotations

import argparse
import math
import re
import sys

from .._units import SUSPECT_RADIANS

#: The help text of every angle argument.
ANGLE_HELP = "radians, or degrees with the suffix deg: -3*pi/4, -135deg"
#: figures --resolution bounds: contours need a few points; 1001 is already ~70x the default's work.
MIN_RESOLUTION, MAX_RESOLUTION = 5, 1001

_NUMBER = r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
_TOKEN = re.compile(rf"\s*(?:({_NUMBER})|(pi|\u03c0)|([-+*/]))", re.ASCII | re.IGNORECASE)
_DEGREES = re.compile(r"\s*(?:deg|\u00b0)\s*\Z", re.ASCII | re.IGNORECASE)
_SYNTAX = "write a number or pi, with * and /: -3*pi/4"


def parse_number(text: str, degrees: bool = False) -> float:
    """A float written as a number or ``pi`` (also ``π``), with an optional sign on each factor,
    multiplied or divided: '0.5', '-1e-3', 'pi/4', '-3*pi/4', '2*pi/3'. Nothing else (no sums,
    no brackets, no '2pi': write '2*pi'); never evaluated as code. With ``degrees`` (an angle),
    a trailing ``deg`` (or ``°``; a space before it allowed) gives degrees, returned in
    radians: '30deg', '-45deg', '90/4deg', '30 deg'; without pi ('pi/6' is radians already).
    ValueError otherwise.

    >>> parse_number("-3*pi/4") == -3 * math.pi / 4, parse_number("90deg", degrees=True) == math.pi / 2
    (True, True)
    """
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
    return _product(text, _tokens(text))


def _tokens(text):
    """The numbers, pi's and operators of ``text``; ValueError at anything else."""
    pos, end, tokens = 0, len(text.rstrip()), []
    while pos < end:
        m = _TOKEN.match(text, pos)
        if not m:
            raise ValueError(f"not a number: {text!r} ({_SYNTAX})")
        tokens.append(m.group(1) or m.group(2) or m.group(3))
        pos = m.end()
    return tokens


def _product(text, tokens):
    """The value of signed factors joined by * and /."""
    value, i, op = 1.0, 0, "*"
    while True:
        sign = 1.0
        if i < len(tokens) and tokens[i] in "+-":
            sign = -1.0 if tokens[i] == "-" else 1.0
            i += 1
        if i == len(tokens) or tokens[i] in "+-*/":
            raise ValueError(f"not a number: {text!r} ({_SYNTAX})")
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


def finite(text, degrees=False):
    """argparse type: a finite number of the grammar (a length, unless ``degrees``)."""
    try:
        v = parse_number(text, degrees=degrees)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return v


def number(text):
    """argparse type: a finite number of the grammar without a unit (an index, a ratio)."""
    return finite(text)


def angle(text):
    """An angle: radians, or degrees with the suffix deg (30deg); returned in radians."""
    return finite(text, degrees=True)


def single_angle(text):
    """:func:`angle`, for a pose's or joint's own angle (not a range's end, which is checked
    as a range): one beyond a turn without the suffix is computed as given, with a hint on
    stderr."""
    v = angle(text)
    if abs(v) > SUSPECT_RADIANS and "deg" not in str(text):
        print(f"jaxik: warning: angle {text} read as radians (more than a turn): degrees? write {text}deg",
              file=sys.stderr)
    return v


def seconds(text):
    """A duration in seconds (a positive finite number)."""
    v = finite(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return v


def positive_int(text):
    """argparse type: a positive integer in plain decimal digits."""
    if not re.fullmatch(r"\s*[+-]?[0-9]+\s*", text, re.ASCII):
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}")
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be positive, got {v}")
    return v


def resolution(text):
    """argparse type: a grid resolution in MIN_RESOLUTION..MAX_RESOLUTION."""
    v = positive_int(text)
    if not MIN_RESOLUTION <= v <= MAX_RESOLUTION:
        raise argparse.ArgumentTypeError(f"must be in {MIN_RESOLUTION}..{MAX_RESOLUTION}, got {v}")
    return v


def table_number(v, f32=False):
    """A number of a table: float64 to 10 decimals, float32 to float32's shortest repr."""
    if v != v:
        return "nan"
    if f32:
        import numpy as np

        return str(np.float32(v))
    return f"{v: .10f}"


def float_text(f32):
    """Number -> text: float64 to its shortest round-trip repr (up to 17 digits), float32 to
    float32's (up to 9), never digits beyond the computation's precision."""
    import numpy as np

    if f32:
        return lambda v: str(np.float32(v))
    return repr

"""The input files of the command line, read in bounded chunks: CSV (one rule for every reader:
a named header, then data rows) and .npz (1-D real arrays, headers checked against the stored
size before anything is read)."""

from __future__ import annotations

import csv
import math
import re
import sys
import zipfile
import zlib
from pathlib import Path

from ._usage import UsageError

#: The longest line of a CSV input, in characters (newline included): a longer one (a binary
#: file, /dev/zero) is refused with its line number instead of being read on without bound.
MAX_LINE_CHARS = 1 << 20
#: The most rows a command that holds the whole file (calibrate, animate) reads.
MAX_WHOLE_FILE_ROWS = 10 ** 6
#: Inputs solved together: every chunk (the last one padded) has this shape, so one compiled
#: kernel serves a whole file, and memory stays bounded whatever the file's length.
BATCH_CHUNK = 8192
#: A number cell of a CSV: plain decimals only.
CELL = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
#: Errors of a damaged .npz (a zip member cut short, a bad deflate stream).
NPZ_ERRORS = (OSError, ValueError, zipfile.BadZipFile, EOFError, zlib.error)


def input_chunks(source, columns, chunk=BATCH_CHUNK, optional=(), max_rows=None):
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
    if source != "-" and Path(source).suffix == ".npz":
        yield from _npz_chunks(source, columns, chunk, max_rows)
        return
    fh = sys.stdin if source == "-" else _open_text(source)
    name = "standard input" if source == "-" else source
    reader = None
    try:
        reader = csv.reader(_bounded_lines(fh, name))
        columns, idx, width = _csv_header(reader, name, tuple(columns), optional)
        yield None                                   # the header is good: the caller may start work
        yield from _csv_rows(reader, name, columns, idx, width, chunk, max_rows)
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


def _csv_header(reader, name, columns, optional):
    """(columns read, their indices in a row, the row width) from the header line, checked."""
    header = None
    for r in reader:
        if r and "".join(r).strip() and not r[0].lstrip().startswith("#"):
            header = [h.strip().lower().lstrip("\ufeff") for h in r]
            break
    if header is None:
        raise UsageError(f"{name}: empty (expected a header naming {', '.join(columns)})")
    columns = columns + tuple(c for c in optional if c in header)
    missing = [c for c in columns if c not in header]
    if missing:
        raise UsageError(f"{name}: the header must name {', '.join(columns)}; missing {', '.join(missing)} "
                         f"(got {', '.join(header)})")
    twice = [c for c in columns if header.count(c) > 1]
    if twice:
        raise UsageError(f"{name}: the header names {', '.join(twice)} more than once")
    return columns, [header.index(c) for c in columns], len(header)


def _csv_rows(reader, name, columns, idx, width, chunk, max_rows):
    """The data rows after the header, in chunks of ``chunk`` rows."""
    import numpy as np

    buf, rows_seen, blank = [], 0, None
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
        buf.append(_row_values(r, name, reader.line_num, columns, idx))
        if max_rows is not None and rows_seen + len(buf) > max_rows:
            raise UsageError(f"{name}: more than {max_rows} rows (this command holds them all in memory)")
        if len(buf) == chunk:
            yield np.array(buf, float)
            rows_seen += len(buf)
            buf = []
    if buf:
        yield np.array(buf, float)


def _row_values(r, name, line, columns, idx):
    """The floats of one row's number columns; UsageError naming the first bad cell."""
    match = CELL.fullmatch
    try:
        cells = [r[i].strip() for i in idx]
        if not all(match(c) for c in cells):
            raise ValueError
        values = [float(c) for c in cells]
    except ValueError:
        values = None
    if values is not None and not all(math.isfinite(v) for v in values):
        bad = next(c for c, v in zip(columns, values, strict=True) if not math.isfinite(v))
        raise UsageError(f"{name}, line {line}, column {bad}: "
                         f"{r[idx[columns.index(bad)]].strip()!r} overflows")
    if values is None:
        bad = next(c for i, c in zip(idx, columns, strict=True) if not match(r[i].strip()))
        raise UsageError(f"{name}, line {line}, column {bad}: bad number "
                         f"{_shown(r[idx[columns.index(bad)]])} (plain decimals only)") from None
    return values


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


def csv_columns(path, required, optional=(), max_rows=MAX_WHOLE_FILE_ROWS):
    """The columns ``required`` and those of ``optional`` the header names, (N, k), from a whole
    CSV, read by the batch reader (:func:`input_chunks`: the same header, cell and line rules),
    at most ``max_rows`` rows."""
    import numpy as np

    chunks = input_chunks(str(path), tuple(required), optional=tuple(optional), max_rows=max_rows)
    next(chunks)                                     # the header
    parts = list(chunks)
    return np.concatenate(parts) if parts else np.zeros((0, len(required)))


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
    from .._io import open_npy_member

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


def npz_open(path, names, optional=()):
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
        close_npz(zf, members)
        if isinstance(err, NPZ_ERRORS):
            raise UsageError(f"{path}: not a readable .npz: {err}") from None
        raise
    return zf, members


def close_npz(zf, members):
    """Close the members :func:`npz_open` opened, and their file."""
    for fh, *_ in members.values():
        fh.close()
    zf.close()


def _npz_chunks(path, columns, chunk, max_rows=None):
    """The chunks of :func:`input_chunks` from an .npz of 1-D real arrays of one length,
    ``chunk`` values of each array at a time (a compressed file is never held whole)."""
    zf, members = npz_open(path, columns)
    try:
        n = _npz_length(path, columns, members)
        if max_rows is not None and n > max_rows:
            raise UsageError(f"{path}: more than {max_rows} rows (this command holds them all in memory)")
        yield None
        for k in range(0, n, chunk):
            yield _npz_chunk(path, columns, members, k, min(chunk, n - k))
    except (OSError, zipfile.BadZipFile, EOFError, zlib.error) as err:
        raise UsageError(f"{path}: not a readable .npz: {err}") from None
    finally:
        close_npz(zf, members)


def _npz_length(path, columns, members):
    """The common length of the 1-D arrays ``columns``; UsageError otherwise."""
    for c in columns:
        if len(members[c][2]) != 1:
            raise UsageError(f"{path}: array {c} must be 1-D real numbers, got {members[c][1]} of shape "
                             f"{members[c][2]}")
    lengths = [members[c][2][0] for c in columns]
    if len(set(lengths)) != 1:
        raise UsageError(f"{path}: arrays {', '.join(columns)} differ in length: {lengths}")
    return lengths[0]


def _npz_chunk(path, columns, members, k, m):
    """(m, len(columns)) the next m values of every array, from index k; all finite."""
    import numpy as np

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
    return out

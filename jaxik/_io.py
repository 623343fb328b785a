"""Atomic file output: write to a temporary file in the target folder, then rename."""

from __future__ import annotations

import contextlib
import os
import secrets
import stat
import tempfile
from pathlib import Path
from typing import NamedTuple

#: Temporary files of the atomic writes in progress (paths as str); see :func:`remove_pending`.
_PENDING: set = set()
#: Folders created for the atomic writes in progress, deepest first (removed with them if empty).
_PENDING_DIRS: list = []


def check_writable_dir(folder) -> Path:
    """Create ``folder`` if needed and check it is writable; ValueError otherwise."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"output folder {str(folder)!r} is a file")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ValueError(f"cannot create output folder {str(folder)!r}: {err.strerror}") from None
    if not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"output folder {str(folder)!r} is not writable")
    try:  # access() says yes as root and on file systems like /proc that refuse new files
        fd, probe = tempfile.mkstemp(prefix=".jaxik-probe-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise ValueError(f"output folder {str(folder)!r} is not writable (a new file there failed: "
                         f"{err.strerror})") from None
    return folder


def output_target(path, create: bool = False) -> Path:
    """The file a write to ``path`` replaces: ``path`` itself, or a symlink's final target
    (written through, the link kept). ValueError if that is a folder or its folder cannot
    be written. A missing folder is checked through its nearest existing parent and created
    only with ``create`` (at write time, so a command that fails before it leaves none)."""
    path = Path(path)
    if os.path.islink(path):
        try:
            path = Path(os.path.realpath(path, strict=True))
        except FileNotFoundError:  # a dangling link: the write creates its target
            path = Path(os.path.realpath(path))
        except OSError as err:  # a loop of links
            raise ValueError(f"{str(path)!r} is a symbolic link that cannot be followed: {err.strerror}") from None
    if path.is_dir():
        raise ValueError(f"{str(path)!r} is a folder, not a file")
    folder = path.parent if str(path.parent) else Path(".")
    if create or folder.exists():
        check_writable_dir(folder)
    else:
        top = folder
        while not top.parent.exists() and top.parent != top.parent.parent:
            top = top.parent
        if not top.parent.is_dir():
            raise ValueError(f"cannot create output folder {str(folder)!r}: {str(top.parent)!r} is a file")
        try:  # a probe: access() says yes as root and on file systems like /proc that refuse
            top.mkdir()
            top.rmdir()
        except OSError as err:
            raise ValueError(f"cannot create output folder {str(folder)!r}: {err.strerror}") from None
    return path


@contextlib.contextmanager
def atomic_path(path, suffix=None):
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    Nothing partial is ever left at ``path``; the temporary file, and the folders created for
    it, are removed on error, and,
    while the write is in progress, listed for :func:`remove_pending` (a signal handler's
    last resort). A symlink at ``path`` is written through: its target is replaced.
    """
    with _removed_if_failing(_missing_folders(Path(path))):
        path = output_target(path, create=True)
        suffix = path.suffix if suffix is None else suffix
        while True:  # the name is registered before the file exists, so no signal can orphan it
            tmp = str(path.parent / f".{path.name}.{secrets.token_hex(4)}{suffix}")
            _PENDING.add(tmp)
            try:  # 0o666 less the umask: the permissions of an ordinary new file
                os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
                break
            except FileExistsError:
                _PENDING.discard(tmp)
            except BaseException:
                _PENDING.discard(tmp)
                raise
        try:
            yield Path(tmp)
            with contextlib.suppress(FileNotFoundError):  # a file replaced keeps its permissions
                os.chmod(tmp, stat.S_IMODE(os.stat(path).st_mode))
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            raise
        finally:
            _PENDING.discard(tmp)


@contextlib.contextmanager
def _removed_if_failing(made):
    """The folders ``made`` (about to be created, outermost first) are listed for
    :func:`remove_pending` during the ``with`` body, and removed again where they are left
    empty if the body fails."""
    _PENDING_DIRS.extend(made)
    try:
        yield
    except BaseException:
        _remove_empty(made)
        raise
    finally:
        for folder in made:
            with contextlib.suppress(ValueError):
                _PENDING_DIRS.remove(folder)


@contextlib.contextmanager
def output_folder(folder):
    """:func:`check_writable_dir` for the writes of the ``with`` body (a command's outputs): if
    the body fails, the folders created here are removed again where it left them empty (also
    by :func:`remove_pending`)."""
    with _removed_if_failing(_missing_folders(Path(folder) / "file")):
        yield check_writable_dir(folder)


def _missing_folders(path) -> list:
    """The folders above ``path`` that do not exist yet, deepest first (those a write creates)."""
    if os.path.islink(path):
        return []
    folder, missing = Path(os.path.abspath(path)).parent, []
    while not folder.exists() and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    return missing


def _remove_empty(folders) -> None:
    """Remove those of ``folders`` (deepest first) that a failed write created and left empty."""
    for folder in folders:
        with contextlib.suppress(OSError):  # not empty (someone else wrote there), or gone
            folder.rmdir()


def remove_pending() -> None:
    """Remove the temporary files of atomic writes still in progress, and the folders created
    for them where empty (before a hard exit)."""
    for tmp in list(_PENDING):
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        _PENDING.discard(tmp)
    _remove_empty(list(_PENDING_DIRS))
    _PENDING_DIRS.clear()


def peak_rss_mb() -> float:
    """Peak resident memory of this process in MiB (VmHWM; ru_maxrss would include what a
    parent held before fork/exec)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


class NpyHeader(NamedTuple):
    """The header of one array of an .npz, read without its data."""

    shape: tuple
    fortran: bool
    dtype: object
    claimed: int      #: bytes the header's shape and dtype take
    stored: int       #: bytes of data the archive holds for it (uncompressed)


def open_npy_member(zf, info):
    """(file positioned at the data, :class:`NpyHeader`) of the .npy member ``info`` of an open
    ZipFile; ValueError for a bad header or one whose claimed size differs from the stored
    data (a header claiming a huge shape), before anything is allocated for the data."""
    import numpy as np

    fh = zf.open(info)
    try:
        version = np.lib.format.read_magic(fh)
        if version not in ((1, 0), (2, 0)):
            raise ValueError(f"unsupported .npy format version {version}")
        read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, fortran, dtype = read(fh)
        claimed, stored = int(np.prod(shape, dtype=object)) * dtype.itemsize, info.file_size - fh.tell()
        if claimed != stored:
            raise ValueError(f"its header claims shape {shape} ({claimed} bytes), but the file holds {stored} "
                             "bytes of it")
    except BaseException:
        fh.close()
        raise
    return fh, NpyHeader(shape, fortran, dtype, claimed, stored)

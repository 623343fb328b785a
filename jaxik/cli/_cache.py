"""cache info and cache clear: the persistent compilation cache every other command uses
(see :mod:`jaxik._cache`)."""

from __future__ import annotations


def add_parsers(sub):
    """The cache sub-parser, with its info and clear subcommands."""
    s = sub.add_parser("cache", help="the compilation cache: where it is, its size; clear it")
    inner = s.add_subparsers(dest="cache_command", parser_class=type(s), required=True,
                             help="info: where the cache is, its entries and size; clear: empty it")
    i = inner.add_parser("info", help="print the cache folder, whether it is on, its entries and size")
    i.set_defaults(func=cmd_info)
    c = inner.add_parser("clear", help="remove the compiled kernels (jaxik's entries only; no other file)")
    c.set_defaults(func=cmd_clear)


def _size(n) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000


def cmd_info(args):
    from .._cache import ENV_DIR, ENV_OFF, cache_info

    info = cache_info()
    where = f"{ENV_DIR}" if _env(ENV_DIR) else "the user's cache directory"
    state = (f"on (set {ENV_OFF}=1 to turn it off)" if info.on else f"off ({info.problem})" if info.problem
             else f"off ({ENV_OFF}={_env(ENV_OFF)})")
    print(f"directory  {info.directory}  (from {where})")
    print(f"state      {state}")
    print(f"entries    {info.entries}")
    print(f"size       {_size(info.size)}")
    return 0


def cmd_clear(args):
    import sys

    from .._cache import cache_dir, clear_cache

    try:
        count, size = clear_cache()
    except ValueError as err:
        print(f"jaxik: error: cache clear: {err}", file=sys.stderr)
        return 1
    print(f"cache: removed {count} entr{'y' if count == 1 else 'ies'} ({_size(size)}) from {cache_dir()}")
    return 0


def _env(name):
    import os

    return os.environ.get(name, "")

"""How much memory a run may take: the host's and the default device's free memory, and the
one check that refuses a run before it allocates."""

from __future__ import annotations

import os


def host_available() -> int | None:
    """Bytes of host memory available to a new allocation (Linux MemAvailable, else the
    physical memory), or None when unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):
        return None


def device_available() -> int | None:
    """Bytes free on the default device (its memory statistics on an accelerator; the host's
    available memory on the CPU), or None when unknown."""
    try:
        import jax

        device = jax.devices()[0]
        if device.platform != "cpu":
            stats = device.memory_stats() or {}
            if "bytes_limit" in stats:
                return int(stats["bytes_limit"]) - int(stats.get("bytes_in_use", 0))
    except Exception:  # a backend without statistics: fall back to the host's figure
        pass
    return host_available()


def format_bytes(n: float) -> str:
    """``1.23 GB``-style size."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} bytes"


def check_memory(fn: str, need: float, what: str, advice: str = "use fewer points", device: bool = False) -> None:
    """ValueError where ``need`` bytes exceed the available host (or, with ``device``, default
    device) memory: ``fn: what needs about X of memory, more than the Y available; advice``."""
    avail = device_available() if device else host_available()
    if avail is not None and need > avail:
        raise ValueError(f"{fn}: {what} needs about {format_bytes(need)} of memory, more than the "
                         f"{format_bytes(avail)} available; {advice}")

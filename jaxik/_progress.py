"""Progress bars of the long runs: tqdm on standard error where it is a terminal, refreshed
while one long step runs; nothing where it is not (a pipe, a file), where turned off, or
where tqdm is not installed."""

from __future__ import annotations

import sys
import threading

#: Seconds between redraws while no step ends (so the elapsed time moves during a long compile).
REFRESH_SECONDS = 1.0
#: The bars that :func:`tick` advances (innermost last): a jitted loop reports its steps there.
_ACTIVE: list = []


def tick(*_):
    """One step of the innermost active bar (see :meth:`Progress.active`); a host callback of
    jitted loops (``jax.debug.callback(tick)``), a no-op where no bar is active."""
    if _ACTIVE:
        _ACTIVE[-1].update()


def shows(enabled=True, stream=None) -> bool:
    """Whether a bar is drawn: ``enabled``, ``stream`` (default standard error) a terminal,
    and tqdm importable."""
    stream = sys.stderr if stream is None else stream
    if not enabled:
        return False
    try:
        if not stream.isatty():
            return False
    except (AttributeError, ValueError):  # a closed or replaced stream
        return False
    try:
        import tqdm  # noqa: F401
    except ImportError:
        return False
    return True


class Progress:
    """A progress bar, or nothing (see :func:`shows`). ``update(n)`` after each step;
    a context manager; ``wrap(iterable)`` counts its items."""

    def __init__(self, *, total=None, desc="", unit="it", enabled=True, stream=None):
        self.bar = None
        if not shows(enabled, stream):
            return
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr if stream is None else stream,
                        dynamic_ncols=True, leave=False, mininterval=0.2)
        self._stop = threading.Event()
        self._ticker = threading.Thread(target=self._tick, name="jaxik-progress", daemon=True)
        self._ticker.start()

    def _tick(self):
        while not self._stop.wait(REFRESH_SECONDS):
            try:
                self.bar.refresh()
            except Exception:  # a closed stream at exit: stop redrawing
                return

    def update(self, n=1):
        if self.bar is not None:
            self.bar.update(n)

    def describe(self, text):
        """Show ``text`` beside the bar (the step now running)."""
        if self.bar is not None:
            self.bar.set_postfix_str(text, refresh=True)

    def active(self):
        """A context in which :func:`tick` advances this bar."""
        import contextlib

        @contextlib.contextmanager
        def scope():
            _ACTIVE.append(self)
            try:
                yield self
            finally:
                _ACTIVE.remove(self)

        return scope()

    def wrap(self, iterable):
        for item in iterable:
            yield item
            self.update()

    def close(self):
        if self.bar is not None:
            self._stop.set()
            self._ticker.join(timeout=2 * REFRESH_SECONDS)
            self.bar.refresh()  # the last count is drawn once, however fast the last step was
            self.bar.close()
            self.bar = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

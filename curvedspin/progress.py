"""Progress: the library reports a fraction done to a callback; the command line renders it.

One mechanism for every long loop (time evolution, semiclassical comparisons, trajectories,
sweeps): a library function takes ``progress``, a :data:`ProgressCallback` called with the
fraction of its work done (0 … 1), or None for silence. :func:`terminal_progress` is the
renderer — a tqdm bar on stderr when stderr is a terminal and the run is not ``quiet``,
nothing otherwise (a piped or quiet run never imports tqdm). :func:`steps` is what a loop
uses to report its steps through the callback.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["ProgressCallback", "terminal_progress", "steps", "Steps", "progress"]

ProgressCallback = Callable[[float], None]
_TICKS = 1000


@contextmanager
def terminal_progress(desc: str, quiet: bool = False) -> Iterator[ProgressCallback | None]:
    """A callback drawing a tqdm bar labelled ``desc`` on stderr (closed on exit), or None
    when ``quiet`` or stderr is not a terminal."""
    if quiet or sys.stderr is None or not sys.stderr.isatty():
        yield None
        return
    from tqdm import tqdm

    with tqdm(total=_TICKS, desc=desc, leave=False, file=sys.stderr) as bar:
        shown = [0]

        def report(fraction: float) -> None:
            n = int(_TICKS * min(max(fraction, 0.0), 1.0))
            if n > shown[0]:
                bar.update(n - shown[0])
                shown[0] = n

        yield report


class Steps:
    """Counts a loop's steps and reports ``done / total`` to the callback (if any)."""

    def __init__(self, total: int, callback: ProgressCallback | None) -> None:
        self.total, self.callback, self.done = max(int(total), 1), callback, 0

    def update(self, n: int = 1) -> None:
        self.done += n
        if self.callback is not None:
            self.callback(self.done / self.total)


@contextmanager
def steps(total: int, progress: ProgressCallback | None = None, *, quiet: bool = True,
          desc: str = "") -> Iterator[Steps]:
    """A :class:`Steps` counter for a loop of ``total`` steps reporting to ``progress``;
    without a callback and not ``quiet``, to a :func:`terminal_progress` bar."""
    if progress is not None or quiet:
        yield Steps(total, progress)
        return
    with terminal_progress(desc) as report:
        yield Steps(total, report)


def progress(total: int, quiet: bool, desc: str):
    """``steps(total, quiet=quiet, desc=desc)``: a counter drawing a bar on a terminal
    unless ``quiet`` (the command line's own loops)."""
    return steps(total, None, quiet=quiet, desc=desc)

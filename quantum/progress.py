"""Progress bars: tqdm on a terminal, nothing when stderr is piped or ``quiet`` is set.

One helper for the library's long loops (time evolution, semiclassical comparisons) and the
command line alike, so every bar behaves the same way.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from tqdm import tqdm

__all__ = ["progress"]


def progress(total: int, quiet: bool, desc: str) -> tqdm:
    """A tqdm bar of ``total`` steps on stderr (a context manager; closes itself)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, disable=quiet or not sys.stderr.isatty(),
                leave=False, file=sys.stderr)

"""The one progress bar of every ``shh`` command, on tqdm.

    bar(total, desc, unit="it", enabled=None, stream=None) -> tqdm.tqdm
    draws(enabled=None, stream=None) -> bool

* ``enabled``: ``None`` draws only when the stream is a terminal (tqdm's ``disable=None``),
  so a redirected or captured stderr gets no ``\\r`` lines; ``False`` never draws (``--quiet``);
  ``True`` always draws (tests pass it with a ``StringIO``).
* ``stream``: where to draw; ``None`` is ``sys.stderr`` at the time of the call.
* ``total``: the expected count, or ``None`` while unknown (set ``.total`` later).

The result is a plain tqdm bar: a context manager that leaves its final line on close;
``.update(n)`` advances it, ``.set_postfix_str(text)`` shows a note after it.  A disabled bar
accepts the same calls and draws nothing; :func:`draws` says beforehand whether a bar will
draw, for a caller whose total costs work to estimate.
"""
from __future__ import annotations

import sys
from typing import Optional, TextIO

from tqdm import tqdm


def bar(total: Optional[int], desc: str, unit: str = "it", enabled: Optional[bool] = None,
        stream: Optional[TextIO] = None) -> tqdm:
    """A progress bar of ``total`` ``unit``s labelled ``desc`` (see the module docstring)."""
    return tqdm(total=total, desc=desc, unit=unit, file=stream,
                disable=None if enabled is None else not enabled,
                leave=True, dynamic_ncols=True)


def draws(enabled: Optional[bool] = None, stream: Optional[TextIO] = None) -> bool:
    """Whether ``bar(..., enabled=enabled, stream=stream)`` draws (tqdm's rule for ``disable=None``:
    a stream that says it is not a terminal gets no bar)."""
    if enabled is not None:
        return bool(enabled)
    stream = sys.stderr if stream is None else stream
    return not (hasattr(stream, "isatty") and not stream.isatty())

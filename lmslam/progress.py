"""Progress bars that suit where the output goes.

On a terminal: tqdm's bar. Into a log (a pipe, ``nohup``, CI): a plain line at the start, then one every
`LOG_INTERVAL_S` and one at the end, because a bar redrawn with carriage returns turns hours of a run into one
unreadable line (and tqdm's own default for a non-terminal is to show nothing at all).
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Sized
from typing import IO, Any

from tqdm import tqdm

#: Seconds between two progress lines in a log.
LOG_INTERVAL_S = 60.0
#: A log line: tqdm's without the bar (and without a share or the time left when the total is unknown).
_LOG_FORMAT = "{desc}: {percentage:3.0f}% {n_fmt}/{total_fmt} [{elapsed}<{remaining}, {rate_fmt}{postfix}]"
_LOG_FORMAT_OPEN = "{desc}: {n_fmt} [{elapsed}, {rate_fmt}{postfix}]"


class _LogLines(tqdm):  # type: ignore[type-arg]
    """tqdm writing each refresh as a line of its own, and the final state (overall rate) when closed."""

    def display(self, msg: str | None = None, pos: int | None = None) -> bool:
        if msg == "":  # tqdm clearing its bar: nothing was drawn in place
            return False
        self.fp.write((self.__str__() if msg is None else msg) + "\n")
        self.fp.flush()
        return True

    def close(self) -> None:
        if not self.disable and self.n != self.initial:  # a bar with nothing to do has said all at its start
            self._ema_dt = lambda: None  # the last line shows the overall rate, not a moving average
            self.display()
        super().close()


def progress(
    iterable: Iterable[Any] | None = None, *, quiet: bool = False, file: IO[str] | None = None, **kwargs: Any
) -> tqdm:  # type: ignore[type-arg]
    """A tqdm bar over ``iterable`` (or one to ``update`` by hand: ``total=``), written to ``file`` (stderr);
    ``quiet``: none. Other keywords go to tqdm (``desc``, ``unit``, ``total``, ``initial``, ...)."""
    out = sys.stderr if file is None else file
    if quiet:
        return tqdm(iterable, disable=True, **kwargs)
    if out.isatty():
        return tqdm(iterable, file=out, dynamic_ncols=True, **kwargs)
    kwargs.pop("mininterval", None)
    total = kwargs.get("total", len(iterable) if isinstance(iterable, Sized) else None)
    kwargs["bar_format"] = _LOG_FORMAT if total is not None else _LOG_FORMAT_OPEN
    # tqdm's monitor thread redraws a bar not drawn for `maxinterval` (10 s) seconds: below the interval,
    # that put a second, stale line into the log after every line
    kwargs["maxinterval"] = max(float(kwargs.get("maxinterval", 0.0)), LOG_INTERVAL_S)
    return _LogLines(iterable, file=out, mininterval=LOG_INTERVAL_S, leave=False, **kwargs)

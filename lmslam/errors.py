"""The toolkit's exceptions: every user-facing failure is one of these, printed by the CLI as one line.

They pickle with their fields (``__reduce__``), so one raised in a worker process (a process pool's, a Dask
worker's) reaches the caller as itself instead of breaking the pool.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

#: Set (to anything but 0) to print a one-line error's traceback above it, for a bug in a policy or method
#: of one's own: the line names where the plugin raised, the traceback how it got there.
TRACEBACK_ENV = "LMSLAM_TRACEBACK"


def print_error(err: BaseException, prefix: str = "lmslam: error") -> None:
    """``err`` as the one line a command ends with (on stderr), and its traceback where $LMSLAM_TRACEBACK
    asks for it (one from a worker process included: the pool chains it as the cause)."""
    if os.environ.get(TRACEBACK_ENV, "0") not in ("", "0"):
        traceback.print_exception(err, file=sys.stderr)
    print(f"{prefix}: {err}", file=sys.stderr)


class LmslamError(Exception):
    """Base of every error the toolkit raises on purpose (bad input, bad config, missing data)."""


class DataFormatError(LmslamError, ValueError):
    """A data or map file is malformed; names the file, the line (when there is one) and why."""

    def __init__(self, path: str | Path, line: int | None, why: str) -> None:
        self.path = str(path)
        self.line = line
        self.why = why
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {why}")

    def __reduce__(self) -> tuple[type, tuple[str, int | None, str]]:
        return type(self), (self.path, self.line, self.why)


class ConfigError(LmslamError, ValueError):
    """A configuration value is missing, unknown or out of range; names the key (or the command-line
    option, ``--runs``)."""

    def __init__(self, key: str, why: str) -> None:
        self.key = key
        self.why = why
        what = "option" if key.startswith("-") else "config key"  # a command-line option: --runs
        super().__init__(f"{what} '{key}': {why}")

    def __reduce__(self) -> tuple[type, tuple[str, str]]:
        return type(self), (self.key, self.why)


class MissingDataError(LmslamError, FileNotFoundError):
    """A map or data set the user asked for is not where the toolkit looks; says where it looked."""


class LmslamWarning(UserWarning):
    """Something works but not as well as it could (e.g. a slow cluster setup); the CLI prints it as one
    line."""


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill PID``, ``timeout``, a batch scheduler) raised like Ctrl-C, so that a run unwinds the
    same way: its worker pool shut down, its files closed, nothing left behind (`sigterm_as_interrupt`)."""


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises `Terminated` in the main thread (elsewhere signals cannot be
    handled, and the block changes nothing); the previous handler comes back after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminated(signum: int, frame: Any) -> None:
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def ignore_further_interrupts() -> None:
    """For a process's own command line that was interrupted and ends now: a Ctrl-C pressed again while
    the worker pool's threads are joined at exit printed a traceback ('Exception ignored in threading')."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def interrupted(err: KeyboardInterrupt) -> tuple[str, int]:
    """What to say and the exit code for an interrupt: Ctrl-C 130, SIGTERM 143 (128 + the signal)."""
    return ("terminated", 143) if isinstance(err, Terminated) else ("interrupted", 130)

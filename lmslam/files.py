"""Writing a file so that a run killed at any instant leaves the old file or the new one, never a torn one.

The text goes to a temporary file in the same folder, is flushed to disk and then renamed over the target
(``os.replace`` is atomic on POSIX). Every file the toolkit writes whole (checkpoints, policies, results,
reports, the command line's ``--json``) goes through here; logs and journals grow by appending instead.
A run holds the folder it writes into (`hold_folder`), so that two runs cannot write into one at once.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

from lmslam.errors import ConfigError

try:
    import fcntl
except ImportError:  # Windows: no advisory locks
    fcntl = None  # type: ignore[assignment]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: The process's umask, read once (reading it means setting it, which is not thread-safe).
_UMASK = _umask()


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` via a temporary file and a rename; returns ``path``. The file gets the
    permissions ``open`` would give it (``mkstemp`` makes it private to the user)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


#: The lock file in a folder a run writes into (`hold_folder`).
LOCK_FILE = ".lock"
#: Folders this process holds: resolved path -> [the open lock file, how many holders in this process].
_HELD: dict[Path, list[Any]] = {}


def hold_folder(folder: str | Path, option: str = "--out") -> None:
    """Hold ``folder`` for this process until `release_folder`: a second run writing into it at the same
    time would interleave its journal and logs with this one's. An OS lock (``flock``), so a run that is
    killed holds nothing; this process may hold a folder several times. Another process holding it is a
    ConfigError naming ``option``. Where ``fcntl`` is missing (Windows) folders are not locked."""
    key = Path(folder).resolve()
    if key in _HELD:
        _HELD[key][1] += 1
        return
    key.mkdir(parents=True, exist_ok=True)
    fh = open(key / LOCK_FILE, "a+", encoding="utf-8")  # noqa: SIM115 - held open as the lock itself
    if fcntl is not None:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "another process"
            fh.close()
            raise ConfigError(option, f"{key} is being written by another lmslam run ({holder}); wait for "
                                      "it to end or choose another folder") from None  # fmt: skip
    fh.seek(0)
    fh.truncate()
    fh.write(f"pid {os.getpid()}\n")
    fh.flush()
    _HELD[key] = [fh, 1]


def release_folder(folder: str | Path) -> None:
    """Let go of one `hold_folder` of ``folder`` by this process (the lock goes with the last)."""
    key = Path(folder).resolve()
    held = _HELD.get(key)
    if held is None:
        return
    held[1] -= 1
    if held[1] == 0:
        held[0].close()
        del _HELD[key]

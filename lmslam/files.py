"""Writing a file so that a run killed at any instant leaves the old file or the new one, never a torn one.

The text goes to a temporary file in the same folder, is flushed to disk and then renamed over the target
(``os.replace`` is atomic on POSIX). Every file the toolkit writes whole (checkpoints, policies, results,
reports, the command line's ``--json``) goes through here; logs and journals grow by appending instead.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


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

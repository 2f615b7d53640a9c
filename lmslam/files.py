"""Writing a file so that a run killed at any instant leaves the old file or the new one, never a torn one.

The text goes to a temporary file in the same folder, is flushed to disk and then renamed over the target
(``os.replace`` is atomic on POSIX). Every file the toolkit writes whole (checkpoints, policies, results,
reports, the command line's ``--json``) goes through here; logs and journals grow by appending instead.
A run holds the folder it writes into (`hold_folder`), so that two runs cannot write into one at once.
"""

from __future__ import annotations

import codecs
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from lmslam.errors import ConfigError, DataFormatError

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
    """Write ``text`` to ``path`` as UTF-8 via `atomic_write_bytes`; returns ``path``."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file and a rename; returns ``path``. The file gets the
    permissions ``open`` would give it (``mkstemp`` makes it private to the user). An OSError names
    ``path``, not the temporary file the user never gave."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)  # its errors name the folder it could not make
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.fchmod(fd, 0o666 & ~_UMASK)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as err:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        if isinstance(err, OSError) and err.errno is not None:
            raise OSError(err.errno, err.strerror, str(path)) from None
        raise
    return path


def decode_text(raw: bytes, path: str | Path, what: str = "file", remedy: str = "") -> str:
    """``raw``, the bytes of ``path``, as UTF-8 text; bytes that are not (a damaged file, or another kind of
    file) are a DataFormatError naming the file, the line of the first bad byte and ``remedy``, not a
    UnicodeDecodeError from deep inside a reader."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        line = raw.count(b"\n", 0, err.start) + 1
        raise DataFormatError(path, line, _damaged(what, "not UTF-8 text", remedy)) from None


def torn_tail(raw: bytes) -> int:
    """Where the last complete line of ``raw`` ends: what follows is a line torn by a kill while it was
    appended (a log or a journal grows a line at a time), which may end inside a UTF-8 character."""
    return raw.rfind(b"\n") + 1 if raw and not raw.endswith(b"\n") else len(raw)


def torn_text(tail: bytes) -> str | None:
    """The text of a torn line ``tail`` (`torn_tail`), which may end inside a UTF-8 character; None when its
    bytes are no UTF-8 text, so that no kill tore it: the file is damaged."""
    try:
        return codecs.getincrementaldecoder("utf-8")().decode(tail)
    except UnicodeDecodeError:
        return None


def read_text(path: str | Path, what: str = "file", remedy: str = "") -> str:
    """The text of ``path`` (UTF-8), or a DataFormatError naming it (`decode_text`)."""
    return decode_text(Path(path).read_bytes(), path, what, remedy)


def read_json(path: str | Path, what: str = "file", remedy: str = "") -> Any:
    """The JSON data of ``path``, or a DataFormatError naming it and the line where it stops being JSON (a
    damaged file: the toolkit writes its JSON files whole, so one of its own is never torn)."""
    try:
        return json.loads(read_text(path, what, remedy))
    except json.JSONDecodeError as err:
        why = _damaged(what, f"not valid JSON: {err.msg}", remedy)
        raise DataFormatError(path, err.lineno, why) from None


def _damaged(what: str, why: str, remedy: str) -> str:
    return f"damaged {what}, {why}" + (f"; {remedy}" if remedy else "")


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

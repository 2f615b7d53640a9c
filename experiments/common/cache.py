"""Arrays a driver computes from its config alone and would otherwise compute again on every resume (Victoria
Park's ground-truth replays and the runs its Fig. 5 draws, a minute and more with nothing else to do), kept
in the results folder: ``<results>/replays/<what>-<fingerprint>.npz``, the fingerprint of everything the
arrays depend on. A changed config has another fingerprint and computes anew (the old file stays, as the
journal keeps the runs of a superseded config); ``--force`` clears the folder; an estimate (a read-only
results folder) reads the files but writes none."""

from __future__ import annotations

import io
import shutil
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from lmslam.files import atomic_write_bytes
from lmslam.results import fingerprint

#: The cache's folder in a results folder.
CACHE_DIR = "replays"


class ReplayCache:
    def __init__(self, results: Path, force: bool = False, read_only: bool = False) -> None:
        self.path = Path(results) / CACHE_DIR
        self.read_only = read_only
        self.computed: list[str] = []  # the entries this process computed (for tests and messages)
        if force and not read_only:
            shutil.rmtree(self.path, ignore_errors=True)

    def file(self, what: str, *parts: Any) -> Path:
        """Where the entry ``what`` of ``parts`` (plain data: configs as `lmslam.config.identity` gives them,
        journal keys) lies."""
        return self.path / f"{what}-{fingerprint(what, *parts)}.npz"

    def has(self, what: str, *parts: Any) -> bool:
        return self.file(what, *parts).is_file()

    def load(self, what: str, *parts: Any) -> dict[str, np.ndarray] | None:
        """The arrays kept for ``what`` of ``parts``, or None (not kept, or a file that does not read: it is
        computed again)."""
        path = self.file(what, *parts)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as npz:
                return {k: npz[k] for k in npz.files}
        except (OSError, ValueError, EOFError):  # torn or damaged: as if it were not there
            return None

    def store(self, what: str, arrays: Mapping[str, Any], *parts: Any) -> None:
        """Keep ``arrays`` for ``what`` of ``parts`` (written whole or not at all); nothing in a read-only
        folder."""
        if self.read_only:
            return
        buffer = io.BytesIO()
        named: dict[str, Any] = {k: np.asarray(v) for k, v in arrays.items()}
        np.savez(buffer, **named)
        atomic_write_bytes(self.file(what, *parts), buffer.getvalue())

    def get(self, what: str, parts: tuple[Any, ...], compute: Callable[[], Mapping[str, Any]]
            ) -> dict[str, np.ndarray]:  # fmt: skip
        """The arrays kept for ``what`` of ``parts``, computed (and kept) when there are none."""
        kept = self.load(what, *parts)
        if kept is not None:
            return kept
        arrays = {k: np.asarray(v) for k, v in compute().items()}
        self.computed.append(what)
        self.store(what, arrays, *parts)
        return arrays

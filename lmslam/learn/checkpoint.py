"""Learning checkpoints and the append-only learning log.

A checkpoint is written whole through `lmslam.files.atomic_write_text`, so a run killed at any instant
leaves the old checkpoint or the new one, never a torn one. It is JSON;
floats are written with ``repr`` precision, so a resumed run continues from bit-identical statistics.
The per-episode log grows by appending (so a checkpoint costs the same at episode 10 and 10,000): rows are
appended and synced before the checkpoint that counts them, and resuming cuts the log back to that count.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any

from lmslam.errors import DataFormatError
from lmslam.files import atomic_write_text, decode_text, read_json, torn_tail

FORMAT = "lmslam.checkpoint"
VERSION = 1


def save_checkpoint(path: Path, state: dict[str, Any]) -> Path:
    """Write a learner state (plain JSON data) atomically."""
    body = {"format": FORMAT, "version": VERSION, **state}
    return atomic_write_text(path, json.dumps(body, allow_nan=True, separators=(",", ":")))


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Read a checkpoint written by ``save_checkpoint``; a damaged file raises DataFormatError."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, None, "checkpoint not found (nothing to resume)")
    data = read_json(path, "checkpoint")
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise DataFormatError(path, None, "not an lmslam learning checkpoint")
    if data.get("version") != VERSION:
        raise DataFormatError(path, None, f"checkpoint version {data.get('version')!r} is not {VERSION}")
    for table in ("config", "state"):
        if not isinstance(data.get(table), dict):
            raise DataFormatError(path, None, f"damaged checkpoint: no {table} table")
    return data


def append_rows(path: Path, columns: tuple[str, ...], rows: list[list[Any]]) -> None:
    """Append CSV ``rows`` to the log at ``path`` (writing the header first when it is new), durably: the
    checkpoint that follows may count on them."""
    path = Path(path)
    new = not path.is_file() or path.stat().st_size == 0
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    if new:
        writer.writerow(columns)
    writer.writerows(rows)
    with path.open("a", encoding="utf-8", newline="") as fh:
        fh.write(buf.getvalue())
        fh.flush()
        os.fsync(fh.fileno())


def truncate_rows(path: Path, columns: tuple[str, ...], keep: int) -> list[list[str]]:
    """Cut the log at ``path`` back to its first ``keep`` rows (rows written after the last checkpoint by
    a run that was then killed), atomically; returns those rows as strings."""
    path = Path(path)
    if keep == 0 and not path.is_file():
        return []
    if not path.is_file():
        raise DataFormatError(path, None, f"the learning log is missing ({keep} rows are checkpointed)")
    raw = path.read_bytes()
    reader = csv.reader(io.StringIO(decode_text(raw[: torn_tail(raw)], path, "learning log")))
    header = next(reader, None)
    rows = [row for _, row in zip(range(keep), reader, strict=False)]
    if header != list(columns):
        raise DataFormatError(path, 1, "not a learning log (unexpected header)")
    if len(rows) < keep or any(len(r) != len(columns) for r in rows):
        raise DataFormatError(path, None, f"the learning log has fewer than the {keep} checkpointed rows")
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())
    return rows

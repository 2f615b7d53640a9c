"""The results folder of an experiment: what was run, with what, and every run's numbers, crash-safe.

``results/<experiment>/`` holds

* ``config.toml``: the resolved configuration (defaults, file, quick overrides and command line merged);
* ``seeds.json``: every root seed and the episode seeds derived from them;
* ``versions.json``: per session that worked on the folder, python, lmslam, gtsam, numpy, scipy and the git
  commit (``-dirty`` with local changes), with the journal's row count at its start: which code computed
  which runs;
* ``runs.csv``: the runs journal, one row per finished run, appended, flushed and fsynced row by row. Rows
  are keyed (approach, environment, seed, ... and a fingerprint of everything else that decides the
  numbers), so an interrupted experiment resumes where it stopped, a run already in the journal is never
  recomputed, and a changed config recomputes exactly the runs it changes. A kill loses at most the runs
  in progress; a line torn by the kill is cut off when the journal is opened again.
* ``summary.csv`` (mean, 95 % CI, t-tests and the paired differences per group, approach and metric),
  ``table.md``, ``meta.json`` (what the report needs to know), and the figures as PNG and PDF;
* ``environments.json``: a digest of each environment the runs were made in, so that a run resumed in a
  changed environment stops instead of reusing them (`check_recorded_environments`);
* ``timing.json``: the wall time spent on the experiment, summed over every session that worked on it,
  killed ones included (`WallClock`).
"""

from __future__ import annotations

import csv
import functools
import hashlib
import io
import json
import math
import os
import platform
import shutil
import subprocess
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from lmslam import stats
from lmslam.errors import ConfigError, DataFormatError
from lmslam.files import (
    atomic_write_text,
    decode_text,
    hold_folder,
    read_json,
    release_folder,
    torn_tail,
    torn_text,
)
from lmslam.plugins import code_digests

RUNS_FILE = "runs.csv"
SUMMARY_FILE = "summary.csv"
TABLE_FILE = "table.md"
META_FILE = "meta.json"
CONFIG_FILE = "config.toml"
SEEDS_FILE = "seeds.json"
VERSIONS_FILE = "versions.json"
TIMING_FILE = "timing.json"
ENVIRONMENTS_FILE = "environments.json"
#: Sub-folders a ``--force`` run clears besides the journal (learned policies and their checkpoints).
DERIVED_DIRS = ("learn",)

#: What to do about a journal that cannot be read.
_ANEW = "rerun with --force to start it anew"

#: Column types a journal can hold.
ColumnType = type[str] | type[int] | type[float] | type[bool]


@functools.cache
def git_commit(cwd: str | Path | None = None) -> str:
    """The commit of the source tree (``-dirty`` when it has local changes), or ``"unknown"``. Read once per
    process: its code was imported at its start, and a commit made while it runs is not the code it runs."""
    where = Path(cwd) if cwd is not None else Path(__file__).resolve().parent

    def git(*argv: str) -> str:
        done = subprocess.run(["git", *argv], cwd=where, capture_output=True, text=True, timeout=10)
        done.check_returncode()
        return done.stdout.strip()

    try:
        head = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{head}-dirty" if dirty else head


def package_versions() -> dict[str, str]:
    """Versions of what decides the numbers: python, lmslam, gtsam, numpy, scipy and the git commit."""
    from importlib import metadata

    out = {"python": platform.python_version()}
    for pkg in ("lmslam", "gtsam", "numpy", "scipy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    out["git_commit"] = git_commit()
    return out


def _plain(value: Any) -> Any:
    """JSON-able form of configs and small values (dataclasses, tuples, numpy scalars, paths)."""
    import dataclasses

    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "item") and callable(value.item):  # numpy scalar
        return value.item()
    return value


def strict_json(value: Any) -> Any:
    """``_plain`` for strict JSON files: NaN and infinities (JSON has none) become null."""
    value = _plain(value)
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, list):
        return [strict_json(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def strict_dumps(value: Any, indent: int | None = 1) -> str:
    """``value`` as strict JSON text, which jq or a browser reads (``strict_json``: no NaN, no Infinity)."""
    return json.dumps(strict_json(value), indent=indent, allow_nan=False)


#: Revision of the numbers the toolkit computes. Bump it with any change that gives other numbers for the
#: same seed and config (a model fix): every fingerprint changes with it, so journals, learned policies and
#: cached runs are computed anew instead of reused. Revision 1 stays out of the hash, so that the
#: fingerprints written before it existed still hold.
NUMBERS_REVISION = 3


def fingerprint(*parts: Any) -> str:
    """A short stable hash of plain data (configs, policy files), `NUMBERS_REVISION` and the source of the
    user code they name (`lmslam.plugins.code_digests`): equal inputs, equal fingerprints."""
    tagged = [*parts, {"numbers_revision": NUMBERS_REVISION}] if NUMBERS_REVISION != 1 else list(parts)
    plain = [_plain(p) for p in tagged]
    if code := code_digests(plain):  # user code named in them: its file's edits count (none: as before)
        plain.append({"plugin_code": code})
    text = json.dumps(plain, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _parse(kind: ColumnType, text: str, path: Path, line: int, name: str) -> Any:
    try:
        if kind is bool:
            if text not in ("0", "1"):
                raise ValueError(text)
            return text == "1"
        if kind is int:
            return int(text)
        if kind is float:
            return float(text) if text != "" else math.nan
    except ValueError:
        raise DataFormatError(path, line, f"column {name!r}: {text!r} is not a {kind.__name__}") from None
    return text


def _format(kind: ColumnType, value: Any) -> str:
    if kind is bool:
        return "1" if value else "0"
    if kind is float:
        return repr(float(value))
    if kind is int:
        return str(int(value))
    return " ".join(str(value).splitlines())  # one physical line per run, so a torn last line is detectable


class RunsJournal:
    """An append-only CSV of finished runs, one row each, keyed by the ``key`` columns.

    ``columns`` maps each column to its type (str, int, float or bool), in file order. Opening an existing
    journal reads it back (cutting off a last line torn by a kill); with ``force`` it starts empty. A
    ``read_only`` one (for an estimate) changes nothing on disk: a forced one is only read as empty.
    """

    def __init__(
        self,
        path: str | Path,
        columns: Mapping[str, ColumnType],
        key: Sequence[str],
        force: bool = False,
        read_only: bool = False,
    ) -> None:
        self.path = Path(path)
        self.columns = dict(columns)
        self.key = tuple(key)
        missing = [k for k in self.key if k not in self.columns]
        if missing:
            raise ValueError(f"key columns {missing} are not journal columns")
        self._rows: dict[tuple[Any, ...], dict[str, Any]] = {}
        self._used: dict[tuple[Any, ...], None] = {}  # keys `get` found, in order: what outputs rest on
        self.read_only = read_only
        if force and read_only:
            return
        if force:
            self.path.unlink(missing_ok=True)
        self._load()

    def _load(self) -> None:
        if not self.path.is_file():
            return
        raw = self.path.read_bytes()
        cut = torn_tail(raw)
        text = decode_text(raw[:cut], self.path, "journal", _ANEW)
        if cut < len(raw) and not self.read_only:  # the run being written when the process was killed
            self._check_torn(raw[cut:], text.count("\n") + 1)
            with self.path.open("r+b") as fh:
                fh.truncate(cut)
                fh.flush()
                os.fsync(fh.fileno())
        if not text:
            return
        reader = csv.reader(io.StringIO(text))
        header = next(reader)
        if header != list(self.columns):
            why = f"the journal's columns differ from this version's ({', '.join(header)}); {_ANEW}"
            raise DataFormatError(self.path, 1, why)
        for line, fields in enumerate(reader, start=2):
            row = self._decode(fields, line)
            self._rows.setdefault(self.key_of(row), row)

    def _check_torn(self, tail: bytes, line: int) -> None:
        """Refuse to cut off a torn last line (line ``line``) that no kill left: bytes that are not the start
        of UTF-8 text (nor, in a journal with no complete line yet, of its header) are a damaged file, and
        cutting them off would drop the journal without a word."""
        text = torn_text(tail)
        if text is None or (line == 1 and not ",".join(self.columns).startswith(text)):
            raise DataFormatError(self.path, line, f"damaged journal, its last line is no run's; {_ANEW}")

    def _decode(self, fields: Sequence[str], line: int) -> dict[str, Any]:
        if len(fields) != len(self.columns):
            raise DataFormatError(self.path, line, f"expected {len(self.columns)} fields, got {len(fields)}")
        return {
            name: _parse(kind, text, self.path, line, name)
            for (name, kind), text in zip(self.columns.items(), fields, strict=True)
        }

    def key_of(self, row: Mapping[str, Any]) -> tuple[Any, ...]:
        """The key of a row (or of a planned run's key fields), with the columns' types applied."""
        kinds = self.columns
        return tuple(_parse(kinds[k], _format(kinds[k], row[k]), self.path, 0, k) for k in self.key)

    def __contains__(self, row: Mapping[str, Any]) -> bool:
        return self.key_of(row) in self._rows

    def __len__(self) -> int:
        return len(self._rows)

    def get(self, row: Mapping[str, Any]) -> dict[str, Any] | None:
        """The recorded row with the key of ``row``, or None. A row found is counted as used (`used_rows`)."""
        key = self.key_of(row)
        found = self._rows.get(key)
        if found is not None:
            self._used[key] = None
        return found

    def used_rows(self) -> list[dict[str, Any]]:
        """The rows `get` has returned since the journal was opened: the runs this session's outputs rest
        on. The journal keeps every run ever recorded, those of superseded configurations too."""
        return [self._rows[k] for k in self._used]

    def rows(self) -> list[dict[str, Any]]:
        """All recorded rows, in the order they were first written."""
        return list(self._rows.values())

    def append(self, row: Mapping[str, Any]) -> None:
        """Record one finished run durably (written, flushed and fsynced before this returns)."""
        unknown = set(row) - set(self.columns)
        if unknown:
            raise ValueError(f"unknown journal columns {sorted(unknown)}")
        blank = {float: math.nan, int: 0, bool: False}
        fields = [_format(kind, row.get(name, blank.get(kind, ""))) for name, kind in self.columns.items()]
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        if not self.path.is_file() or self.path.stat().st_size == 0:
            writer.writerow(self.columns)
        writer.writerow(fields)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a", encoding="utf-8", newline="") as fh:
            fh.write(buf.getvalue())
            fh.flush()
            os.fsync(fh.fileno())
        parsed = self._decode(fields, len(self._rows) + 2)  # exactly what reading the journal back gives
        self._rows.setdefault(self.key_of(parsed), parsed)


#: Columns of ``summary.csv`` after the group columns.
SUMMARY_COLUMNS = (
    "approach",
    "metric",
    "n",
    "failed",
    "mean",
    "ci_low",
    "ci_high",
    "half",
    "std",
    "ratio_to_reference",
    "p_welch",
    "p_paired",
    "n_paired",
    "diff_paired",
    "sd_paired",
)


def summarize_runs(
    rows: Iterable[Mapping[str, Any]],
    group_by: Sequence[str],
    metrics: Sequence[str],
    versus: str = "ours",
    ratio_to: str = "never",
    confidence: float = 0.95,
) -> list[dict[str, Any]]:
    """One summary row per (group, approach, metric): mean and CI over the runs that did not fail, the
    ratio of the mean to ``ratio_to``'s in the same group (column ``ratio_to_reference``), and two-sided
    t-tests of ``versus`` (the approach every other one is tested against) against the approach (Welch, and
    paired by seed, with the pairs' count, mean and standard deviation of ``versus`` - it: what
    ``lmslam.stats.paired_detectable`` and ``paired_runs_needed`` take). Groups and approaches keep their
    first-seen order."""
    groups: dict[tuple[Any, ...], dict[str, list[Mapping[str, Any]]]] = {}
    for row in rows:
        by_approach = groups.setdefault(tuple(row[g] for g in group_by), {})
        by_approach.setdefault(str(row["approach"]), []).append(row)
    out: list[dict[str, Any]] = []
    for gkey, by_approach in groups.items():
        for approach, runs in by_approach.items():
            ok = [r for r in runs if not r["failed"]]
            for metric in metrics:
                values = [float(r[metric]) for r in ok]
                ci = stats.mean_ci(values, confidence)
                denominator = [float(r[metric]) for r in by_approach.get(ratio_to, []) if not r["failed"]]
                denominator_mean = stats.mean_ci(denominator).mean if denominator else math.nan
                p_welch = p_paired = math.nan
                diff = stats.mean_ci([])
                if approach != versus and versus in by_approach:
                    versus_ok = [r for r in by_approach[versus] if not r["failed"]]
                    p_welch = stats.welch_ttest([float(r[metric]) for r in versus_ok], values).p_value
                    x, y = _pairs(by_approach[versus], runs, metric)
                    p_paired = stats.paired_ttest(x, y).p_value
                    diff = stats.mean_ci([a - b for a, b in zip(x, y, strict=True)])
                out.append(
                    {
                        **dict(zip(group_by, gkey, strict=True)),
                        "approach": approach,
                        "metric": metric,
                        "n": ci.n,
                        "failed": len(runs) - len(ok),
                        "mean": ci.mean,
                        "ci_low": ci.low,
                        "ci_high": ci.high,
                        "half": ci.half,
                        "std": ci.std,
                        "ratio_to_reference": stats.ratio(ci.mean, denominator_mean),
                        "p_welch": p_welch,
                        "p_paired": p_paired,
                        "n_paired": diff.n,
                        "diff_paired": diff.mean,
                        "sd_paired": diff.std,
                    }
                )
    return out


def _pairs(
    a: Sequence[Mapping[str, Any]], b: Sequence[Mapping[str, Any]], metric: str
) -> tuple[list[float], list[float]]:
    """``metric`` of both lists over the seeds both ran, in seed order (failed runs as NaN)."""

    def by_seed(runs: Sequence[Mapping[str, Any]]) -> dict[int, float]:
        return {int(r["seed"]): (math.nan if r["failed"] else float(r[metric])) for r in runs}

    x, y = by_seed(a), by_seed(b)
    common = sorted(set(x) & set(y))
    return [x[s] for s in common], [y[s] for s in common]


def read_summary(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a ``summary.csv``; numeric columns as floats (ints for counts)."""
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    numeric = set(SUMMARY_COLUMNS) - {"approach", "metric"}
    out = []
    for row in rows:
        parsed: dict[str, Any] = {}
        for key, text in row.items():
            if key in ("n", "failed", "n_paired"):
                parsed[key] = int(text)
            elif key in numeric:
                parsed[key] = float(text) if text != "" else math.nan
            else:
                parsed[key] = text
        out.append(parsed)
    return out


class WallClock:
    """Wall time of a job summed over the sessions that worked on it, kept in a JSON file (``{"wall_s": s}``).

    A context manager: inside it a daemon thread rewrites the file every ``every_s`` seconds (atomically),
    so a session that is killed still counts, up to its last write. ``reset`` starts from zero instead of
    adding to the file's total (a ``--force`` rerun)."""

    def __init__(self, path: str | Path, reset: bool = False, every_s: float = 10.0) -> None:
        self.path = Path(path)
        self.earlier = 0.0 if reset else self.read(self.path)
        self.every_s = every_s
        self._start: float | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @staticmethod
    def read(path: str | Path) -> float:
        """The total recorded in ``path`` (0 when there is none)."""
        path = Path(path)
        if not path.is_file():
            return 0.0
        try:
            return float(json.loads(path.read_text(encoding="utf-8"))["wall_s"])
        except (ValueError, KeyError, TypeError):
            raise DataFormatError(path, 1, 'expected {"wall_s": seconds}; delete it to count anew') from None

    @property
    def seconds(self) -> float:
        """The total so far: earlier sessions plus this one."""
        running = time.perf_counter() - self._start if self._start is not None else 0.0
        return self.earlier + running

    def write(self) -> None:
        atomic_write_text(self.path, json.dumps({"wall_s": round(self.seconds, 3)}) + "\n")

    def __enter__(self) -> WallClock:
        self._start = time.perf_counter()
        self._stop.clear()
        self._thread = threading.Thread(target=self._tick, name=f"wallclock {self.path}", daemon=True)
        self._thread.start()
        return self

    def _tick(self) -> None:
        while not self._stop.wait(self.every_s):
            self.write()

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        self.earlier, self._start = self.seconds, None
        self.write()


def environment_digests(worlds: Iterable[tuple[str, int, int]]) -> dict[str, str]:
    """The digest (`lmslam.world.Environment.digest`) of each of ``worlds`` (name, world seed, feature
    count; 0 = the default), keyed as `check_recorded_environments` records them."""
    from lmslam.world import load_environment

    return {
        f"{name} (world seed {seed}, {n or 'default'} features)": load_environment(
            name, seed=seed, n_features=n or None
        ).digest()
        for name, seed, n in dict.fromkeys(worlds)
    }


def check_recorded_environments(
    path: Path, digests: Mapping[str, str], remedy: str = "rerun with --force or choose another --out"
) -> None:
    """Record in ``path`` (environments.json) the digest of each environment a folder's runs are made in
    (`environment_digests`), or raise ConfigError for one that differs from its record (saying ``remedy``):
    the journal's keys name environments, not their contents, so a changed registry table, map file or
    data folder would otherwise have old runs reused as if made in the new environment."""
    recorded = read_json(path, "record of the environments", remedy) if path.is_file() else {}
    if not isinstance(recorded, dict):
        raise DataFormatError(path, 1, f"damaged record of the environments, not a JSON object; {remedy}")
    changed = sorted(name for name, d in digests.items() if recorded.get(name, d) != d)
    if changed:
        raise ConfigError(
            "environment",
            f"{', '.join(changed)} changed since the runs in {path.parent} were made (its map, features or "
            f"place classes: data/environments.toml, the map file or LMSLAM_DATA); {remedy}",
        )
    if any(name not in recorded for name in digests):
        atomic_write_text(path, json.dumps({**recorded, **digests}, indent=1, sort_keys=True) + "\n")


def read_sessions(path: Path) -> list[dict[str, Any]]:
    """The sessions ``versions.json`` records (an older file, one set of versions without sessions, is one
    session whose start is unknown); none without the file."""
    if not path.is_file():
        return []
    data = read_json(path, "record of the sessions", _ANEW)
    return list(data["sessions"]) if "sessions" in data else [{**data, "runs_at_start": None}]


def journal_length(path: Path) -> int:
    """Rows in the runs journal at ``path`` (0 without one)."""
    if not path.is_file():
        return 0
    # bytes: a damaged journal is for the journal to tell, when it is opened
    return max(len(path.read_bytes().splitlines()) - 1, 0)


def code_sessions(folder: Path) -> list[tuple[dict[str, Any], int | None]]:
    """Each session that worked on a results folder, with the number of journal rows it added (None where
    the file does not say): which code computed which runs."""
    sessions = read_sessions(folder / VERSIONS_FILE)
    if not sessions:
        return []
    starts = [s.get("runs_at_start") for s in sessions]
    ends = starts[1:] + [journal_length(folder / RUNS_FILE)]
    added = [None if a is None or b is None else b - a for a, b in zip(starts, ends, strict=True)]
    # A journal shorter than at a session's start was cleared since (``--force``, killed before its
    # manifest was rewritten): the runs of that session and the ones before it are gone.
    cleared = max((k + 1 for k, n in enumerate(added) if n is not None and n < 0), default=0)
    return list(zip(sessions, added, strict=True))[cleared:]


class ResultsFolder:
    """``results/<experiment>/`` and the files every experiment writes there (see the module docstring).

    ``force`` clears the journal and the derived folders (learned policies) so that everything is
    recomputed; figures, tables and the manifest are rewritten by every run anyway. The folder is held
    (`lmslam.files.hold_folder`) until `close`: another process cannot write into it meanwhile. A
    ``read_only`` folder (an estimate's) is neither held, nor made, nor cleared: ``force`` then only says
    that everything would be recomputed."""

    def __init__(self, path: str | Path, force: bool = False, read_only: bool = False) -> None:
        self.path = Path(path)
        self.force = force
        self.read_only = read_only
        self._held = False
        if read_only:
            return
        hold_folder(self.path)
        self._held = True
        if force:
            for name in DERIVED_DIRS:
                shutil.rmtree(self.path / name, ignore_errors=True)
            (self.path / ENVIRONMENTS_FILE).unlink(missing_ok=True)

    def close(self) -> None:
        """Let go of the folder: another process may write into it now."""
        if self._held:
            self._held = False
            release_folder(self.path)

    def __del__(self) -> None:
        if getattr(self, "_held", False):
            self.close()

    def write_manifest(self, config: Mapping[str, Any], seeds: Mapping[str, Any]) -> None:
        """The resolved config (TOML), the seeds, and this session's package versions appended to those of
        the sessions before it, each with the journal's row count at its start (`code_sessions`)."""
        from lmslam.config import toml_dumps

        atomic_write_text(self.path / CONFIG_FILE, toml_dumps(_plain(config)))
        atomic_write_text(self.path / SEEDS_FILE, strict_dumps(seeds) + "\n")
        sessions = [] if self.force else read_sessions(self.path / VERSIONS_FILE)
        sessions.append({**package_versions(), "runs_at_start": journal_length(self.path / RUNS_FILE)})
        atomic_write_text(self.path / VERSIONS_FILE, json.dumps({"sessions": sessions}, indent=2) + "\n")

    def journal(self, columns: Mapping[str, ColumnType], key: Sequence[str]) -> RunsJournal:
        return RunsJournal(self.path / RUNS_FILE, columns, key, force=self.force, read_only=self.read_only)

    def write_summary(self, rows: Sequence[Mapping[str, Any]]) -> Path:
        """``summary.csv`` from ``summarize_runs`` rows (floats at full precision)."""
        buf = io.StringIO()
        if rows:
            writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
            writer.writeheader()
            for row in rows:
                writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
        return atomic_write_text(self.path / SUMMARY_FILE, buf.getvalue())

    def write_table(self, markdown: str) -> Path:
        return atomic_write_text(self.path / TABLE_FILE, markdown.rstrip("\n") + "\n")

    def write_meta(self, meta: Mapping[str, Any]) -> Path:
        return atomic_write_text(
            self.path / META_FILE, strict_dumps(meta) + "\n"
        )

    def read_meta(self) -> dict[str, Any]:
        path = self.path / META_FILE
        return read_json(path, "meta file", _ANEW) if path.is_file() else {}

    def clock(self) -> WallClock:
        """The wall clock of this experiment (``timing.json``), from zero when ``force``."""
        return WallClock(self.path / TIMING_FILE, reset=self.force)

    def figure(self, name: str) -> Path:
        """Path of figure ``name`` (PNG; ``lmslam.plots.style.save(..., pdf=True)`` writes the PDF beside)."""
        return self.path / f"{name}.png"


def plural(n: object, noun: str, nouns: str = "") -> str:
    """``n`` and ``noun``, in the plural (``nouns``, by default ``noun`` + "s") unless ``n`` is 1: "1 critic
    generation", "3 critic generations", "2 worker processes"."""
    return f"{n} {noun if n == 1 else nouns or noun + 's'}"


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[Any]], align: str | None = None) -> str:
    """A GitHub-flavoured markdown table; ``align`` is one of ``l``/``r``/``c`` per column (default: the
    first left, the rest right)."""
    header = list(header)
    align = align or "l" + "r" * (len(header) - 1)
    rule = {"l": ":--", "r": "--:", "c": ":-:"}
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(rule[a] for a in align) + " |"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"

"""One evaluation run and its journal row: a `Task` is a picklable call returning an ``EpisodeResult``
with the key that names it; `evaluate` runs the tasks the journal lacks on an executor, journalling each as
it finishes, so a killed experiment loses only the runs in flight. A run's numbers depend only on its key
(environment, seed, policy and episode config, fingerprinted), never on the number of workers."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from contextlib import closing
from typing import Any, Protocol

from experiments.common.environments import check_environments
from lmslam.learn.executors import as_finished
from lmslam.policy.state import PLACE_LABELS, place_counts
from lmslam.results import ENVIRONMENTS_FILE, RunsJournal
from lmslam.sim.interfaces import EpisodeResult, Policy

#: Per-run metrics of the journal that the summaries average.
METRICS = ("E", "trans_err", "rot_err", "ate")

#: Averaged beside them in summary.csv, to say why E is what it is: the part of E from features seen again
#: and taken for new ones, how often a deployed marker came back into view (lmslam.metrics), and how many
#: markers went down (a heuristic such as Doorway may leave some on board).
DIAGNOSTICS = ("E_unrecognised", "marker_returns", "markers_dropped")

#: Per-run counts a driver may journal beside the common columns (those its ``Experiment.columns`` names),
#: with what they count: the loop closures besides the markers' that reached the SLAM (place recognition's,
#: a data set's), and of them those simulated perceptual aliasing made.
OPTIONAL_COLUMNS: dict[str, tuple[type, str]] = {
    "loop_closures": (int, "loop closures"),
    "false_loop_closures": (int, "false loop closures"),
}

#: Place classes of the per-run drop counts: the learned policy's place bins (none, room, doorway, ...).
PLACE_KEYS = PLACE_LABELS


class Task(Protocol):
    """One evaluation run: its journal key and a picklable call that runs it."""

    @property
    def key(self) -> dict[str, Any]: ...

    def __call__(self) -> EpisodeResult: ...


@dataclasses.dataclass(frozen=True)
class EpisodeTask:
    """A simulated episode (``lmslam.sim.episode.run_episode``); the environment loads once per worker
    through the world's cache, so the task carries its name only."""

    key: dict[str, Any]
    environment: str
    world_seed: int
    n_features: int  # 0 = the environment's default
    policy: Policy
    episode: Any  # EpisodeConfig
    seed: int

    def __call__(self) -> EpisodeResult:
        from lmslam.sim.episode import run_episode
        from lmslam.world import load_environment

        world = load_environment(self.environment, seed=self.world_seed, n_features=self.n_features or None)
        return run_episode(world, self.policy, self.episode, self.seed)


def journal_columns(groups: Mapping[str, type], optional: Sequence[str] = ()) -> dict[str, Any]:
    """Columns of an experiment's ``runs.csv``: its group columns, the common key, the metrics, counts, the
    drops and decision points per place class, and the ``optional`` ones it keeps (`OPTIONAL_COLUMNS`)."""
    cols: dict[str, Any] = {
        **groups,
        "approach": str,
        "environment": str,
        "association": str,
        "seed": int,
        "fingerprint": str,
    }
    cols.update({m: float for m in METRICS})
    cols.update(
        {
            "E_unrecognised": float,
            "markers_dropped": int,
            "marker_returns": int,
            "steps": int,
            "distance_m": float,
            "observations": int,
            "failed": bool,
            "reason": str,
            "wall_s": float,
        }
    )
    cols.update({f"drops_{p}": int for p in PLACE_KEYS})
    cols.update({f"decisions_{p}": int for p in PLACE_KEYS})
    cols.update({c: OPTIONAL_COLUMNS[c][0] for c in optional})
    return cols


def journal_key(groups: Mapping[str, type]) -> tuple[str, ...]:
    return (*groups, "approach", "environment", "association", "seed", "fingerprint")


def result_row(key: Mapping[str, Any], r: EpisodeResult) -> dict[str, Any]:
    """The journal row of one finished run, with every optional column (a journal keeps those it has)."""
    row: dict[str, Any] = {**key}
    row.update({m: float(getattr(r, m)) for m in METRICS})
    row.update(
        {
            "E_unrecognised": float(r.E_unrecognised),
            "markers_dropped": int(r.markers_dropped),
            "marker_returns": int(r.marker_returns),
            "steps": int(r.steps),
            "distance_m": float(r.distance_m),
            "observations": int(r.observations),
            "failed": bool(r.failed),
            "reason": r.reason,
            "wall_s": float(r.wall_s),
        }
    )
    row.update(place_counts(r.decisions))
    row.update({c: kind(getattr(r, c)) for c, (kind, _) in OPTIONAL_COLUMNS.items()})
    return row


def place_shares(rows: Sequence[Mapping[str, Any]]) -> tuple[dict[str, float], dict[str, float], int]:
    """(share of drops per place class, share of decision points per place class, drops) over ``rows``."""
    drops = {p: sum(r[f"drops_{p}"] for r in rows if not r["failed"]) for p in PLACE_KEYS}
    decisions = {p: sum(r[f"decisions_{p}"] for r in rows if not r["failed"]) for p in PLACE_KEYS}
    nd, nc = sum(drops.values()), sum(decisions.values())
    return (
        {p: drops[p] / nd if nd else float("nan") for p in PLACE_KEYS},
        {p: decisions[p] / nc if nc else float("nan") for p in PLACE_KEYS},
        nd,
    )


def execute(task: Task, keep: bool = False) -> tuple[dict[str, Any], EpisodeResult | None]:
    """Worker entry point: run one task; its journal row, and the whole result when ``keep``."""
    result = task()
    return result_row(task.key, result), (result if keep else None)


def evaluate(
    tasks: Sequence[Task],
    journal: RunsJournal,
    executor: Executor,
    desc: str,
    quiet: bool = False,
    keep: Callable[[Mapping[str, Any]], bool] | None = None,
    kept: dict[tuple[Any, ...], EpisodeResult] | None = None,
) -> list[dict[str, Any]]:
    """Run the tasks the journal does not hold yet (journalling each as it finishes) and return the rows of
    all ``tasks``, in their order. Results whose key ``keep`` accepts go whole into ``kept`` (by journal
    key), for figures that need the paths."""
    from lmslam.progress import progress

    check_environments(
        journal.path.parent / ENVIRONMENTS_FILE,
        [(t.environment, t.world_seed, t.n_features) for t in tasks if isinstance(t, EpisodeTask)],
    )
    pending = [t for t in tasks if t.key not in journal]
    done = len(tasks) - len(pending)
    calls = [(execute, (t, keep is not None and keep(t.key))) for t in pending]
    bar = progress(total=len(tasks), initial=done, desc=desc, unit="run", quiet=quiet)
    with bar, closing(as_finished(executor, calls)) as finished:  # closing: a kill cancels what is queued
        for _, future in finished:
            row, result = future.result()
            journal.append({k: v for k, v in row.items() if k in journal.columns})
            if result is not None and kept is not None:
                kept[journal.key_of(row)] = result
            bar.update(1)
            if not math.isnan(row["E"]):
                bar.set_postfix(E=f"{row['E']:g}", refresh=False)
    rows = [journal.get(t.key) for t in tasks]
    return [r for r in rows if r is not None]

"""The skeleton of a driver: `Experiment` (config, results folder, journal, estimate), `main` for one
driver and `run_experiments` for several on one process pool, with the time estimate printed first and the
wall time of each at the end."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from experiments.common.cli import left_to_defaults, load_config, located_error, parse_args
from experiments.common.learning import finished_run
from experiments.common.runs import DIAGNOSTICS, METRICS, OPTIONAL_COLUMNS, Task, journal_columns, journal_key
from experiments.common.settings import Timing, episode_seeds
from lmslam.config import to_dict
from lmslam.errors import (
    LmslamError,
    ignore_further_interrupts,
    interrupted,
    print_error,
    sigterm_as_interrupt,
)
from lmslam.results import ResultsFolder, RunsJournal, plural, summarize_runs


@dataclasses.dataclass
class Plan:
    """What an experiment will do, for the estimate printed at its start."""

    learn_episodes: int = 0  # budget of the learning runs still to do (they usually stop earlier)
    runs: int = 0  # evaluation runs planned
    done: int = 0  # ... of which the journal already holds
    seconds: float = 0.0  # estimated wall time with the budgets used up
    notes: list[str] = dataclasses.field(default_factory=list)

    def __iadd__(self, other: Plan) -> Plan:
        self.learn_episodes += other.learn_episodes
        self.runs += other.runs
        self.done += other.done
        self.seconds += other.seconds
        self.notes += other.notes
        return self

    def text(self) -> str:
        runs = f"{self.runs - self.done} of {self.runs} evaluation runs to do"
        if not self.learn_episodes:
            return f"{format_duration(self.seconds)} ({runs})"
        return (
            f"{format_duration(self.seconds)} with the learning budgets used up ({self.learn_episodes} "
            f"episodes; learning usually stops earlier), {runs}"
        )


def pool_slowdown(workers: int, cores: int, all_busy: float) -> float:
    """How much longer one episode takes on a pool of ``workers`` processes on ``cores`` cores than alone on
    an idle machine: ``all_busy`` (`Timing.parallel_slowdown`) once every core runs a worker, in proportion
    to the busy cores below that; workers beyond the cores take turns on them, so each episode takes that
    much longer again (and the pool runs no more at once than ``cores``)."""
    busy = min(workers, cores)
    shared = 1.0 + (all_busy - 1.0) * (busy - 1) / (cores - 1) if cores > 1 else 1.0
    return shared * max(workers / cores, 1.0)


def simulated_episodes(budget_left: int, done: int, twins_done: int, twins_per_episode: float) -> int | None:
    """Episodes a paired critic's budget still simulates, its twins included: at the rate its run so far
    shows (``twins_done`` over ``done`` episodes), else at ``twins_per_episode``; None when neither is
    known."""
    if done:
        return round(budget_left * (1 + twins_done / done))
    if twins_per_episode:
        return round(budget_left * (1 + twins_per_episode))
    return None


def format_duration(seconds: float) -> str:
    seconds = max(float(seconds), 0.0)
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.2f} h"


class Experiment:
    """Base of the drivers: config, results folder, journal, estimate, main loop.

    Subclasses set ``name``, ``title``, ``config_cls``, ``groups`` (the journal's group columns) and maybe
    ``columns``, and implement ``plan`` and ``run``."""

    name: ClassVar[str]
    title: ClassVar[str]
    config_cls: ClassVar[type]
    groups: ClassVar[dict[str, type]] = {}
    columns: ClassVar[tuple[str, ...]] = ()  # optional journal columns it keeps (runs.OPTIONAL_COLUMNS)

    def __init_subclass__(cls, abstract: bool = False, **kwargs: Any) -> None:
        """A driver without its name, title or config class fails where it is defined, saying so, not
        later with an AttributeError from deep in the command line (``abstract``: a skeleton of drivers)."""
        super().__init_subclass__(**kwargs)
        if abstract:
            return
        unknown = sorted(set(cls.columns) - set(OPTIONAL_COLUMNS))
        if unknown:
            known = ", ".join(OPTIONAL_COLUMNS)
            raise TypeError(f"{cls.__name__}.columns names {unknown}, not optional journal columns "
                            f"(experiments.common.runs.OPTIONAL_COLUMNS: {known})")  # fmt: skip
        missing = [k for k in ("name", "title", "config_cls") if not hasattr(cls, k)]
        if missing:
            raise TypeError(f"{cls.__name__} must set {', '.join(missing)} (the class attributes "
                            "experiments.common.experiment.Experiment names)")  # fmt: skip

    def __init__(self, args: argparse.Namespace) -> None:
        from lmslam.learn.executors import default_workers

        self.args = args
        self.config = load_config(self.config_cls, args)
        #: Printed under the estimate: what a config file of one's own leaves out of the shipped one.
        self.notes = [note] if (note := left_to_defaults(self.config_cls, args)) else []
        self.workers = args.workers or default_workers()
        self.cores = default_workers()
        self.folder = ResultsFolder(args.out, force=args.force, read_only=args.estimate)
        columns = journal_columns(self.groups, self.columns)
        self.journal = self.folder.journal(columns, journal_key(self.groups))
        self.mode = "quick" if args.quick else "full"

    # -- estimates ----------------------------------------------------------------------------------------
    def episode_seconds(self, timing: Timing, environment: str | None = None, share: float = 1.0) -> float:
        """Wall time of one episode on this experiment's pool: the mean of its finished runs (in
        ``environment``), measured in their workers, else ``share`` of ``timing.episode_s`` (one worker's)
        times the pool's slowdown (`pool_slowdown`). The mean, not the median: the estimate is a sum, and
        episode times are skewed to the right (the means of the journals here are 0-16 % above their
        medians)."""
        rows = self.journal.rows()
        walls = [r["wall_s"] for r in rows if environment is None or r["environment"] == environment]
        if len(walls) >= 3:
            return float(np.mean(walls))
        return timing.episode_s * share * pool_slowdown(self.workers, self.cores, timing.parallel_slowdown)

    def estimate_tasks(
        self,
        tasks: Sequence[Task],
        episode_s: float,
        variant_factor: float = 1.0,
        first_association: str = "nn",
    ) -> Plan:
        """Plan of evaluation ``tasks`` at ``episode_s`` each (``variant_factor`` times more for the other
        association methods), spread over the workers."""
        done = sum(t.key in self.journal for t in tasks)
        cost = sum(
            episode_s * (1.0 if t.key["association"] == first_association else variant_factor)
            for t in tasks
            if t.key not in self.journal
        )
        return Plan(runs=len(tasks), done=done, seconds=cost / self.workers)

    def estimate_learning(self, folder: Path, config: Any, episode_s: float, twins_per_episode: float = 0.0
                          ) -> Plan:  # fmt: skip
        """Plan of the learning run of ``config`` in ``folder``: the episodes its budget has left, with
        the paired critic's twins at the rate its checkpoint shows (before the first, ``twins_per_episode``,
        `Timing`'s)."""
        from lmslam.learn.checkpoint import load_checkpoint

        if self.folder.force:  # what --force would clear (an estimate only says so)
            state: dict[str, Any] = {}
        elif finished_run(folder / "policy.json", config):
            return Plan()
        else:
            ckpt = folder / "checkpoint"
            state = load_checkpoint(ckpt)["state"] if ckpt.is_file() else {}
        done = int(state.get("episode", 0))
        simulated, notes = max(config.episodes - done, 0), []
        if getattr(config, "critic", "") == "paired":
            twins = simulated_episodes(simulated, done, int(state.get("twins", 0)), twins_per_episode)
            if twins is None:
                notes = [f"{folder.name}: plus the paired critic's twins, about one per state an episode "
                         "visits (their rate is known after the first checkpoint, or from "
                         "timing.twins_per_episode)"]
            simulated = simulated if twins is None else twins
        return Plan(learn_episodes=simulated, seconds=simulated * episode_s / self.workers, notes=notes)

    def plan(self) -> Plan:
        raise NotImplementedError

    def run(self, executor: Executor) -> None:
        raise NotImplementedError

    # -- shared outputs -----------------------------------------------------------------------------------
    def write_outputs(
        self,
        rows: Sequence[Mapping[str, Any]],
        group_by: Sequence[str],
        table: str,
        meta: Mapping[str, Any],
        versus: str = "ours",
    ) -> list[dict[str, Any]]:
        """summary.csv (from the rows of this run's tasks; ``versus``: the approach every other one is
        t-tested against), table.md and meta.json."""
        summary = summarize_runs(rows, group_by, (*METRICS, *DIAGNOSTICS), versus=versus)
        self.folder.write_summary(summary)
        self.folder.write_table(table)
        self.folder.write_meta(
            {"experiment": self.name, "title": self.title, "mode": self.mode, "workers": self.workers, **meta}
        )
        return summary

    def write_manifest(self, seeds: Mapping[str, Any], evaluation: Any) -> None:
        """config.toml, seeds.json (the roots, the evaluation seeds of ``evaluation`` (an `Evaluation`), and
        how every other seed derives from them) and versions.json."""
        root = evaluation.seed
        seeds = {"evaluation_root": root, "evaluation": episode_seeds(root, evaluation.runs), **seeds}
        config = {"experiment": self.name, "mode": self.mode, **to_dict(self.config)}
        derivation = {
            "evaluation": "lmslam.sim.episode.run_seeds(evaluation_root, runs), the same first m for any n",
            "learning": "episode i of a learning run: lmslam.learn.episode_seed(learning_root, i)",
            "episode": "each episode seed spawns its own streams (lmslam.sim.episode.STREAMS)",
        }
        self.folder.write_manifest(config, {**seeds, "derivation": derivation})

    def figure(self, name: str) -> str:
        return str(self.folder.figure(name))


def runs_used(journal: RunsJournal) -> dict[str, Any]:
    """Which rows of runs.csv this run's tables and figures rest on: those with these fingerprints (the
    journal also keeps the runs of superseded configurations, for a config switched back)."""
    used = journal.used_rows()
    return {"fingerprints": sorted({str(r["fingerprint"]) for r in used}), "rows": len(used)}


def main(cls: type[Experiment], argv: Sequence[str] | None = None) -> int:
    """Entry point of one driver. Errors the toolkit raises on purpose (bad config, missing map) end it
    with one line and exit code 2."""
    try:
        args = parse_args(cls.name, cls.title, argv)
        experiment = cls(args)
    except (LmslamError, OSError) as err:  # OSError: an --out it cannot create or write in
        print_error(err, f"python -m experiments.{cls.name}: error")  # as argparse names its own errors
        return 2
    return interruptible(lambda: run_experiments([experiment], args.workers, estimate_only=args.estimate),
                         own_command_line=argv is None)  # fmt: skip


def interruptible(run: Callable[[], int], own_command_line: bool = False) -> int:
    """``run()``, with Ctrl-C or SIGTERM ending it in one line, not a traceback: the runs it finished
    are journalled, and the same command resumes. ``own_command_line``: the process's own, which ends
    now (`ignore_further_interrupts`); called from Python, the caller's Ctrl-C handler stays."""
    try:
        with sigterm_as_interrupt():
            return run()
    except KeyboardInterrupt as err:
        if own_command_line:
            ignore_further_interrupts()
        what, code = interrupted(err)
        print(f"{what}: the finished runs are kept, and the same command resumes", file=sys.stderr)
        return code


def run_experiments(
    experiments: Sequence[Experiment],
    workers: int | None,
    on_done: Callable[[Experiment, float], None] | None = None,
    estimate_only: bool = False,
) -> int:
    """Run experiments one after the other on one process pool, printing the estimate at the start and the
    wall time of each and of all at the end (``estimate_only``: the estimate alone). A failing experiment
    is reported and the others still run; the exit code is 1 if any failed with a bug, 2 if any failed on
    bad input or missing data, else 0."""
    total = Plan()
    codes, planned = [0], []
    for exp in experiments:
        try:
            plan = exp.plan()
        except LmslamError as err:  # bad input found while planning: this one is not run, the others are
            codes.append(2)
            print_error(located_error(err, exp.config_cls, exp.args), f"[{exp.name}] failed")
            continue
        planned.append(exp)
        total += plan
        pool = plural(exp.workers, "worker")
        print(f"[{exp.name}] {exp.mode} run, {pool}: estimate {plan.text()}", flush=True)
        for note in [*exp.notes, *plan.notes]:
            print(f"[{exp.name}]   {note}", flush=True)
    if len(experiments) > 1:
        print(f"[all] estimate {total.text()}", flush=True)
    try:
        if estimate_only:
            return max(codes)
        return _run_planned(planned, workers, codes, on_done, len(experiments))
    finally:
        for exp in experiments:  # another process may write into their folders now
            exp.folder.close()


def _run_planned(
    planned: Sequence[Experiment],
    workers: int | None,
    codes: list[int],
    on_done: Callable[[Experiment, float], None] | None,
    n_experiments: int,
) -> int:
    """Run the planned experiments one after the other (`run_experiments`)."""
    import traceback

    from lmslam.learn.executors import make_executor

    start = time.perf_counter()
    with make_executor(workers) as executor:
        for exp in planned:
            t0 = time.perf_counter()
            clock = None
            failures = len(codes)
            try:
                clock = exp.folder.clock()
                with clock:
                    exp.run(executor)
            except (LmslamError, OSError) as err:  # bad input, or a folder it cannot write in: one line
                codes.append(2)
                print_error(located_error(err, exp.config_cls, exp.args), f"[{exp.name}] failed")
            except Exception:  # noqa: BLE001 - one broken experiment must not lose the others' hours
                codes.append(1)
                print(f"[{exp.name}] failed:\n{traceback.format_exc()}", file=sys.stderr, flush=True)
            wall = time.perf_counter() - t0
            meta = exp.folder.read_meta()
            ok = len(codes) == failures
            if meta and clock is not None:  # the report gives the wall time of every session, killed ones too
                meta = {**meta, "wall_s": round(clock.seconds, 1)}
                with contextlib.suppress(OSError):  # a folder it cannot write in was reported above
                    exp.folder.write_meta({**meta, "runs_used": runs_used(exp.journal)} if ok else meta)
            ended = "done" if ok else "stopped"
            print(f"[{exp.name}] {ended} in {format_duration(wall)} -> {exp.folder.path}", flush=True)
            if on_done is not None:
                on_done(exp, wall)
    if n_experiments > 1:
        print(f"[all] total wall time {format_duration(time.perf_counter() - start)}", flush=True)
    return 1 if 1 in codes else max(codes)

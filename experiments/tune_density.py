"""Hand-tuning of the *Density* heuristic, as the paper did per scenario (Sec. V-B), by grid search.

For every scenario and every point of a small grid over ``DensityParams`` this runs ``--runs`` simulated
episodes (tuning seeds, disjoint from the evaluation seeds of the experiments) and keeps the point with the
lowest mean E. It writes ``data/density_tuned.toml``: one table per scenario, plus ``[default]``, the point
with the best mean E relative to each scenario's best (the fallback for scenarios not tuned), and the numbers
revision it was tuned at. Every grid point runs on the same seeds, so the points are compared paired. Tuning
only some scenarios (``--scenarios``, your own map's YAML path among them) keeps the file's other tables.

Run: .venv/bin/python -m experiments.tune_density [--scenarios manhattan,intel-a,...] [--runs 30]
"""

from __future__ import annotations

import argparse
import itertools
import time
from concurrent.futures import Executor, as_completed
from dataclasses import replace
from pathlib import Path

import numpy as np

from lmslam.cli.outputs import output_file
from lmslam.config import read_toml, to_dict
from lmslam.errors import ConfigError, LmslamError, print_error
from lmslam.files import atomic_write_text
from lmslam.learn.executors import make_executor
from lmslam.paths import repo_data
from lmslam.policy.density import (
    REVISION_KEY,
    TUNED_FILE,
    DensityParams,
    DensityPolicy,
    scenario_tables,
    tuned_revision,
)
from lmslam.progress import progress
from lmslam.results import NUMBERS_REVISION
from lmslam.world.registry import environment_label

SCENARIOS = ("manhattan", "intel-a", "intel-b", "fr079-a", "fr079-b", "fr101")
#: The grid: how dense the walls must be on both sides, and how far apart markers should be.
GRID = {
    "obstacle_threshold": (0.1, 0.2, 0.3, 0.45),
    "marker_bandwidth": (2.0, 4.0, 8.0),
    "marker_threshold": (0.2, 0.6),
}
#: Root seed of the tuning episodes: no config in experiments/configs uses it, so no evaluation sees them.
TUNING_SEED = 9_000


def episode_e(scenario: str, params: DensityParams, seed: int) -> float:
    """E of one episode of the heuristic (NaN when SLAM failed)."""
    from lmslam.sim.episode import EpisodeConfig, run_episode
    from lmslam.world import load_environment

    result = run_episode(load_environment(scenario), DensityPolicy(params), EpisodeConfig(), seed)
    return float("nan") if result.failed else float(result.E)


def grid_points() -> list[DensityParams]:
    keys = list(GRID)
    return [
        replace(DensityParams(), **dict(zip(keys, values, strict=True)))
        for values in itertools.product(*GRID.values())
    ]


def tune(executor: Executor, scenarios: list[str], runs: int) -> dict[str, np.ndarray]:
    """Mean E per scenario over the grid points (in ``grid_points`` order)."""
    from lmslam.sim.episode import run_seeds

    seeds = run_seeds(TUNING_SEED, runs)
    points = grid_points()
    tasks = {
        (s, i, seed): executor.submit(episode_e, s, p, seed)
        for s in scenarios
        for i, p in enumerate(points)
        for seed in seeds
    }
    with progress(as_completed(tasks.values()), total=len(tasks), desc="tune density", unit="ep") as bar:
        for _ in bar:
            pass
    out = {}
    for s in scenarios:
        e = np.array([[tasks[(s, i, seed)].result() for seed in seeds] for i in range(len(points))])
        if np.isnan(e).all():
            raise LmslamError(f"every tuning episode of {s} failed")
        out[s] = np.nanmean(e, axis=1)
        best = int(np.nanargmin(out[s]))
        worst = np.nanmax(out[s])
        print(f"{s:12s} best E {out[s][best]:6.2f} at {to_dict(points[best])} (worst {worst:.2f})")
    return out


def kept_tables(out: Path, scenarios: list[str]) -> dict[str, object]:
    """The tables of ``out`` that a tuning of only some scenarios keeps: the other scenarios' and
    ``[default]``. They must be of the current numbers revision, or every scenario is re-tuned."""
    if set(SCENARIOS) <= set(scenarios) or not out.is_file():
        return {}
    revision = tuned_revision(out)
    if revision != NUMBERS_REVISION:
        raise ConfigError(
            f"{out}:{REVISION_KEY}",
            f"tuned at numbers revision {revision}, the numbers are at {NUMBERS_REVISION}: its other"
            " scenarios' values are stale, so tune them all (leave out --scenarios)",
        )
    tuned = {environment_label(s) for s in scenarios}
    return {k: v for k, v in scenario_tables(read_toml(out)).items() if k not in tuned}


#: As the drivers name themselves in their usage and errors (it said tune_density.py in one, tune_density in
#: the other, and neither is how it is run).
PROG = "python -m experiments.tune_density"


def main(argv: list[str] | None = None) -> int:
    """Tune, write the file; 2 with one line on stderr for bad input (an unknown scenario, a stale file)."""
    try:
        tune_and_write(argv)
    except LmslamError as err:
        print_error(err, f"{PROG}: error")
        return 2
    return 0


def tune_and_write(argv: list[str] | None) -> None:
    from lmslam.config import toml_dumps
    from lmslam.world import load_environment

    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    names = ",".join(SCENARIOS)
    parser.add_argument("--scenarios", default=names, help=f"comma-separated environment names or map YAML "
                        f"paths (default {names}); the file's other tables are kept")  # fmt: skip
    parser.add_argument("--runs", type=int, default=30,
                        help="episodes per grid point and scenario (default 30)")  # fmt: skip
    parser.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    parser.add_argument("--out", type=output_file, default=repo_data() / TUNED_FILE,
                        help=f"the file to write (default data/{TUNED_FILE}, which the drivers and "
                        "--policy density read)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.runs < 1:
        raise ConfigError("--runs", f"must be >= 1, got {args.runs}")
    scenarios = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    if not scenarios:
        raise ConfigError("--scenarios", f"names no scenario (known: {', '.join(SCENARIOS)})")
    for scenario in scenarios:  # an unknown name fails here in one line, not in a worker
        load_environment(scenario)
    kept = kept_tables(args.out, scenarios)
    start = time.perf_counter()
    with make_executor(args.workers, key="--workers") as ex:
        means = tune(ex, scenarios, args.runs)
    points = grid_points()
    relative = np.nanmean([m / np.nanmin(m) for m in means.values()], axis=0)
    tables: dict[str, object] = {REVISION_KEY: NUMBERS_REVISION, **kept}
    if "default" not in kept:
        tables["default"] = to_dict(points[int(np.nanargmin(relative))])
    tables |= {environment_label(s): to_dict(points[int(np.nanargmin(m))]) for s, m in means.items()}
    header = (
        f"# Density heuristic parameters tuned by experiments/tune_density.py: grid {GRID},\n"
        f"# {args.runs} episodes per point and scenario (tuning seeds from {TUNING_SEED}),"
        f" at numbers revision {NUMBERS_REVISION}.\n"
        "# [default] is the fallback for scenarios not listed.\n\n"
    )
    atomic_write_text(args.out, header + toml_dumps(tables))
    print(f"wrote {args.out} in {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    raise SystemExit(main())

"""``lmslam simulate``: run simulated episodes of one deployment policy in one environment.

Prints a summary table; ``--json`` writes ``runs`` (one dict per episode) and ``summary`` (mean and 95 %
confidence interval of each column, over the episodes that did not fail, Student t), plus the resolved
config and the episode seeds; ``--plot`` draws the first successful episode (map, true and estimated
paths, features and markers). With ``--json FILE``, every finished episode goes to ``FILE.partial`` first:
a killed run, run again with the same arguments, resumes from there.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any

from lmslam.cli.outputs import FIGURE_KINDS, figure_file, output_file

#: The help of an environment argument: names of one's own registry files ($LMSLAM_ENVIRONMENTS) go too.
ENV_HELP = ("environment name (lmslam world list: data/environments.toml, $LMSLAM_ENVIRONMENTS' files) or a "
            "ROS map YAML")

#: Per-episode columns of ``runs`` and ``summary`` (E_unrecognised, marker_returns: lmslam.metrics); a run
#: also has ``seed``, ``reason`` where it failed, and its ``drops_<class>``, ``decisions_<class>``.
COLUMNS = (
    "E", "E_unrecognised", "trans_err", "rot_err", "ate", "markers_dropped", "marker_returns", "steps",
    "distance_m", "observations", "observations_used", "loop_closures", "false_loop_closures", "wall_s",
    "failed",
)  # fmt: skip


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="run simulated episodes with a marker deployment policy",
        description="Simulate the robot of the paper's Sec. V (random navigation tasks until the battery is "
        "empty, online landmark SLAM) with a deployment policy, and report the data-association error E "
        "and the pose errors.",
    )
    p.add_argument("env", metavar="ENV", help=ENV_HELP)
    p.add_argument(
        "--policy", default="never",
        help="never (the default), always, random, equidistant, density (tuned for ENV, see "
        "data/density_tuned.toml), uncertainty, ..., package.module:attr or PATH/policy.json"
    )
    add_config_arguments(p, runs=10)
    add_workers_argument(p)
    p.add_argument("--json", metavar="FILE", type=output_file, help="write runs and summary as JSON")
    p.add_argument("--plot", metavar="FILE", type=figure_file,
                   help=f"draw the first successful episode ({FIGURE_KINDS})")  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=handler)


def add_config_arguments(
    p: argparse.ArgumentParser, runs: int, association_default: str | None = None, policy: bool = True
) -> None:
    """How many episodes, their seeds, and the episode-settings options `resolve_config` reads (every command
    that runs episodes has them)."""
    p.add_argument("--runs", type=int, default=runs, help=f"episodes (default {runs})")
    p.add_argument("--seed", type=seed_argument, default=0,
                   help="root seed, an integer >= 0; episode seeds derive from it (default 0)")  # fmt: skip
    p.add_argument("--sensor-range", type=float, metavar="R", help="detector radius in metres (default 2)")
    default = association_default or "nn"
    p.add_argument("--association", metavar="NAME", default=association_default,
                   help=f"gt, nn, jcbb or package.module:function (default {default})")  # fmt: skip
    p.add_argument("--config", metavar="FILE", help="TOML episode settings: [sim], [slam], [evaluation]")
    sets = "override a config value, e.g. sim.battery.capacity_m=80 (repeatable)"
    if policy:
        sets += "; policy.KEY=VALUE sets one of --policy's parameters, e.g. policy.min_gap_m=3"
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=sets)


def seed_argument(text: str) -> int:
    """argparse type of a ``--seed``: an integer >= 0, as numpy's SeedSequence takes (argparse reports a
    bad one as a usage error, exit 2)."""
    from lmslam.config import check_seed
    from lmslam.errors import ConfigError

    try:
        return check_seed("--seed", int(text))
    except (ValueError, ConfigError):
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}") from None


def add_workers_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes (default: one per core; 1: in this process); the numbers do not "
                   "depend on it")  # fmt: skip


def resolve_config(args: argparse.Namespace, policy_keys: bool = False) -> Any:
    """The EpisodeConfig of the command line: defaults < --config < --sensor-range/--association < --set.
    ``policy_keys``: the command has a --policy, whose ``--set policy.KEY=VALUE`` are left to
    `policy_changes`."""
    from lmslam.association import method
    from lmslam.config import load
    from lmslam.sim.episode import EpisodeConfig

    config = load(EpisodeConfig, args.config, episode_overrides(args, policy_keys))
    with config_located(args):
        method(config.slam.association, "slam.association")  # fail before any episode runs
    return config


def episode_overrides(args: argparse.Namespace, policy_keys: bool = False) -> dict[str, Any]:
    """What the command line lays over ``--config``, by dotted key (`resolve_config`)."""
    from lmslam.config import parse_override

    overrides: dict[str, Any] = {}
    if args.sensor_range is not None:
        overrides["sim.detector.radius"] = args.sensor_range
    if args.association is not None:
        overrides["slam.association"] = args.association
    sets = map(parse_override, args.set)
    overrides.update((k, v) for k, v in sets if not (policy_keys and k.startswith(POLICY_PREFIX)))
    return overrides


def config_located(args: argparse.Namespace) -> AbstractContextManager[None]:
    """A block whose errors in the episode settings (found when the world is built or an episode planned,
    after ``--config`` loaded) name the file and line that set the value (`lmslam.config.locating`)."""
    from lmslam.config import locating
    from lmslam.sim.episode import EpisodeConfig

    return locating(EpisodeConfig, args.config, episode_overrides(args))


#: ``--set`` keys under this prefix change the policy's parameters, not the episode's.
POLICY_PREFIX = "policy."


def policy_changes(args: argparse.Namespace) -> dict[str, Any]:
    """The ``--set policy.KEY=VALUE`` of the command line, by KEY (`lmslam.policy.with_params`)."""
    from lmslam.config import parse_override

    sets = map(parse_override, args.set)
    return {k.removeprefix(POLICY_PREFIX): v for k, v in sets if k.startswith(POLICY_PREFIX)}


def deployment_policy(name: str, env: str) -> Any:
    """``make_policy(name)``, but ``density`` with the parameters tuned for ``env``, as the experiments run
    it, and a note where ``data/density_tuned.toml`` has none for it or was tuned on another model."""
    from lmslam.paths import repo_data
    from lmslam.policy import make_policy
    from lmslam.policy.density import TUNED_FILE, is_tuned, tuned_revision
    from lmslam.results import NUMBERS_REVISION
    from lmslam.world import environment_label
    from lmslam.world.registry import canonical_name

    if name != "density":
        return make_policy(name)
    scenario = environment_label(env)
    if not is_tuned(scenario):
        tune = f"python -m experiments.tune_density --scenarios {shlex.quote(canonical_name(env))}"
        print(f"lmslam: note: density has no parameters tuned for {scenario} in data/{TUNED_FILE}, so it "
              f"runs with the [default] ones ({tune}, run in {repo_data().parent}, tunes them)",
              file=sys.stderr)  # fmt: skip
    elif (revision := tuned_revision()) != NUMBERS_REVISION:
        print(f"lmslam: note: data/{TUNED_FILE} was tuned at numbers revision {revision}, and the model is "
              f"at {NUMBERS_REVISION}: other values may be best now (python -m experiments.tune_density "
              "re-tunes them)", file=sys.stderr)  # fmt: skip
    return make_policy("density", scenario=scenario)


def _note_learned_elsewhere(policy: Any, config: dict[str, Any], environment: Any) -> None:
    """A note when a learned policy runs in episodes other than those it learned in (its policy.json keeps
    the learning config): a policy learned on a 60 m battery, say, decides badly on a 150 m one; and one
    when the environment has place classes it never decided at (learned in rooms, say, run in streets)."""
    from lmslam.config import differences
    from lmslam.learn.config import SYNTHETIC
    from lmslam.world.types import Place

    metadata = getattr(policy, "metadata", {})
    if metadata.get("environments") == [SYNTHETIC]:  # its episode config is a default it never ran
        print(f"lmslam: note: the policy was learned on the '{SYNTHETIC}' toy problem, not in a simulated "
              "environment", file=sys.stderr)  # fmt: skip
        return
    learned = metadata.get("config", {}).get("episode")
    if not isinstance(learned, dict):
        return
    differ = [f"{key} {was!r} -> {now!r}" for key, was, now in differences(learned, config, common=True)]
    if differ:
        shown = "; ".join(differ[:4]) + (f"; and {len(differ) - 4} more" if len(differ) > 4 else "")
        print(f"lmslam: note: the policy was learned in episodes unlike these (learned -> here): {shown}",
              file=sys.stderr)  # fmt: skip
    counts = getattr(policy, "counts", None)
    if counts is None or not counts.any():
        return
    by_place = counts.sum(axis=1).reshape(policy.bins.shape).sum(axis=(0, 1, 2))  # place bin = class + 1
    never = [name for name in places_there(environment) if by_place[int(Place[name.upper()]) + 1] == 0]
    if never:
        print(f"lmslam: note: the policy never decided at {', '.join(never)} while it learned; "
              f"{environment.name} has them, and there it drops at its prior's rate",
              file=sys.stderr)  # fmt: skip


def places_there(environment: Any) -> list[str]:
    """The place classes the robot discerns in ``environment`` that it has floor of: a map YAML discerns all
    four, yet a map of one's own may have no junction, say."""
    from lmslam.world.places import place_fractions

    present = place_fractions(environment.places)
    return [p.name.lower() for p in environment.place_classes if present[p.name.lower()] > 0]


def run_row(result: Any) -> dict[str, Any]:
    """The ``runs`` entry of one EpisodeResult."""
    from lmslam.policy.state import place_counts

    row = {c: getattr(result, c) for c in COLUMNS}
    for key in ("markers_dropped", "marker_returns", "steps", "observations", "observations_used",
                "loop_closures", "false_loop_closures"):  # fmt: skip
        row[key] = int(row[key])
    row["failed"] = bool(row["failed"])
    row["seed"] = int(result.seed)
    if result.failed:
        row["reason"] = result.reason
    row.update(place_counts(result.decisions))
    return row


def summarize(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Mean and 95 % Student-t confidence interval of each column; metrics over the runs that did not
    fail (``failed`` itself over all runs, as a fraction)."""
    from lmslam.stats import mean_ci

    out: dict[str, dict[str, Any]] = {}
    for col in COLUMNS:
        ci = mean_ci([float(r[col]) for r in rows if col == "failed" or not r["failed"]])
        out[col] = {"mean": ci.mean, "ci95": [ci.low, ci.high], "n": ci.n}
    return out


def check_runs(args: argparse.Namespace) -> None:
    """``--runs`` within what `lmslam.sim.episode.run_seeds` derives from one root seed."""
    from lmslam.errors import ConfigError
    from lmslam.sim.episode import MAX_RUNS

    if not 1 <= args.runs <= MAX_RUNS:
        raise ConfigError("--runs", f"must be in 1..{MAX_RUNS}, got {args.runs}")


def handler(args: argparse.Namespace) -> int:
    check_runs(args)
    config = resolve_config(args, policy_keys=True)
    with config_located(args):
        return _simulate(args, config)


def _simulate(args: argparse.Namespace, config: Any) -> int:
    from lmslam.config import to_dict
    from lmslam.errors import LmslamError
    from lmslam.files import atomic_write_text
    from lmslam.learn.actor_critic import SimRunner
    from lmslam.learn.executors import as_finished, make_executor
    from lmslam.policy import policy_identity, with_params
    from lmslam.progress import progress
    from lmslam.results import fingerprint, strict_dumps
    from lmslam.sim.episode import run_seeds
    from lmslam.world import load_environment

    environment = load_environment(args.env)  # an unknown one fails before the policy is built
    policy = with_params(deployment_policy(args.policy, args.env), policy_changes(args))
    if len(environment.features) == 0:
        print(f"lmslam: note: {environment.name} has no features, so E is 0 by construction", file=sys.stderr)
    _note_learned_elsewhere(policy, to_dict(config), environment)
    places = getattr(getattr(policy, "params", None), "places", None)  # a policy that drops at place classes
    discerned = places_there(environment)
    if places and not set(places) & set(discerned):
        print(f"lmslam: note: {environment.name} discerns only {', '.join(discerned)}, so a policy that "
              f"drops at {', '.join(places)} never drops (--set 'policy.places=[...]' picks others)",
              file=sys.stderr)  # fmt: skip
    seeds = run_seeds(args.seed, args.runs)
    runner = SimRunner(config)  # episode by seed: workers load the environment by name, once each
    # with --json, each finished run goes to FILE.partial first, so that a killed run resumes there
    partial = Path(f"{args.json}.partial") if args.json else None
    if partial:
        partial.parent.mkdir(parents=True, exist_ok=True)  # the folders --json names, before any episode
    key = fingerprint(policy_identity(policy), to_dict(config), environment.digest())
    rows_by_seed = _finished_runs(partial, key, seeds) if partial else {}
    todo = [seed for seed in seeds if seed not in rows_by_seed]
    fresh: dict[int, Any] = {}
    with make_executor(args.workers, key="--workers") as executor, progress(
        total=len(seeds), initial=len(seeds) - len(todo), desc=f"{args.policy} @ {environment.name}",
        unit="ep", quiet=args.quiet,
    ) as bar:  # fmt: skip
        for i, future in as_finished(executor, [(runner, (args.env, policy, seed)) for seed in todo]):
            result = future.result()
            fresh[todo[i]] = result
            rows_by_seed[todo[i]] = run_row(result)
            if partial:
                _journal_run(partial, key, rows_by_seed[todo[i]])
            bar.update(1)
    rows = [rows_by_seed[seed] for seed in seeds]
    summary = summarize(rows)

    # the files first, the printout after: a command stopped at a print (a kill, a closed pipe) keeps them
    if args.json:
        doc = {
            "environment": environment.name,
            "policy": args.policy,
            "seed": args.seed,
            "seeds": seeds,
            "config": to_dict(config),
            "runs": rows,
            "summary": summary,
        }
        atomic_write_text(args.json, strict_dumps(doc) + "\n")
        if partial:
            partial.unlink(missing_ok=True)
    if args.plot:
        good = next((r["seed"] for r in rows if not r["failed"]), None)
        if good is not None:  # a run resumed from FILE.partial is run again: the same seed, the same episode
            from lmslam.plots.episode import episode_figure
            from lmslam.plots.style import save

            save(episode_figure(environment, fresh.get(good) or runner(args.env, policy, good)), args.plot)
        else:
            print("  no successful episode to plot", file=sys.stderr)
    print(f"{environment.name}  policy={args.policy}  association={config.slam.association}  "
          f"runs={len(rows)}  seed={args.seed}  "
          "(mean +- half-width of its 95 % confidence interval)")  # fmt: skip
    width = max(map(len, COLUMNS))
    for col in COLUMNS:
        s = summary[col]
        half = (s["ci95"][1] - s["ci95"][0]) / 2
        spread = f" +- {half:.3g}" if s["n"] > 1 else ""  # one run has no interval
        print(f"  {col:{width}s} {s['mean']:10.4g}{spread}   (n={s['n']})")
    for r in rows:
        if r["failed"]:
            print(f"  seed {r['seed']} failed: {r['reason']}")
    if all(r["failed"] for r in rows):  # exit 0 let a script read the summary's NaN as a result
        raise LmslamError(f"all {len(rows)} runs failed (the first: {rows[0]['reason']})")
    return 0


def _finished_runs(partial: Path, key: str, seeds: list[int]) -> dict[int, dict[str, Any]]:
    """The rows a killed run of the same command journalled in ``partial``. A last line torn by the kill is
    cut off; runs of another policy, config or environment, and lines that are no run (a damaged file), are
    left out with a note: the partial file is the toolkit's own, not the user's input, and what it cannot
    give is run again."""
    import json

    from lmslam.files import torn_tail, torn_text
    from lmslam.results import plural

    if not partial.is_file():
        return {}
    raw = partial.read_bytes()
    cut = torn_tail(raw)
    if cut < len(raw):  # cut off, or the next run's first line would be appended to it
        with partial.open("r+b") as fh:
            fh.truncate(cut)
    rows, other, damaged = {}, 0, int(torn_text(raw[cut:]) is None)  # bytes that no kill tore
    lines = raw[:cut].split(b"\n")[:-1]
    for line in lines:
        try:
            entry = json.loads(line)  # bytes: JSON is UTF-8, and a byte that is not fails as JSON does
            seed = int(entry["row"]["seed"]) if entry.get("key") == key else None
        except (ValueError, TypeError, KeyError, AttributeError):
            damaged += 1
            continue
        if seed is None:
            other += 1
        elif seed in seeds:
            rows[seed] = entry["row"]
    if other:
        print(f"lmslam: note: {partial} holds runs of another policy, config or environment; they are not "
              "used", file=sys.stderr)  # fmt: skip
    if damaged:
        print(f"lmslam: note: {partial} has {plural(damaged, 'damaged line')}, not used; what they held is "
              "run again", file=sys.stderr)  # fmt: skip
    if rows:
        print(f"lmslam: note: {len(rows)} of the {len(seeds)} runs resumed from {partial}", file=sys.stderr)
    return rows


def _journal_run(partial: Path, key: str, row: dict[str, Any]) -> None:
    """Append one finished run to ``partial``, durably."""
    import os

    from lmslam.results import strict_dumps

    with partial.open("a", encoding="utf-8") as fh:
        fh.write(strict_dumps({"key": key, "row": row}, indent=None) + "\n")  # one line per run
        fh.flush()
        os.fsync(fh.fileno())

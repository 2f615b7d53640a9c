"""``lmslam learn``: learn a deployment policy by actor-critic Monte Carlo (checkpointed, resumable).

Writes into ``--out``: ``policy.json`` (the learned policy: the same bytes for the same config, whatever
the workers or executor), ``checkpoint`` (after every batch; ``--resume`` continues from it, with its
config, over which --config, --env and --set lay what they give; ``--resume --set episodes=N`` extends a
run that used up its budget), ``log.csv``
(one row per episode), ``learning_curve.png``, ``config.toml`` (the resolved config), ``versions.json`` and,
for simulated environments, ``environments.json`` (a digest of each, which ``--resume`` checks).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from lmslam.cli.outputs import output_folder

POLICY_FILE = "policy.json"
CHECKPOINT_FILE = "checkpoint"
LOG_FILE = "log.csv"
CURVE_FILE = "learning_curve.png"
CONFIG_FILE = "config.toml"
VERSIONS_FILE = "versions.json"


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "learn",
        help="learn a marker deployment policy (actor-critic Monte Carlo)",
        description="Learn where to drop markers by actor-critic first-visit Monte Carlo with the "
        "Student-t convergence test (paper Sec. III-D, IV). Episodes run on a local process pool "
        "(default: one worker per core) or a Dask cluster; the result does not depend on which.",
    )
    p.add_argument("--env", help="environment name(s), comma separated (round robin over episodes); "
                   "'synthetic' learns the built-in toy problem. Optional with --resume")  # fmt: skip
    p.add_argument("--config", type=Path, help="TOML file with learning, policy and episode settings")
    p.add_argument("--out", type=output_folder, required=True, help="output folder")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: 1 per core; 1: serial)")
    where.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address, e.g. tcp://HOST:8786")
    p.add_argument("--resume", action="store_true", help="continue the run checkpointed in --out "
                   "(with --set episodes=N, a larger budget extends a run that used up its own)")  # fmt: skip
    p.add_argument("--sensor-range", type=float, metavar="R", help="detector radius in metres")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set tolerance=0.5 (repeatable)")  # fmt: skip
    p.add_argument("--batch", type=int, help="episodes per batch (default: 4 per worker); speed only")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=handler)


def resolve_config(args: argparse.Namespace, checkpointed: dict[str, Any] | None = None) -> Any:
    """The LearnConfig of the command line: defaults (or the ``checkpointed`` run's config, with --resume) <
    --config < --env/--sensor-range < --set; a map YAML's path made absolute, so that --resume finds it
    from any folder. Resuming with the run's own command line, or a part of it, changes nothing."""
    from lmslam.config import deep_merge, from_dict, load, read_toml, replace, set_dotted
    from lmslam.errors import ConfigError
    from lmslam.learn.config import SYNTHETIC, LearnConfig
    from lmslam.world.registry import canonical_name

    if checkpointed is None:
        config = load(LearnConfig, args.config, _overrides(args))
    else:
        if args.config is not None:
            load(LearnConfig, args.config)  # its own mistakes name its lines
        data = deep_merge(checkpointed, read_toml(args.config) if args.config is not None else {})
        for key, value in _overrides(args).items():
            set_dotted(data, key, value)
        config = from_dict(LearnConfig, data)
    if args.sensor_range is not None and SYNTHETIC in config.environments:  # it was ignored without a word
        raise ConfigError("--sensor-range", f"'{SYNTHETIC}' has no sensor (its settings are [synthetic])")
    return replace(config, environments=tuple(canonical_name(e) for e in config.environments))


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    """What the command line changes, by dotted key: --env, --sensor-range, then --set; with --resume laid
    over the checkpointed config too (`ActorCritic.resume` then says which differ from the run's)."""
    from lmslam.config import parse_override
    from lmslam.errors import ConfigError

    overrides: dict[str, Any] = {}
    if args.env is not None:
        names = [e.strip() for e in args.env.split(",") if e.strip()]
        if not names:  # e.g. --env "$UNSET": the config's environments would be learned without a word
            raise ConfigError("--env", f"names no environment, got {args.env!r}")
        overrides["environments"] = names
    if args.sensor_range is not None:
        overrides["episode.sim.detector.radius"] = args.sensor_range
    overrides.update(parse_override(s) for s in args.set)
    return overrides


def _resumed(state: Any, budget: int, out: Path) -> str:
    """Where a resumed run picks up, or that it had finished (and how to extend it)."""
    where = f"episode {state.episode} of {budget}, critic generation {state.generation}"
    if state.done:
        return (f"the run in {out} had finished ({state.reason}) at {where}; a larger --set episodes=N "
                "extends one that used up its budget")  # fmt: skip
    return f"resuming the run in {out} at {where}"


def handler(args: argparse.Namespace) -> int:
    from lmslam.files import release_folder

    try:
        return _learn(args)
    finally:
        release_folder(args.out)  # nothing to let go of when bad input stopped it first


def _learn(args: argparse.Namespace) -> int:
    from lmslam.config import locating
    from lmslam.errors import ConfigError
    from lmslam.learn.actor_critic import checkpointed_config
    from lmslam.learn.checkpoint import load_checkpoint
    from lmslam.learn.config import LearnConfig

    out: Path = args.out
    ckpt = out / CHECKPOINT_FILE
    if args.batch is not None and args.batch < 1:
        raise ConfigError("--batch", f"must be >= 1, got {args.batch}")
    if args.resume and ckpt.is_file():  # continue as configured, e.g. --set episodes=N to extend
        config = resolve_config(args, checkpointed_config(ckpt, load_checkpoint(ckpt)))
    else:
        if not args.env and not args.config:
            if args.resume:
                raise ConfigError("--resume", f"no checkpoint in {out}: nothing to resume (--env starts one)")
            raise ConfigError("--env", "name the environment(s) with --env (or give a --config that does)")
        if args.resume and not ckpt.is_file():
            print(f"lmslam learn: no checkpoint in {out}, starting a new run", file=sys.stderr)
        config = resolve_config(args)
    # what the world or a route refuses of the config, found after it loaded: the file and line that set it
    with locating(LearnConfig, args.config, _overrides(args), tables=("", "episode")):
        return _run(args, config)


def _run(args: argparse.Namespace, config: Any) -> int:
    """Learn with the resolved ``config``, into ``args.out``."""
    import json
    import time

    from lmslam.config import to_dict, toml_dumps
    from lmslam.errors import ConfigError
    from lmslam.files import atomic_write_text, hold_folder
    from lmslam.learn.actor_critic import ActorCritic, runner_for
    from lmslam.learn.executors import make_executor, slots
    from lmslam.plots.learning import plot_learning_curve, read_log
    from lmslam.progress import progress
    from lmslam.results import (
        ENVIRONMENTS_FILE,
        check_recorded_environments,
        environment_digests,
        package_versions,
    )

    out: Path = args.out
    ckpt = out / CHECKPOINT_FILE
    hold_folder(out)  # the folder is ours from here on: a second `learn` into it would interleave the log
    if ckpt.is_file() and not args.resume:
        raise ConfigError("--out", f"{out} already holds a learning run; pass --resume or choose another")
    runner = runner_for(config)
    resuming = args.resume and ckpt.is_file()
    if config.environments != ("synthetic",):  # a missing map fails now, a changed one before it is mixed in
        record = out / ENVIRONMENTS_FILE
        if not resuming:  # the record of a run killed before its first checkpoint speaks for no episode
            record.unlink(missing_ok=True)
        worlds = [(name, config.world_seed, config.n_features) for name in config.environments]
        check_recorded_environments(record, environment_digests(worlds), "learn anew in another --out")
    out.mkdir(parents=True, exist_ok=True)
    log = out / LOG_FILE
    if resuming:
        learner = ActorCritic.resume(ckpt, config, runner, log)
        print(f"lmslam learn: {_resumed(learner.state, config.episodes, out)}", file=sys.stderr)
    else:
        log.unlink(missing_ok=True)  # a --resume of a run killed before its first checkpoint starts afresh
        learner = ActorCritic(config, runner)
    atomic_write_text(out / CONFIG_FILE, toml_dumps(to_dict(config)))
    atomic_write_text(out / VERSIONS_FILE, json.dumps(package_versions(), indent=2, sort_keys=True) + "\n")

    bar = progress(total=config.episodes, initial=learner.state.episode, desc="learn", unit="ep",
                   quiet=args.quiet or learner.state.done)  # fmt: skip
    start = time.perf_counter()

    def on_batch(state: Any) -> None:
        bar.update(state.episode - bar.n)
        bar.set_postfix(gen=state.generation, converged=f"{state.last_fraction:.0%}",
                        E=f"{state.actor_mean_e:.2f}", failed=state.failures, refresh=False)  # fmt: skip

    with make_executor(args.workers, args.scheduler, key="--workers") as executor:
        # 4 per task the executor runs at once: a cluster's worker threads, not this machine's cores
        batch = args.batch if args.batch is not None else 4 * slots(executor)
        policy = learner.run(executor, batch, ckpt, on_batch, log)
    bar.close()
    wall = time.perf_counter() - start
    policy.save(out / POLICY_FILE)
    st = learner.state
    plot_learning_curve(read_log(log), out / CURVE_FILE, out.name, st.reason)
    twins = f" and {st.twins} twins" if config.critic == "paired" else ""
    again = f"{st.wasted} run again under a new actor; how many depends on the batches, the policy does not"
    print(f"{st.reason}: {st.episode} episodes{twins} ({st.failures} failed, {again}), "
          f"{st.generation} critic generations, mean E of the last actor {st.actor_mean_e:.2f}, "
          f"{wall:.1f} s this session -> {out / POLICY_FILE}")  # fmt: skip
    if policy.metadata.get("promoted_at_budget"):
        print("the budget cut off the open critic: its converged rows make the policy (at_budget = promote)")
    resolved, decided = policy.evidence(config.alpha)
    if resolved is not None:
        print(f"its choice rests on a significant Q difference in {resolved} of the {decided} states it "
              f"decides (lmslam policy show {out / POLICY_FILE})")  # fmt: skip
    return 0

"""The command line every driver takes, and its config: the TOML file in ``experiments/configs``, its
``[quick]`` table merged in with ``--quick``, then the ``--set`` overrides."""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from lmslam.cli.outputs import output_folder
from lmslam.config import (
    config_key,
    deep_merge,
    differences,
    from_dict,
    given_by,
    in_file,
    located,
    parse_override,
    read_toml,
    set_dotted,
    sets,
    to_dict,
)
from lmslam.errors import ConfigError

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"

RESULTS_DIR = Path("results")

#: Where ``--quick`` runs go by default, so a quick run never mixes its runs into a full run's results.
QUICK_RESULTS_DIR = RESULTS_DIR / "quick"


def parse_args(name: str, description: str, argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The options every driver takes (see the Makefile)."""
    p = argparse.ArgumentParser(prog=f"python -m experiments.{name}", description=description)
    p.add_argument("--quick", action="store_true", help="the reduced version (fewer runs, small budgets)")
    p.add_argument("--force", action="store_true", help="recompute everything, learned policies included")
    p.add_argument("--workers", type=int, help="worker processes (default: one per core; 1 = serial)")
    p.add_argument(
        "--out",
        type=Path,
        help=f"results folder (default {RESULTS_DIR / name}, {QUICK_RESULTS_DIR / name} with --quick)",
    )
    p.add_argument("--config", type=Path, help=f"TOML config, in place of {shipped_config(name)} "
                   "(not laid over it: start from a copy)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config value, e.g. --set evaluation.runs=20 (repeatable)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--estimate", action="store_true", help="print the estimate, run nothing")
    args = p.parse_args(argv)
    args.name = name
    if args.out is None:
        args.out = (QUICK_RESULTS_DIR if args.quick else RESULTS_DIR) / name
    if not args.estimate:  # an estimate writes nothing: its folder need not be writable
        try:  # as lmslam's commands check theirs (a file here was "[Errno 17] File exists")
            output_folder(str(args.out))
        except argparse.ArgumentTypeError as err:
            raise ConfigError("--out", str(err)) from None
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", f"must be >= 1, got {args.workers}")
    return args


def load_config(cls: type[Any], args: argparse.Namespace) -> Any:
    """The experiment's config: the TOML file, its ``[quick]`` table merged in with ``--quick``, then the
    ``--set`` overrides; unknown keys and bad values are ConfigErrors naming the key, and a key the file
    sets its file and line too, as `lmslam.config.load` does (the file is ``--config``'s or the shipped
    default). A quick run checks the file's full config too, so that a bad value the quick table happens to
    replace is found now, not hours into the full run; an error in the quick table itself is named
    ``quick.KEY``."""
    path = config_path(args)
    data = read_toml(path)
    quick = data.pop("quick", {})
    overrides = [parse_override(text) for text in args.set]
    if args.quick:
        try:
            from_dict(cls, data)
        except ConfigError as err:
            raise in_file(err, path) from None
        data = deep_merge(data, quick)
    for key, value in overrides:
        set_dotted(data, key, value)
    try:
        return from_dict(cls, data)
    except ConfigError as err:
        given = [key for key, _ in overrides]
        below = any(key.startswith(f"{err.key}.") for key in given)  # --set a.b where a is unknown, say
        if given_by(err.key, given) or (below and not sets(read_toml(path), err.key)):
            raise
        if args.quick and (quick_key := given_by(err.key, _dotted_keys(quick))):
            raise _in_quick_table(err, path, quick_key) from None
        raise in_file(err, path) from None


def config_path(args: argparse.Namespace) -> Path:
    """The driver's TOML file: ``--config``'s, or the shipped default."""
    return Path(args.config or shipped_config(args.name))


def shipped_config(name: str) -> Path:
    """The TOML file driver ``name`` ships with (`CONFIG_DIR`)."""
    return CONFIG_DIR / f"{name}.toml"


def left_to_defaults(cls: type[Any], args: argparse.Namespace, shown: int = 5) -> str | None:
    """A note where ``--config`` names a file of one's own that leaves to the defaults values the shipped
    file sets (it takes the shipped one's place, so they are easy to lose unawares: a driver's timing, Table
    I's RFID detector), naming the first ``shown`` of them; None where it leaves none."""
    shipped = shipped_config(args.name)
    if args.config is None or not shipped.is_file() or Path(args.config).resolve() == shipped.resolve():
        return None  # a driver of one's own may ship none
    full, mine = (read_toml(path) for path in (shipped, args.config))
    full.pop("quick", None)
    mine.pop("quick", None)
    overrides = [key for key, _ in map(parse_override, args.set)]
    try:
        gone = [(key, was, now) for key, was, now in differences(to_dict(from_dict(cls, full)),
                                                                 to_dict(from_dict(cls, mine)))
                if not sets(mine, key) and not given_by(key, overrides)]  # fmt: skip
    except ConfigError:  # a value of the file alone that --set or [quick] replaces: the load said nothing
        return None
    if not gone:
        return None
    listed = "; ".join(f"{key} {was!r} -> {now!r}" for key, was, now in gone[:shown])
    more = f"; and {len(gone) - shown} more" if len(gone) > shown else ""
    return (f"note: {args.config} takes the place of {shipped.name} and leaves {len(gone)} of its values to "
            f"the defaults: {listed}{more}")  # fmt: skip


def _in_quick_table(err: ConfigError, path: Path, quick_key: str) -> ConfigError:
    """``err``, of a value that the ``[quick]`` table of ``path`` gives (``quick_key``) in a quick run."""
    why = f"{err.why} (the [quick] table's value; --set {quick_key}=... replaces it)"
    return in_file(ConfigError(f"quick.{err.key}", why), path)


#: The tables of a driver's config that the checks made after it loaded name their keys from: its own and
#: its episode's (``sim.navigation.robot_radius`` is ``episode.sim.navigation.robot_radius``).
CHECKED_TABLES = ("", "episode")


def located_error(err: Exception, cls: type[Any], args: argparse.Namespace) -> Exception:
    """``err``, raised after the driver's config loaded (while its world was built or its episodes planned),
    naming the file and line that set the value it refuses, as `load_config` names those its loading
    refuses (`lmslam.config.located`); the ``[quick]`` table's line where a quick run took the value there."""
    if not isinstance(err, ConfigError):
        return err
    path = config_path(args)
    overrides = [key for key, _ in map(parse_override, args.set)]
    key = config_key(cls, err.key, CHECKED_TABLES)
    quick = read_toml(path).get("quick", {}) if args.quick else {}
    if key is not None and not given_by(key, overrides) and sets(quick, key):
        return _in_quick_table(ConfigError(key, err.why), path, key)
    return located(err, cls, path, overrides, CHECKED_TABLES)


def _dotted_keys(tables: Mapping[str, Any], prefix: str = "") -> set[str]:
    """Every leaf of nested ``tables`` as a dotted key."""
    out: set[str] = set()
    for key, value in tables.items():
        dotted = f"{prefix}{key}"
        out |= _dotted_keys(value, f"{dotted}.") if isinstance(value, Mapping) else {dotted}
    return out

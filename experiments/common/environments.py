"""Which environments a driver runs in: the real indoor maps when the data folder has them, else the
procedural buildings; map YAMLs named relative to the data folder."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any


def real_maps_available() -> bool:
    """Whether the real indoor maps (Intel, FR079, FR101) are where the world loader looks."""
    from lmslam.paths import data_dir

    root = data_dir()
    return root is not None and (root / "maps").is_dir()


def resolve_environment(name: str) -> str:
    """What ``load_environment`` is given: a registry name as it is; a map YAML named relative to the data
    folder (e.g. ``maps/fr079/fr079_full.yaml``) made absolute there."""
    from lmslam.paths import data_dir

    root = data_dir()
    if name.lower().endswith((".yaml", ".yml")) and not Path(name).is_absolute() and root is not None:
        return str(root / name)
    return name


def check_world(config: Any, *environment_keys: str) -> None:
    """A ConfigError naming the key of ``config`` that names no environment (one name, or several), or a
    negative ``n_features``. Why here: the estimate said nothing of them, and a run stopped only once it
    loaded the world, naming no key (or not at all)."""
    from lmslam.errors import ConfigError, LmslamError
    from lmslam.world.registry import resolve

    for key in environment_keys:
        value = getattr(config, key)
        for name in [value] if isinstance(value, str) else value:
            try:
                resolve(name)
            except LmslamError as err:
                raise ConfigError(key, str(err)) from None
    n_features = getattr(config, "n_features", 0)
    if n_features < 0:
        raise ConfigError("n_features", f"must be >= 0 (0: the environment's default), got {n_features}")


def indoor_environments(real: Sequence[str], procedural: Sequence[str]) -> tuple[list[str], bool]:
    """The real maps when they are available, else the procedural office buildings; and which it is."""
    if real_maps_available():
        return list(real), True
    return list(procedural), False


def check_environments(record: Path, worlds: Iterable[tuple[str, int, int]]) -> None:
    """Stop (ConfigError) when one of ``worlds`` (name, world seed, feature count; 0 = the default) is not
    the environment the runs recorded in ``record`` (environments.json) were made in; else record it."""
    from lmslam.results import check_recorded_environments, environment_digests

    check_recorded_environments(record, environment_digests(worlds))

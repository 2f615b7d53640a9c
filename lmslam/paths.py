"""Where the toolkit finds data it does not ship: the real indoor maps live outside the repo."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

#: Environment variable naming the data folder (the one holding ``maps/``); the Makefile sets it to
#: ``../shared/data`` unless it is set already.
DATA_ENV = "LMSLAM_DATA"
#: Environment variable naming TOML files of one's own environment tables (separated by ``os.pathsep``),
#: read after the shipped ``data/environments.toml``: a map of one's own gets a name without editing the
#: repository.
ENVIRONMENTS_ENV = "LMSLAM_ENVIRONMENTS"


def data_candidates() -> list[tuple[Path, str]]:
    """The folders ``data_dir`` tries, in order, each with where it comes from (for error messages)."""
    candidates = [(Path(os.environ[DATA_ENV]), f"${DATA_ENV}")] if os.environ.get(DATA_ENV) else []
    return [*candidates, (Path.cwd().parent / "shared" / "data", "the default")]


def data_dir(override: str | Path | None = None) -> Path | None:
    """The external data folder: an explicit path, else ``$LMSLAM_DATA``, else ``../shared/data`` beside
    the working directory; ``None`` when none exists (callers fall back to procedural worlds)."""
    if override is not None:
        return Path(override)
    found = next(((path, where) for path, where in data_candidates() if path.is_dir()), None)
    named = os.environ.get(DATA_ENV)
    if found is not None and named and not Path(named).is_dir():  # a typo must not read other maps unsaid
        from lmslam.errors import LmslamWarning

        why = f"${DATA_ENV} names {named}, which is not a folder: reading {found[0]} ({found[1]}) instead"
        warnings.warn(why, LmslamWarning, stacklevel=1)  # one place: said once per process
    return found[0] if found is not None else None


def repo_data() -> Path:
    """The ``data/`` folder shipped with the package source (environment registry, tuned parameters)."""
    return Path(__file__).resolve().parent.parent / "data"


def own_registries() -> tuple[Path, ...]:
    """The files ``$LMSLAM_ENVIRONMENTS`` names, in its order (none when it is unset or empty)."""
    value = os.environ.get(ENVIRONMENTS_ENV, "")
    return tuple(Path(part) for part in value.split(os.pathsep) if part)

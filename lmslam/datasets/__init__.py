"""Landmark SLAM data sets: one in-memory form (``LandmarkDataset``) and strict readers for ISAM text, g2o
2-D and gtsam ``.graph`` files, whose errors name file and line."""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from pathlib import Path

from lmslam.datasets.g2o import read_g2o, write_g2o
from lmslam.datasets.graph import read_graph
from lmslam.datasets.isam import read_isam
from lmslam.datasets.types import LandmarkDataset
from lmslam.datasets.victoria_park import victoria_park
from lmslam.errors import DataFormatError, MissingDataError

#: Readers by file extension.
READERS: dict[str, Callable[[str | Path], LandmarkDataset]] = {
    ".txt": read_isam,
    ".g2o": read_g2o,
    ".graph": read_graph,
}
#: Tags that make a ``.txt`` file g2o text, as gtsam names some of its g2o examples (pose2example.txt; its
#: 3-D ones, which the g2o reader refuses with a hint).
G2O_TAGS = frozenset({"VERTEX_SE2", "EDGE_SE2", "VERTEX_XY", "EDGE_SE2_XY", "FIX", "VERTEX_SE3:QUAT",
                      "EDGE_SE3:QUAT"})  # fmt: skip
#: Data sets known by name (the CLI's ``replay victoria-park``).
NAMED: dict[str, Callable[[], LandmarkDataset]] = {"victoria-park": victoria_park}


def _first_tag(path: Path) -> str | None:
    with path.open(encoding="utf-8-sig", errors="replace") as lines:
        for line in lines:
            parts = line.split()
            if parts and not parts[0].startswith("#"):
                return parts[0]
    return None


def gtsam_example(name: str) -> Path | None:
    """The example data file ``name`` that the gtsam wheel ships (``example.graph``, ``pose2example.txt``,
    ``w10000.graph``, in its ``Data`` folder), found without importing gtsam; None if there is none."""
    spec = importlib.util.find_spec("gtsam")
    folders = (spec.submodule_search_locations or []) if spec is not None else []
    return next((p for p in (Path(f) / "Data" / name for f in folders) if p.is_file()), None)


def load_dataset(path: str | Path) -> LandmarkDataset:
    """Load a data set by file (``.txt`` = ISAM, or g2o when its first tag is one of g2o's; ``.g2o`` = g2o
    2-D; ``.graph`` = gtsam's), by a name in :data:`NAMED`, or by the file name of one of gtsam's examples
    (`gtsam_example`) where no such file is in the current folder."""
    if isinstance(path, str) and path in NAMED:
        return NAMED[path]()
    path = Path(path)
    if not path.is_file() and path.name == str(path):
        path = gtsam_example(path.name) or path
    if path.is_dir():
        raise MissingDataError(f"{path}: a folder, not a data file")
    if not path.is_file():
        names = ", ".join(NAMED)
        raise MissingDataError(f"{path}: no such data file (named data sets: {names}; or the file name of "
                               "one of gtsam's examples, as example.graph)")  # fmt: skip
    reader = READERS.get(path.suffix.lower())
    if reader is read_isam and _first_tag(path) in G2O_TAGS:
        reader = read_g2o
    if reader is None:
        kinds = ", ".join(f"{ext} ({fn.__name__})" for ext, fn in READERS.items())
        raise DataFormatError(path, None, f"unknown data set format {path.suffix!r}: expected {kinds}")
    return reader(path)


__all__ = [
    "NAMED",
    "READERS",
    "LandmarkDataset",
    "gtsam_example",
    "load_dataset",
    "read_g2o",
    "read_graph",
    "read_isam",
    "victoria_park",
    "write_g2o",
]

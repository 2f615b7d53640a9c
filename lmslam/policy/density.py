"""The *Density* baseline: a hand-tuned heuristic in the sense of Kleiner et al. (2006), as the paper's
Sec. V-B describes it.

From the simulated laser scan it estimates, by kernel density estimation, how dense the obstacles are to
the left and to the right of the robot; likewise it estimates the density of the markers already deployed
(their estimated positions relative to the robot). It drops a marker where obstacles are dense on *both*
sides (a narrow passage: corridor or doorway, where a marker will be passed again and seen) and markers are
sparse.

Obstacle density on one side: the Gaussian-kernel density of the beam end points at the robot, averaged
over the side's beams, ``rho = mean_i exp(-r_i^2 / (2 h^2))`` with ``r_i`` the beam ranges; beams that hit
nothing report the laser's maximum range (metres beyond ``h``) and add next to nothing, so open space scores
low. ``rho`` lies in [0, 1] (1 = walls touching the
robot on that side). Marker density: ``sum_j exp(-|o_j|^2 / (2 h_m^2))`` over the deployed markers'
offsets, i.e. roughly the number of markers within ``h_m``.

Its parameters were hand-tuned per scenario in the paper; ``experiments/tune_density.py`` does that by grid
search and writes ``data/density_tuned.toml``, which ``DensityPolicy.for_environment`` reads by scenario
name. Scenarios not in that file get the ``[default]`` table of the file, or, without one, the defaults
of ``DensityParams``. The file records the numbers revision (`lmslam.results.NUMBERS_REVISION`) it was tuned
at: a model change makes other values best, and `lmslam simulate` notes a file tuned on an older model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lmslam.config import check_number, from_dict, read_toml
from lmslam.errors import ConfigError
from lmslam.paths import repo_data
from lmslam.sim.interfaces import DecisionState, EpisodeInfo

#: The tuned parameters, one table per scenario name.
TUNED_FILE = "density_tuned.toml"
#: Its top-level key holding the numbers revision it was tuned at.
REVISION_KEY = "numbers_revision"


@dataclass(frozen=True)
class DensityParams:
    """Parameters of the density heuristic."""

    obstacle_bandwidth: float = 1.0  # m, kernel width h for the laser end points
    obstacle_threshold: float = 0.3  # drop only where both sides' density reaches this, in [0, 1]
    marker_bandwidth: float = 4.0  # m, kernel width h_m for the deployed markers
    marker_threshold: float = 0.5  # drop only where the marker density is at most this (~ markers within h_m)
    side_min_deg: float = 30.0  # a beam is "left" at bearings in [side_min, side_max] degrees, "right"
    side_max_deg: float = 150.0  #   at the mirrored bearings

    def __post_init__(self) -> None:
        for key in ("obstacle_bandwidth", "marker_bandwidth"):
            check_number(f"density.{key}", getattr(self, key), above=0.0)
        if not 0.0 <= self.obstacle_threshold <= 1.0:
            why = f"must be in [0, 1], got {self.obstacle_threshold}"
            raise ConfigError("density.obstacle_threshold", why)
        if not self.marker_threshold >= 0:
            raise ConfigError("density.marker_threshold", f"must be >= 0, got {self.marker_threshold}")
        if not 0.0 <= self.side_min_deg < self.side_max_deg <= 180.0:
            raise ConfigError("density.side_min_deg", "need 0 <= side_min_deg < side_max_deg <= 180")


def obstacle_density(ranges: np.ndarray, angles: np.ndarray, params: DensityParams) -> tuple[float, float]:
    """(left, right) obstacle density of one scan; a side without beams has density 0."""
    angles = np.asarray(angles, dtype=float)
    kernel = np.exp(-0.5 * (np.asarray(ranges, dtype=float) / params.obstacle_bandwidth) ** 2)
    lo, hi = math.radians(params.side_min_deg), math.radians(params.side_max_deg)
    left = (angles >= lo) & (angles <= hi)
    right = (angles <= -lo) & (angles >= -hi)
    return (
        float(kernel[left].mean()) if left.any() else 0.0,
        float(kernel[right].mean()) if right.any() else 0.0,
    )


def marker_density(offsets: np.ndarray | None, params: DensityParams) -> float:
    """Kernel density of the deployed markers at the robot (0 when none is deployed)."""
    if offsets is None or len(offsets) == 0:
        return 0.0
    d2 = np.sum(np.asarray(offsets, dtype=float).reshape(-1, 2) ** 2, axis=1)
    return float(np.exp(-0.5 * d2 / params.marker_bandwidth**2).sum())


def load_tuned(scenario: str, path: str | Path | None = None) -> DensityParams:
    """Tuned parameters for ``scenario`` from ``data/density_tuned.toml``: its table, else the file's
    ``[default]`` table, else ``DensityParams()`` (also when the file does not exist)."""
    path = _tuned_file(path)
    if not path.is_file():
        return DensityParams()
    tables = scenario_tables(read_toml(path))
    table = tables.get(scenario, tables.get("default", {}))
    if not isinstance(table, dict):
        raise ConfigError(f"{path}:{scenario}", "expected a table of density parameters")
    return from_dict(DensityParams, table, prefix=scenario)


def is_tuned(scenario: str, path: str | Path | None = None) -> bool:
    """Whether ``data/density_tuned.toml`` has a table of its own for ``scenario`` (else: ``[default]``)."""
    path = _tuned_file(path)
    return path.is_file() and scenario in scenario_tables(read_toml(path))


def tuned_revision(path: str | Path | None = None) -> int | None:
    """The numbers revision ``data/density_tuned.toml`` was tuned at (None: no file, or one that predates
    the record)."""
    path = _tuned_file(path)
    if not path.is_file():
        return None
    revision = read_toml(path).get(REVISION_KEY)
    if revision is not None and (isinstance(revision, bool) or not isinstance(revision, int)):
        raise ConfigError(f"{path}:{REVISION_KEY}", f"expected an integer, got {revision!r}")
    return revision


def scenario_tables(data: dict[str, object]) -> dict[str, object]:
    """The scenario tables of a tuned file's contents (its top-level revision key is not a scenario)."""
    return {k: v for k, v in data.items() if k != REVISION_KEY}


def _tuned_file(path: str | Path | None) -> Path:
    return Path(path) if path is not None else repo_data() / TUNED_FILE


class DensityPolicy:
    """Drop where obstacles are dense on both sides and deployed markers are sparse. Picklable."""

    name = "density"
    needs_scan = True
    needs_pose_cov = False

    def __init__(self, params: DensityParams | None = None) -> None:
        self.params = params or DensityParams()

    @classmethod
    def for_environment(cls, scenario: str) -> DensityPolicy:
        """The heuristic with the parameters tuned for ``scenario`` (see ``load_tuned``)."""
        return cls(load_tuned(scenario))

    def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
        """Stateless between decisions."""

    def scores(self, state: DecisionState) -> tuple[float, float, float]:
        """(left obstacle density, right obstacle density, marker density) at this decision point."""
        if state.scan_ranges is None or state.scan_angles is None:
            raise ConfigError("policy", "the density policy needs the laser scan (the episode gave none)")
        left, right = obstacle_density(state.scan_ranges, state.scan_angles, self.params)
        return left, right, marker_density(state.marker_offsets, self.params)

    def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
        left, right, markers = self.scores(state)
        p = self.params
        return min(left, right) >= p.obstacle_threshold and markers <= p.marker_threshold


def density_policy(scenario: str = "default") -> DensityPolicy:
    """Registry factory (``make_policy("density", scenario=...)``): tuned for ``scenario``."""
    return DensityPolicy.for_environment(scenario)

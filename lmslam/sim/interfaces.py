"""What an episode shows a deployment policy, and what a policy must answer.

A policy is asked ``drop or keep`` at every decision point of an episode. It sees the paper's four state
features (Sec. IV-C) and, for heuristics that need more (the density heuristic's laser scan, the
uncertainty heuristic's pose covariance), the extra fields below. Policies are plain picklable objects so
episodes can run in worker processes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from lmslam.errors import ConfigError
from lmslam.plugins import class_spec


@dataclass(frozen=True)
class DecisionState:
    """The robot's situation at one decision point."""

    battery: float  # remaining battery life time, percent in [0, 100]
    markers_left: int  # artificial landmarks still on board
    nearest_marker_m: float  # estimated distance to the closest deployed marker; inf when none deployed
    place: int  # lmslam.world.types.Place value at the robot's true position; -1 when not available
    step: int  # index of this decision point in the episode (0, 1, ...)
    # Extras for heuristics; the learned policy ignores them.
    scan_ranges: np.ndarray | None = None  # simulated laser ranges (beams,), max range where nothing hit
    scan_angles: np.ndarray | None = None  # beam bearings in the robot frame (beams,)
    marker_offsets: np.ndarray | None = None  # (k, 2) deployed markers' estimates in the robot frame
    pose_cov: np.ndarray | None = None  # (3, 3) marginal covariance of the current pose estimate


@dataclass(frozen=True)
class EpisodeInfo:
    """Told to a policy at the start of an episode, so time-based baselines can plan."""

    markers: int  # k, markers on board at the start
    expected_decisions: int  # expected number of decision points until the battery is empty


@runtime_checkable
class Policy(Protocol):
    """A deployment policy: ``reset`` once per episode, then ``act`` at every decision point."""

    name: str

    def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None: ...

    def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
        """True to drop a marker here (only asked while ``state.markers_left > 0``)."""
        ...


def check_policy(obj: object, made_by: str = "") -> None:
    """A ConfigError naming ``policy`` unless ``obj`` has what the episode loop calls (``made_by``: the
    policy name or spec it was made from)."""
    if not isinstance(obj, Policy):
        spec = class_spec(obj)
        what = f"{made_by} made a {spec}, which" if made_by and spec not in made_by else made_by or spec
        lacks = " and ".join(n for n in ("name", "reset", "act") if not hasattr(obj, n))
        raise ConfigError("policy", f"{what} is not a policy: it needs a name and the methods "
                          f"reset(info, rng) and act(state, rng), and has no {lacks}")  # fmt: skip


#: Columns of ``EpisodeResult.decisions``.
DECISION_COLUMNS = ("battery", "markers_left", "nearest_marker_m", "place", "drop")


@dataclass
class EpisodeResult:
    """Everything one episode produced. Arrays are small, so results travel between processes cheaply."""

    seed: int
    environment: str
    policy: str
    failed: bool  # True when SLAM raised (e.g. gtsam's IndeterminantLinearSystem); metrics are then NaN
    reason: str  # why it failed, "" otherwise
    E: float  # Eq. 9, wrong feature correspondences
    E_unrecognised: float  # part of E: features seen again and taken for new (association_error_parts)
    trans_err: float  # mean relative translational error over pose-pair relations, metres
    rot_err: float  # mean relative rotational error, radians
    ate: float  # absolute trajectory error after SE(2) alignment, metres (RMSE)
    markers_dropped: int
    marker_returns: int  # a marker back in view after the robot had left it (metrics.marker_returns)
    steps: int  # motion steps (SLAM poses)
    distance_m: float  # metres travelled
    observations: int  # ambiguous-feature observations made
    # of those, the ones the association paired with a feature or made a new one of: the rest it left out as
    # ambiguous, which E does not count (an association that pairs nothing would score E = 0)
    observations_used: int
    wall_s: float
    decisions: np.ndarray  # (d, 5) float, columns DECISION_COLUMNS, one row per decision point
    true_path: np.ndarray  # (T, 3) x, y, theta
    odom_path: np.ndarray  # (T, 3) dead reckoning
    est_path: np.ndarray  # (T, 3) final SLAM estimate
    features_true: np.ndarray  # (n, 2)
    features_est: np.ndarray  # (q, 2) estimated map features
    markers_true: np.ndarray  # (j, 2) where deployed markers lie
    markers_est: np.ndarray  # (j, 2) their estimates
    timings: dict  # seconds per phase (slam update, association, ...)
    # (d,) the part of E made after each decision point, what that decision could still change
    # (metrics.association_error_steps); None where the producer cannot tell, or the episode failed
    E_to_go: np.ndarray | None = None
    # (K, 2) pose index pairs of the loop closures given to the SLAM besides the markers' (simulated place
    # recognition's, a replayed data set's; all of them, also where the SLAM failed before some), for plots
    loop_pose: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    loop_false: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # (K,) simulated aliasing's

    @property
    def loop_closures(self) -> int:
        return len(self.loop_pose)

    @property
    def false_loop_closures(self) -> int:
        return int(np.count_nonzero(self.loop_false))

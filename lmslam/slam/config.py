"""Hyperparameters of the SLAM front end and the iSAM2 back end (one frozen dataclass, loadable from TOML)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from lmslam.association import method
from lmslam.config import NEUTRAL_DEFAULT, check_number
from lmslam.errors import ConfigError
from lmslam.plugins import is_spec


@dataclass(frozen=True)
class SlamConfig:
    """How the front end associates and when it creates features; how iSAM2 relinearizes.

    Association: ``"gt"`` uses the true ids given to ``step`` (one estimated feature per true id); any other
    name is looked up by ``lmslam.association.method``: ``"nn"``, ``"jcbb"``, one a user registered, or an
    import spec ``"package.module:function"`` (which worker processes find by themselves).

    New-feature rule (two gates): an observation the association leaves unpaired becomes a new feature only
    if it lies outside the *ambiguity gate* of every candidate, the chi2_2(``new_feature_confidence``) region
    of its innovation; inside it the observation is neither paired nor made new (it is dropped, est id -1),
    because an observation that is plausibly an existing feature would, as a new one, split that feature.
    """

    association: str = "nn"
    #: Pairing gate of the association method, chi2_2(confidence) on nu^T (C_jj + R)^-1 nu.
    confidence: float = 0.95
    #: Ambiguity gate of the new-feature rule; must be >= confidence (equal turns the rule off).
    new_feature_confidence: float = 0.999
    #: Rival test: a pairing stands only if every other candidate of the observation, and every other
    #: observation of the candidate, inside the ambiguity gate has a NIS at least this much larger
    #: (0: plain association; inf: the pairing must be the only one inside the ambiguity gate).
    pairing_margin: float = 0.0
    #: The local map (a robocentric EKF between iSAM2 queries, `lmslam.slam.local_map`) is rebuilt from
    #: iSAM2 at least every this many scans ... A rebuild brings back iSAM2's smoothed, relinearised
    #: estimates; the covariance stays about as honest between rebuilds. Measured (bench/bench_episode.py, 10
    #: Manhattan runs with the true associations): 4.6 % of the poses beyond chi2_3(0.999) at 50, 0.4 % at 1,
    #: which costs about 4x the CPU time per episode (one iSAM2 update and joint marginal per scan). E does
    #: not fall significantly at 1 (100 Manhattan runs, root seed 4242, paired: Never 3.48 -> 3.29, p 0.33;
    #: Uncertainty 2.96 -> 2.88, p 0.64) and the median episode takes 2.1x as long.
    local_map_scans: int = 50
    #: ... and as soon as its updates have moved the pose estimate this far since the rebuild (the sum over
    #: scans of each update's largest pose correction, in m or rad, as iSAM2's relinearize_threshold): the
    #: filter has moved far from iSAM2's smoothed estimate. inf: by scan count alone. Measured as above: 0.3
    #: leaves 0.7 % of the poses beyond chi2_3(0.999), at about twice the CPU time.
    local_map_drift: float = field(default=math.inf, metadata=NEUTRAL_DEFAULT)
    #: ... over the landmarks within this multiple of the longest range observed so far.
    local_map_scale: float = 2.5
    #: Variance scale of the odometry noise per component (dx, dy, dtheta): every odometry covariance given to
    #: ``step`` becomes D cov D with D = diag(sqrt(scale)). 1 trusts the caller's model; data sets often state
    #: their odometry noise too small, and an over-confident pose prior makes gated association fail
    #: (`lmslam.slam.replay.calibrate_odometry` estimates the scale from a ground-truth replay).
    odometry_noise_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    #: Candidate pre-selection: a feature is a candidate only if its innovation could lie inside the ambiguity
    #: gate under a conservative covariance bound (2 (S_obs + S_feature), cached feature marginals); this
    #: factor widens that bound further against staleness of the cached positions and covariances.
    candidate_slack: float = 1.0
    #: Scans between refreshes of the spatial index from the back end's estimates (features far from the robot
    #: drift when loops close elsewhere; candidates are refreshed at every scan they take part in).
    index_refresh_scans: int = 50
    #: iSAM2: relinearize a variable when its delta exceeds this (tangent-space max norm) ...
    relinearize_threshold: float = 0.1
    #: ... checking only every this many updates (the iterations below relinearize whenever needed).
    relinearize_skip: int = 10
    #: iSAM2 step: "dogleg" (a trust region) or "gauss-newton". One Gauss-Newton step from poses drifted by
    #: dead reckoning, closed by a loop, can overshoot and diverge (measured on a manhattan episode with true
    #: associations: the estimate ended 34.7 m off where odometry was never more than 3.7 m off, at a graph
    #: error of 6.0e6 against 244.7 for batch Levenberg-Marquardt); dogleg does not.
    optimizer: Literal["dogleg", "gauss-newton"] = "dogleg"
    #: After each update, iSAM2 iterates with forced relinearization while some variable's step exceeds
    #: ``relinearize_threshold`` (a loop closure moved it), at most this many times (0: iSAM2's single
    #: step per update, which left the manhattan estimate far from the optimum after loop closures).
    max_iterations: int = 10
    #: iSAM2 elimination: "QR" survives the ill-conditioning of long pose chains without loop closures (a
    #: lost robot), where "CHOLESKY" reports an indeterminant system.
    factorization: Literal["QR", "CHOLESKY"] = "QR"
    #: iSAM2 wildfire threshold: back-substitution stops where the solution changes less.
    wildfire_threshold: float = 0.001
    #: M-estimator on the feature observations in iSAM2 ("none": Gaussian; "huber", "cauchy"), with its
    #: scale in standard deviations of the observation. Markers stay Gaussian: their identity is known, so
    #: a robust kernel lets a marker's loop closure win against features that were associated wrongly,
    #: which a Gaussian graph averages in. Measured at numbers revision 1 (REPORT.md's robust back end
    #: section has the current numbers) on the Fig. 3 driver's 200 manhattan seeds with NN ("cauchy", 1.0
    #: against "none"): every deploying approach's translational error fell (ours 0.190 ->
    #: 0.173 m, paired p 0.001; Density 0.202 -> 0.175), Never's did not (0.181 -> 0.184), so ours is then
    #: below Never in all three errors (paired p < 0.001); E moved within the noise (ours 2.93 -> 2.72,
    #: p 0.14). Huber 1.345 changed little (100 seeds). In fr079-a (100 seeds, NN) E relative to Never fell
    #: from 0.67-0.75 to 0.59-0.61 for Always, Equidistant and Density, Never's own E rising 5.57 -> 6.30
    #: (p 0.27); the Victoria Park replay without markers went from E 100 to 68, its heading noise
    #: calibrated under the kernel (x14.6; under the Gaussian replay's x9.7 it rises to 186, so a robust
    #: kernel needs an odometry model as loose as its own estimate shows). The scale matters: at 2.5
    #: the replay stays at 101 (Huber 1.345: 101) and on manhattan ours' translational error (0.177) is no
    #: longer below Never's (0.179). The episodes cost about the same (median wall time per episode in the
    #: robust-back-end experiment, Cauchy / Gaussian: 1.09 in fr079-a, 0.95 on manhattan).
    #: ``experiments/robust_backend.py`` repeats the comparison on fresh seeds.
    #: A data set's loop closures are under the same kernel (place recognition can be wrong too): on a
    #: simulated square (`tests/slam/test_replay.py`) one false closure moved the path by 6.9 m (median)
    #: without, 0.22 m with Cauchy 1.0, but a true closure after drift of many sigmas is then only partly
    #: pulled in (0.09 m without, 0.25 m with).
    #: Off by default: the other experiments' results were computed without.
    robust_kernel: Literal["none", "huber", "cauchy"] = field(default="none", metadata=NEUTRAL_DEFAULT)
    robust_scale: float = field(default=1.0, metadata=NEUTRAL_DEFAULT)

    def __post_init__(self) -> None:
        if not isinstance(self.association, str) or not self.association:
            raise ConfigError("association", f"must be a method name, got {self.association!r}")
        if not is_spec(self.association):  # a name is known now; a spec is imported where it runs
            method(self.association)
        for key in ("confidence", "new_feature_confidence"):
            value = getattr(self, key)
            if not 0.0 < value < 1.0:
                raise ConfigError(key, f"must be in (0, 1), got {value}")
        if self.new_feature_confidence < self.confidence:
            raise ConfigError(
                "new_feature_confidence",
                f"must be >= confidence ({self.confidence}), got {self.new_feature_confidence}",
            )
        if not self.pairing_margin >= 0.0:
            raise ConfigError("pairing_margin", f"must be >= 0, got {self.pairing_margin}")
        if self.local_map_scans < 1:
            raise ConfigError("local_map_scans", f"must be >= 1, got {self.local_map_scans}")
        if not self.local_map_drift > 0.0:
            raise ConfigError("local_map_drift", f"must be > 0 (inf: off), got {self.local_map_drift}")
        check_number("local_map_scale", self.local_map_scale, above=0.0)
        scale = self.odometry_noise_scale
        if len(scale) != 3 or not all(v > 0.0 and math.isfinite(v) for v in scale):
            raise ConfigError("odometry_noise_scale", f"must be 3 finite numbers > 0, got {scale}")
        check_number("candidate_slack", self.candidate_slack, at_least=1.0)
        if self.index_refresh_scans < 1:
            raise ConfigError("index_refresh_scans", f"must be >= 1, got {self.index_refresh_scans}")
        check_number("relinearize_threshold", self.relinearize_threshold, above=0.0)
        if self.relinearize_skip < 1:
            raise ConfigError("relinearize_skip", f"must be >= 1, got {self.relinearize_skip}")
        if self.optimizer not in ("dogleg", "gauss-newton"):
            raise ConfigError("optimizer", f"must be 'dogleg' or 'gauss-newton', got {self.optimizer!r}")
        if self.max_iterations < 0:
            raise ConfigError("max_iterations", f"must be >= 0, got {self.max_iterations}")
        check_number("wildfire_threshold", self.wildfire_threshold, at_least=0.0)
        if self.robust_kernel not in ("none", "huber", "cauchy"):
            raise ConfigError(
                "robust_kernel", f"must be 'none', 'huber' or 'cauchy', got {self.robust_kernel!r}"
            )
        check_number("robust_scale", self.robust_scale, above=0.0)

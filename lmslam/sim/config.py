"""Configuration of the simulated robot: odometry noise, detector, laser, battery, markers and navigation.

Every value has a default that reproduces the paper's simulated robot (Sec. V): five markers, a
range-bearing detector with a 2 m circular field of view, a noisy odometer and random navigation tasks
until the battery is empty. Out-of-range values raise ``ConfigError`` naming the key, so a bad TOML file or
CLI override fails with one clear line.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lmslam.config import NEUTRAL_DEFAULT, check_number
from lmslam.errors import ConfigError

#: The most motion steps (SLAM poses) an episode may take: far beyond any experiment's (300 by default), and
#: still within memory and a day's compute, where a mistyped step length is not.
MAX_STEPS = 1e6


@dataclass(frozen=True)
class MotionNoise:
    """Odometry noise: zero-mean Gaussian on each body-frame step ``(dx, dy, dtheta)``, independent between
    steps, with variances that grow linearly with the step's translation ``d`` and rotation ``|dtheta|``::

        var(dx)     = along**2  * d + along_per_rad**2 * |dtheta| + floor_xy**2
        var(dy)     = across**2 * d + floor_xy**2
        var(dtheta) = rot_per_m**2 * d + rot_per_rad**2 * |dtheta| + floor_theta**2

    Variance linear in the motion makes the drift a random walk, so the drift over a path does not depend
    on ``SimConfig.step_length``. The sigmas are in units per square root of a metre (or radian): e.g.
    ``along = 0.05`` gives a 0.5 m standard deviation of along-track error after 100 m. The floors keep the
    covariance positive definite for steps without motion. The SLAM back end is told this covariance."""

    along: float = 0.05  # m / sqrt(m): along-track error per metre travelled
    across: float = 0.03  # m / sqrt(m): lateral error per metre travelled
    along_per_rad: float = 0.0  # m / sqrt(rad): along-track error per radian turned
    rot_per_m: float = 0.02  # rad / sqrt(m): heading drift per metre travelled
    rot_per_rad: float = 0.05  # rad / sqrt(rad): heading error per radian turned
    floor_xy: float = 1e-3  # m
    floor_theta: float = 1e-3  # rad

    def __post_init__(self) -> None:
        for name in ("along", "across", "along_per_rad", "rot_per_m", "rot_per_rad"):
            check_number(f"motion.{name}", getattr(self, name), at_least=0.0)
        check_number("motion.floor_xy", self.floor_xy, above=0.0)
        check_number("motion.floor_theta", self.floor_theta, above=0.0)


@dataclass(frozen=True)
class Detector:
    """Range-bearing landmark detector with a circular (360 degree) field of view of ``radius`` metres; it
    cannot see through walls. It perceives the ambiguous environment features (no identity) and the deployed
    markers (with identity), both with Gaussian range and bearing noise. Observations closer than
    ``min_range`` are dropped, and so are readings whose noisy range falls below it: the bearing of a landmark
    under the robot is undefined (a marker just dropped lies there)."""

    radius: float = 2.0  # m; the paper's experiments also use 1.0, 0.5 and 0.9 (real robot)
    range_sigma: float = 0.05  # m
    bearing_sigma: float = 0.05  # rad (about 2.9 degrees)
    min_range: float = 0.05  # m

    def __post_init__(self) -> None:
        check_number("detector.radius", self.radius, above=0.0)
        check_number("detector.range_sigma", self.range_sigma, above=0.0)
        check_number("detector.bearing_sigma", self.bearing_sigma, above=0.0)
        check_number("detector.min_range", self.min_range, above=0.0)
        if self.min_range >= self.radius:
            raise ConfigError("detector.min_range", f"must be below detector.radius ({self.radius})")


@dataclass(frozen=True)
class Laser:
    """Simulated laser range finder (deterministic ray casting on the occupancy map), computed only for
    policies that ask for it (the density heuristic). The default mimics the SICK S300 of the paper's real
    robot: a 270 degree field of view centred on the heading."""

    beams: int = 91
    fov_deg: float = 270.0
    max_range: float = 8.0  # m; beams that hit nothing report this

    def __post_init__(self) -> None:
        if self.beams < 1:
            raise ConfigError("laser.beams", f"must be >= 1, got {self.beams}")
        if not 0 < self.fov_deg <= 360:
            raise ConfigError("laser.fov_deg", f"must lie in (0, 360], got {self.fov_deg}")
        check_number("laser.max_range", self.max_range, above=0.0)


@dataclass(frozen=True)
class Battery:
    """The battery, in metres of straight travel: each step drains its translation plus
    ``turn_cost_m_per_rad`` per radian turned. The episode ends (Gymnasium ``terminated``) when it is empty;
    the remaining percentage is a state feature of the policy."""

    capacity_m: float = 150.0
    turn_cost_m_per_rad: float = 0.1

    def __post_init__(self) -> None:
        check_number("battery.capacity_m", self.capacity_m, above=0.0)
        check_number("battery.turn_cost_m_per_rad", self.turn_cost_m_per_rad, at_least=0.0)


@dataclass(frozen=True)
class Navigation:
    """Random navigation tasks: shortest paths on a planning grid of cells of about ``plan_resolution``
    metres (never finer than the map), keeping ``robot_radius`` from walls and preferring
    ``preferred_clearance`` (cells closer to a wall cost up to ``1 + clearance_weight`` per metre).
    Each goal is drawn uniformly among the places reachable within ``goal_radius_m`` of path cost (``inf``:
    anywhere on the map) and at least ``min_goal_distance`` away. The bound keeps the planning cost per
    step independent of the map size (a Dijkstra search covers the radius, not the map); 25 m spans most
    of the paper's environments."""

    plan_resolution: float = 0.25  # m
    robot_radius: float = 0.2  # m
    preferred_clearance: float = 0.6  # m
    clearance_weight: float = 2.0
    min_goal_distance: float = 2.0  # m
    goal_radius_m: float = 25.0  # m of path cost

    def __post_init__(self) -> None:
        check_number("navigation.plan_resolution", self.plan_resolution, above=0.0)
        check_number("navigation.robot_radius", self.robot_radius, above=0.0)
        check_number("navigation.preferred_clearance", self.preferred_clearance, above=0.0)
        check_number("navigation.clearance_weight", self.clearance_weight, at_least=0.0)
        check_number("navigation.min_goal_distance", self.min_goal_distance, at_least=0.0)
        if not self.goal_radius_m > self.min_goal_distance:
            raise ConfigError("navigation.goal_radius_m", "must exceed navigation.min_goal_distance")


@dataclass(frozen=True)
class LoopClosures:
    """Simulated place recognition (beyond the paper; off by default): a scan matcher that, back within
    ``radius_m`` of a place it passed at least ``min_gap_m`` of travel earlier, recognises it with
    ``probability`` per step and reports the relative pose of the two (true relative pose plus Gaussian
    body-frame noise of ``sigma``: x, y in m, heading in rad). The heading does not matter, as for a laser
    scan of 360 degrees. Why: to ask whether deploying markers still pays off on a robot that closes loops
    by itself.

    ``false_probability`` adds perceptual aliasing: at a step where it recognises nothing, the matcher takes
    the place for one passed at least ``min_gap_m`` earlier but farther than ``radius_m`` away, chosen at
    random, and reports a relative pose as a true match would look (within ``radius_m``, any heading) with
    the same confidence. It draws from a random stream of its own: the true recognitions stay those without
    it. Why: the paper's markers are uniquely identifiable, places are not."""

    probability: float = 0.0  # per step at a recognisable place; 0: no loop closures
    radius_m: float = 1.0
    min_gap_m: float = 10.0
    sigma: tuple[float, float, float] = (0.05, 0.05, 0.02)
    false_probability: float = field(default=0.0, metadata=NEUTRAL_DEFAULT)  # per step recognising nothing

    def __post_init__(self) -> None:
        for key in ("probability", "false_probability"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ConfigError(f"loop_closures.{key}", f"must be in [0, 1], got {getattr(self, key)!r}")
        if self.false_probability > 0.0 and self.probability == 0.0:
            raise ConfigError("loop_closures.false_probability", "is place recognition's error: it needs "
                              "loop_closures.probability > 0")  # fmt: skip
        check_number("loop_closures.radius_m", self.radius_m, above=0.0)
        check_number("loop_closures.min_gap_m", self.min_gap_m, above=0.0)
        if len(self.sigma) != 3:
            raise ConfigError("loop_closures.sigma", f"must be 3 numbers (x, y, heading), got {self.sigma!r}")
        for value in self.sigma:
            check_number("loop_closures.sigma", value, above=0.0)


@dataclass(frozen=True)
class SimConfig:
    """The simulated robot of the paper's Sec. V.

    The robot moves ``step_length`` metres per motion step (one SLAM pose each) and is asked drop/keep every
    ``decision_every_m`` metres travelled while it still carries markers (see ``lmslam.sim.episode`` for why
    this cadence)."""

    markers: int = 5  # k, artificial landmarks on board at the start
    step_length: float = 0.5  # m per motion step
    decision_every_m: float = 1.0  # m travelled between decision points
    motion: MotionNoise = field(default_factory=MotionNoise)
    detector: Detector = field(default_factory=Detector)
    laser: Laser = field(default_factory=Laser)
    battery: Battery = field(default_factory=Battery)
    navigation: Navigation = field(default_factory=Navigation)
    #: Which draw of the sensor noise (feature and marker measurements, place recognition) an episode seed
    #: gets: 0 its own, k > 0 an independent one with the route and odometry unchanged. Why: to tell whether
    #: a deployment that did well on one seed did so because of where its markers went (a gain that
    #: survives a new draw) or by luck (experiments/marker_benefit.py, its headroom section).
    sensor_draw: int = field(default=0, metadata=NEUTRAL_DEFAULT)
    loop_closures: LoopClosures = field(default_factory=LoopClosures, metadata=NEUTRAL_DEFAULT)

    def __post_init__(self) -> None:
        if self.markers < 0:
            raise ConfigError("markers", f"must be >= 0, got {self.markers}")
        draw = self.sensor_draw
        if isinstance(draw, bool) or not isinstance(draw, int) or draw < 0:
            raise ConfigError("sensor_draw", f"must be an integer >= 0, got {draw!r}")
        check_number("step_length", self.step_length, above=0.0)
        check_number("decision_every_m", self.decision_every_m, above=0.0)
        steps = self.battery.capacity_m / self.step_length
        if steps > MAX_STEPS:
            raise ConfigError("step_length", f"{self.step_length:g} m steps on a {self.battery.capacity_m:g} "
                              f"m battery make {steps:.3g} SLAM poses per episode, more than "
                              f"{MAX_STEPS:.0e}")  # fmt: skip

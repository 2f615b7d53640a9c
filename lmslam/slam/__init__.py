"""Landmark SLAM on gtsam's iSAM2 with unknown data association (the only package that builds gtsam factors).

``LandmarkSLAM`` is the incremental front end (one ``step`` per pose), ``replay`` runs it over a
``LandmarkDataset``; ``SlamConfig`` holds the hyperparameters; every gtsam failure surfaces as
``SlamFailure``.
"""

from lmslam.slam.backend import SlamFailure
from lmslam.slam.config import SlamConfig
from lmslam.slam.frontend import LandmarkSLAM, SlamEstimate, loop_closures_by_pose
from lmslam.slam.replay import MarkerObservations, ReplayResult, replay

__all__ = [
    "LandmarkSLAM",
    "MarkerObservations",
    "ReplayResult",
    "SlamConfig",
    "SlamEstimate",
    "SlamFailure",
    "loop_closures_by_pose",
    "replay",
]

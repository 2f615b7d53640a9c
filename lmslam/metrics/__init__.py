"""Evaluation metrics: the paper's data-association error E (Eq. 8-9) and its parts, pose errors (Table I),
the consistency of the pose covariance, and how often the deployed markers were seen again."""

from lmslam.metrics.association_error import (
    ErrorTally,
    association_error,
    association_error_after,
    association_error_parts,
    association_error_steps,
    wrong_associations,
)
from lmslam.metrics.markers import marker_returns, passes_around
from lmslam.metrics.pose_error import (
    RelativeError,
    align,
    ate,
    nees_summary,
    pose_errors,
    pose_nees,
    relation_errors,
    relations,
    relative_pose_error,
)

__all__ = [
    "ErrorTally",
    "RelativeError",
    "align",
    "association_error",
    "association_error_after",
    "association_error_parts",
    "association_error_steps",
    "ate",
    "marker_returns",
    "passes_around",
    "nees_summary",
    "pose_errors",
    "pose_nees",
    "relation_errors",
    "relations",
    "relative_pose_error",
    "wrong_associations",
]

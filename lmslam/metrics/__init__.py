"""Evaluation metrics: the paper's data-association error E (Eq. 8-9) and pose errors (Table I)."""

from lmslam.metrics.association_error import association_error, wrong_associations
from lmslam.metrics.pose_error import (
    RelativeError,
    align,
    ate,
    pose_errors,
    relation_errors,
    relations,
    relative_pose_error,
)

__all__ = [
    "RelativeError",
    "align",
    "association_error",
    "ate",
    "pose_errors",
    "relation_errors",
    "relations",
    "relative_pose_error",
    "wrong_associations",
]

"""Reader and writer for 2-D g2o files: a pose graph and point landmarks.

    VERTEX_SE2 id x y theta                 # a pose (its value is only an initial guess: not kept)
    EDGE_SE2 i j dx dy dtheta  I11 I12 I13 I22 I23 I33   # odometry, upper triangle of its information
    VERTEX_XY id x y                        # a landmark (initial guess, not kept)
    EDGE_SE2_XY i l x y  I11 I12 I22        # landmark l at robot-frame (x, y) from pose i, information
    FIX id                                  # accepted and ignored (the SLAM back end sets its own prior)

g2o stores information matrices: they are inverted to covariances, and the observation's x-y covariance
is carried to [range, bearing] with the measurement Jacobian (``J C J^T``). Poses and landmarks share one
id space, as in g2o. The poses are one trajectory in ascending id: the first EDGE_SE2 between two
consecutive poses is the odometry (one written backwards, as TORO-style files do, is inverted) and every
other EDGE_SE2 a loop closure (`lmslam.datasets._text.pose_graph`). The vertices may be left out (gtsam's
example files do): the edges then name the poses and landmarks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lmslam.datasets import _text
from lmslam.datasets.types import LandmarkDataset
from lmslam.errors import DataFormatError
from lmslam.files import atomic_write_text
from lmslam.geometry import from_range_bearing, range_bearing_jacobian, transform_points

_SCHEMA = {"VERTEX_SE2": 4, "EDGE_SE2": 11, "VERTEX_XY": 3, "EDGE_SE2_XY": 7}
#: Tags of other formats, and what to do about them.
_HINTS = {
    "ODOMETRY": "ISAM text, which the .txt reader takes",
    "LANDMARK": "ISAM text, which the .txt reader takes",
    "LANDMARK2": "a tag gtsam's readers skip (robot-frame x y, a square-root information, landmark ids of "
    "their own): write it as EDGE_SE2_XY with the information itself and ids apart from the poses'. In "
    "gtsam's victoriaPark_reduced_1k.g2o and cityTrees_reduced_1k.g2o the EDGE_SE2 matrices are "
    "square-root information too; gtsam's victoria_park.txt (ISAM text) is the whole Victoria Park run",
    "VERTEX2": "a TORO-style tag: name the file .graph, whose reader takes VERTEX2 and EDGE2 as gtsam's "
    "load2D does, or write VERTEX_SE2",
    "EDGE2": "a TORO-style tag: name the file .graph, whose reader takes VERTEX2 and EDGE2 as gtsam's "
    "load2D does, or write EDGE_SE2 (the information's upper triangle row by row)",
    "BR": "a bearing-range observation of gtsam's .graph files: name the file .graph",
    "VERTEX_SE3:QUAT": "a 3-D data set; lmslam replays 2-D (SE2) ones",
    "EDGE_SE3:QUAT": "a 3-D data set; lmslam replays 2-D (SE2) ones",
}


def read_g2o(path: str | Path) -> LandmarkDataset:
    """Read a 2-D g2o landmark data set; bad lines raise ``DataFormatError`` naming file:line."""
    path = Path(path)
    recs = _text.read_records(path, _SCHEMA, ignored=frozenset({"FIX"}), hints=_HINTS)
    vpose, edge, vxy, obs = (recs[t] for t in _SCHEMA)

    pose_vertices = _text.vertices(path, vpose, 3)
    lm_vertices = _text.vertices(path, vxy, 2, taken=pose_vertices)

    edge_ids = _text.ids(path, edge, slice(0, 2))
    step = _text.coordinates(path, edge, slice(2, 5))
    info = _text.upper_to_symmetric(_text.numbers(path, edge, slice(5, 11)), 3)
    step_cov = _text.covariances(path, edge.lines, info, "EDGE_SE2 information matrix", information=True)
    graph = _text.pose_graph(path, edge, edge_ids, step, step_cov, vertices=(vpose, pose_vertices))

    obs_ids = _text.ids(path, obs, slice(0, 2))
    xy = _text.coordinates(path, obs, slice(2, 4))
    obs_info = _text.upper_to_symmetric(_text.numbers(path, obs, slice(4, 7)), 2)
    if len(lm_vertices):
        _text.lookup(path, obs.lines, lm_vertices, obs_ids[:, 1], "EDGE_SE2_XY to unknown landmark {id}")
    else:  # no VERTEX_XY: the observations name the landmarks, in g2o's one id space with the poses
        clash = np.isin(obs_ids[:, 1], graph.pose_ids)
        if clash.any():
            k = int(np.argmax(clash))
            why = f"EDGE_SE2_XY landmark {obs_ids[k, 1]} has a pose's id (g2o has one id space for both)"
            raise DataFormatError(path, int(obs.lines[k]), why)
    cov_xy = _text.covariances(path, obs.lines, obs_info, "EDGE_SE2_XY information matrix", information=True)
    rb, jac = _text.xy_to_range_bearing(path, obs.lines, xy)
    cov = jac @ cov_xy @ jac.transpose(0, 2, 1)

    return _text.assemble(path, graph, obs, obs_ids[:, 0], obs_ids[:, 1], rb, cov)


def _rows(tag: str, *columns: np.ndarray) -> list[str]:
    block = np.column_stack(columns).tolist()
    return [" ".join([tag, *(repr(v) for v in row)]) for row in block]


def write_g2o(
    dataset: LandmarkDataset, path: str | Path, start: tuple[float, float, float] = (0.0, 0.0, 0.0)
) -> Path:
    """Write ``dataset`` as g2o so that :func:`read_g2o` gives it back (to round-off in the conversions).

    Vertex guesses are the dead-reckoning path from ``start`` and each landmark's first sighting.
    Raises ``ValueError`` when a pose id equals a landmark id, since g2o has a single id space.
    """
    path = Path(path)
    clash = np.intersect1d(dataset.pose_ids, dataset.landmark_ids)
    if len(clash):
        raise ValueError(f"write_g2o: ids {clash[:5].tolist()} are both pose and landmark ids")
    poses = dataset.dead_reckoning(start)
    xy_body = from_range_bearing(dataset.obs_z)
    lm, first = np.unique(dataset.obs_landmark, return_index=True)
    lm_xy = transform_points(poses[dataset.obs_pose[first]], xy_body[first])
    jac = range_bearing_jacobian(xy_body)
    obs_info = jac.transpose(0, 2, 1) @ np.linalg.inv(dataset.obs_cov) @ jac
    pid = dataset.pose_ids.astype(object)  # ints print without a trailing ".0"
    lines = [
        *_rows("VERTEX_SE2", pid, *poses.T),
        *_rows("VERTEX_XY", lm.astype(object), *lm_xy.T),
        *_rows(
            "EDGE_SE2",
            pid[:-1],
            pid[1:],
            *dataset.odometry.T,
            *_text.symmetric_to_upper(np.linalg.inv(dataset.odometry_cov)).T,
        ),
        *_rows(
            "EDGE_SE2",
            pid[dataset.loop_pose[:, 0]],
            pid[dataset.loop_pose[:, 1]],
            *dataset.loop_z.T,
            *_text.symmetric_to_upper(np.linalg.inv(dataset.loop_cov)).T,
        ),
        *_rows(
            "EDGE_SE2_XY",
            pid[dataset.obs_pose],
            dataset.obs_landmark.astype(object),
            *xy_body.T,
            *_text.symmetric_to_upper(obs_info).T,
        ),
    ]
    return atomic_write_text(path, "\n".join(lines) + "\n")

"""Reader for gtsam's ``.graph`` landmark files (``example.graph`` among gtsam's example data), read as
``gtsam.load2D`` reads them:

    VERTEX2 id x y theta                         # a pose (its value is only an initial guess: not kept)
    EDGE2 i j dx dy dtheta  v1 v2 v3 v4 v5 v6    # a step or a loop closure, its noise as load2D guesses it
    BR i l bearing range  bearing_sd range_sd    # landmark l seen from pose i

load2D's automatic noise format tells a covariance's layout by where its zeros are, and takes only diagonal
ones: ``v1 0 v3 v4 0 0`` is TORO's order (xx xy yy tt xt yt) and ``v1 0 0 v4 0 v6`` row order (xx xy xt yy
yt tt). Any other pattern load2D refuses, and so does this reader. Landmark ids are an id space of their
own (load2D keys them ``L(l)``). ``EQUIV i j`` lines (gtsam's w100.graph has them) are skipped, as load2D
skips them. The poses form one trajectory with loop closures, as in every reader here
(`lmslam.datasets._text.pose_graph`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lmslam.datasets import _text
from lmslam.datasets.types import LandmarkDataset
from lmslam.errors import DataFormatError
from lmslam.geometry import wrap_angle

_SCHEMA = {"VERTEX2": 4, "EDGE2": 11, "BR": 6}
#: Tags of other formats, and what to do about them.
_HINTS = {
    "VERTEX_SE2": "a g2o file, which the .g2o reader takes: name it .g2o",
    "EDGE_SE2": "a g2o file, which the .g2o reader takes: name it .g2o",
    "ODOMETRY": "ISAM text, which the .txt reader takes",
    "LANDMARK": "ISAM text, which the .txt reader takes",
    "VERTEX3": "a 3-D data set; lmslam replays 2-D (SE2) ones",
    "EDGE3": "a 3-D data set; lmslam replays 2-D (SE2) ones",
}
#: load2D's two diagonal layouts: where the x, y and heading variances sit among the six numbers.
_TORO_ORDER, _ROW_ORDER = [0, 2, 3], [0, 3, 5]


def _edge_covariances(path: Path, edge: _text.Records) -> np.ndarray:
    v = _text.numbers(path, edge, slice(5, 11))
    nonzero = v != 0.0
    toro = (nonzero == [True, False, True, True, False, False]).all(axis=1)
    row = (nonzero == [True, False, False, True, False, True]).all(axis=1)
    bad = ~(toro | row)
    if bad.any():
        k = int(np.argmax(bad))
        raise DataFormatError(
            path,
            int(edge.lines[k]),
            f"EDGE2 noise {' '.join(edge.fields[k, 5:11])} is in neither of gtsam load2D's layouts: a "
            "diagonal covariance written v1 0 v3 v4 0 0 (TORO's order) or v1 0 0 v4 0 v6 (row order)",
        )
    variances = np.where(toro[:, None], v[:, _TORO_ORDER], v[:, _ROW_ORDER])
    cov = variances[:, :, None] * np.eye(3)
    return _text.covariances(path, edge.lines, cov, "EDGE2 covariance", information=False)


def read_graph(path: str | Path) -> LandmarkDataset:
    """Read a gtsam ``.graph`` landmark data set; bad lines raise ``DataFormatError`` naming file:line."""
    path = Path(path)
    recs = _text.read_records(path, _SCHEMA, ignored=frozenset({"EQUIV"}), hints=_HINTS)
    vertex, edge, obs = (recs[t] for t in _SCHEMA)
    pose_vertices = _text.vertices(path, vertex, 3)
    edge_ids = _text.ids(path, edge, slice(0, 2))
    step = _text.coordinates(path, edge, slice(2, 5))
    step_cov = _edge_covariances(path, edge)
    graph = _text.pose_graph(path, edge, edge_ids, step, step_cov, vertices=(vertex, pose_vertices))

    obs_ids = _text.ids(path, obs, slice(0, 2))
    bearing_range = _text.coordinates(path, obs, slice(2, 4))
    sd = _text.coordinates(path, obs, slice(4, 6))
    range_ = bearing_range[:, 1]
    _text.refuse_first(path, obs.lines, ~(range_ >= 1.0 / _text.MAX_MAGNITUDE),
                       lambda k: f"BR range {range_[k]:.3g} m: a range must be at least "
                                 f"{1.0 / _text.MAX_MAGNITUDE:g} m")  # fmt: skip
    _text.refuse_first(path, obs.lines, sd.min(axis=1) <= 0.0,
                       lambda k: "BR standard deviations must be positive")  # fmt: skip
    z = np.column_stack([range_, wrap_angle(bearing_range[:, 0])])
    cov = (sd[:, ::-1] ** 2)[:, :, None] * np.eye(2)  # [range, bearing] order
    cov = _text.covariances(path, obs.lines, cov, "BR covariance", information=False)
    return _text.assemble(path, graph, obs, obs_ids[:, 0], obs_ids[:, 1], z, cov)

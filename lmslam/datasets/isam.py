"""Reader for gtsam's ISAM-style landmark text (Victoria Park as shipped with gtsam), read as ``gtsam.load2D``
reads its ODOMETRY and LANDMARK lines. Not iSAM's own EDGE2 files (square-root information), which are
refused by their line; a ``.txt`` of g2o lines goes to the g2o reader (`lmslam.datasets.load_dataset`),
and the BR lines of gtsam's ``.graph`` files to that reader.

    ODOMETRY i j dx dy dtheta  c11 c12 c13 c22 c23 c33   # body-frame step, upper triangle of its covariance
    LANDMARK i l x y           c11 c12 c22               # landmark l seen at robot-frame (x, y) from pose i

ODOMETRY lines between poses that are not consecutive are loop closures, as load2D's between factors
(see `lmslam.datasets._text.pose_graph`).

Both matrices are read as covariances, as ``load2D`` does (its automatic noise format picks "COV" for
these files: row-major upper triangles, giving Victoria Park odometry sigmas (0.01, 0.002, 0.002)).

The LANDMARK matrix is an x-y covariance, but ``load2D`` does not propagate it: when it is isotropic
(``|c11 - c22| < 1e-4``) it takes range sigma ``sqrt(c11)`` and bearing sigma ``sqrt(c11 / 10)``
(its comment: "assume it describes the uncertainty at a range of 10m"), i.e. 0.632 m and 0.2 rad for
Victoria Park's 0.4. That rule is replicated exactly (with ``c12 == 0`` also required, since load2D would
silently drop it). For any other matrix ``load2D`` falls back to unit sigmas; here the x-y covariance is
instead carried to range-bearing with the measurement Jacobian (``J C J^T``), a deliberate departure.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lmslam.datasets import _text
from lmslam.datasets.types import LandmarkDataset

#: Tags of other formats, and what to do about them.
_HINTS = {
    "VERTEX_SE2": "a g2o file, which the .g2o reader takes: name it .g2o",
    "EDGE_SE2": "a g2o file, which the .g2o reader takes: name it .g2o",
    "EDGE2": "iSAM's own format, whose matrices are square-root information: convert it to ODOMETRY lines "
    "with covariances, or to g2o",
    "BR": "a bearing-range observation of gtsam's .graph files: name the file .graph",
    "VERTEX2": "a TORO-style tag: name the file .graph, whose reader takes VERTEX2 and EDGE2 as gtsam's "
    "load2D does",
}
#: load2D's tolerance for calling a LANDMARK covariance isotropic.
ISOTROPIC_TOL = 1e-4
#: load2D's assumed reference range: bearing variance = x-y variance / 10.
LOAD2D_BEARING_DIVISOR = 10.0


def read_isam(path: str | Path) -> LandmarkDataset:
    """Read an ISAM-format landmark data set; bad lines raise ``DataFormatError`` naming file:line."""
    path = Path(path)
    recs = _text.read_records(path, {"ODOMETRY": 11, "LANDMARK": 7}, hints=_HINTS)
    odo, obs = recs["ODOMETRY"], recs["LANDMARK"]

    odo_ids = _text.ids(path, odo, slice(0, 2))
    step = _text.coordinates(path, odo, slice(2, 5))
    odo_cov = _text.covariances(
        path,
        odo.lines,
        _text.upper_to_symmetric(_text.numbers(path, odo, slice(5, 11)), 3),
        "ODOMETRY covariance",
        information=False,
    )
    graph = _text.pose_graph(path, odo, odo_ids, step, odo_cov)

    obs_ids = _text.ids(path, obs, slice(0, 2))
    xy = _text.coordinates(path, obs, slice(2, 4))
    c = _text.numbers(path, obs, slice(4, 7))
    cov_xy = _text.covariances(
        path, obs.lines, _text.upper_to_symmetric(c, 2), "LANDMARK covariance", information=False
    )
    rb, jac = _text.xy_to_range_bearing(path, obs.lines, xy)
    cov = jac @ cov_xy @ jac.transpose(0, 2, 1)
    iso = (np.abs(c[:, 0] - c[:, 2]) < ISOTROPIC_TOL) & (c[:, 1] == 0.0)
    cov[iso] = 0.0
    cov[iso, 0, 0] = c[iso, 0]
    cov[iso, 1, 1] = c[iso, 0] / LOAD2D_BEARING_DIVISOR

    return _text.assemble(path, graph, obs, obs_ids[:, 0], obs_ids[:, 1], rb, cov)

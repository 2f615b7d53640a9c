"""g2o reader and writer: a hand-made file, gtsam.readG2o for the odometry, a Victoria Park round trip,
and every bad-input case."""

from pathlib import Path

import gtsam
import numpy as np
import pytest

from lmslam.datasets import victoria_park
from lmslam.datasets.g2o import read_g2o, write_g2o
from lmslam.datasets.victoria_park import victoria_park_path
from lmslam.errors import DataFormatError
from lmslam.geometry import to_range_bearing

INFO3 = "100 10 0 200 0 300"
INFO2 = "10 1 20"
SMALL = f"""VERTEX_SE2 0 0 0 0
VERTEX_SE2 1 1 0 0
VERTEX_SE2 2 2 0 0
VERTEX_XY 5 3 4
VERTEX_XY 6 -1 2
FIX 0
EDGE_SE2 0 1 1.0 0.1 0.2 {INFO3}
EDGE_SE2 1 2 0.9 -0.1 -0.2 {INFO3}
EDGE_SE2_XY 2 6 -1.5 2.5 {INFO2}
EDGE_SE2_XY 1 5 2 3 {INFO2}
EDGE_SE2_XY 2 5 1.0 3.1 {INFO2}
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "data.g2o"
    path.write_text(text)
    return path


def test_small_file(tmp_path: Path) -> None:
    path = _write(tmp_path, SMALL)
    d = read_g2o(path)
    assert d.pose_ids.tolist() == [0, 1, 2]
    assert d.obs_pose.tolist() == [1, 2, 2] and d.obs_landmark.tolist() == [5, 6, 5]
    info = np.array([[100.0, 10, 0], [10, 200, 0], [0, 0, 300]])
    np.testing.assert_allclose(d.odometry_cov, np.tile(np.linalg.inv(info), (2, 1, 1)))
    np.testing.assert_allclose(d.odometry[1], [0.9, -0.1, -0.2])
    xy = np.array([[2.0, 3.0], [-1.5, 2.5], [1.0, 3.1]])
    np.testing.assert_allclose(d.obs_z, to_range_bearing(xy))
    # observation covariance: Monte-Carlo free check by a finite-difference Jacobian of (x, y) -> (r, b)
    cov_xy = np.linalg.inv([[10.0, 1.0], [1.0, 20.0]])
    for k, p in enumerate(xy):
        h = 1e-6
        jac = np.column_stack(
            [
                (to_range_bearing(p + e) - to_range_bearing(p - e)) / (2 * h)
                for e in (np.array([h, 0]), np.array([0, h]))
            ]
        )
        np.testing.assert_allclose(d.obs_cov[k], jac @ cov_xy @ jac.T, rtol=1e-6)


def test_odometry_agrees_with_gtsam_read_g2o(tmp_path: Path) -> None:
    d = read_g2o(_write(tmp_path, SMALL))
    # gtsam's reader stops at FIX / EDGE_SE2_XY lines: give it the poses and odometry only
    plain = tmp_path / "plain.g2o"
    plain.write_text(
        "".join(ln for ln in SMALL.splitlines(True) if ln.startswith(("VERTEX_SE2", "EDGE_SE2 ")))
    )
    graph, _ = gtsam.readG2o(str(plain), False)
    assert graph.size() == len(d.odometry)
    for k in range(graph.size()):
        f = graph.at(k)
        m = f.measured()
        np.testing.assert_allclose(d.odometry[k], [m.x(), m.y(), m.theta()])
        np.testing.assert_allclose(np.linalg.inv(f.noiseModel().information()), d.odometry_cov[k], rtol=1e-9)


def test_victoria_park_round_trip(tmp_path: Path) -> None:
    vp = victoria_park()
    path = write_g2o(vp, tmp_path / "vp.g2o")
    back = read_g2o(path)
    np.testing.assert_array_equal(back.pose_ids, vp.pose_ids)
    np.testing.assert_array_equal(back.obs_pose, vp.obs_pose)
    np.testing.assert_array_equal(back.obs_landmark, vp.obs_landmark)
    np.testing.assert_array_equal(back.odometry, vp.odometry)  # written with repr: exact
    np.testing.assert_allclose(back.odometry_cov, vp.odometry_cov, rtol=1e-12, atol=1e-20)
    np.testing.assert_allclose(back.obs_z, vp.obs_z, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(back.obs_cov, vp.obs_cov, rtol=1e-9, atol=1e-14)
    # the landmark vertices are the first sightings from the dead-reckoned path, as load2D initialises them
    _, values = gtsam.load2D(str(victoria_park_path()))
    rows = [line.split() for line in path.read_text().splitlines() if line.startswith("VERTEX_XY")]
    for row in rows[::10]:
        np.testing.assert_allclose(
            [float(row[2]), float(row[3])], values.atPoint2(gtsam.symbol("l", int(row[1]))), atol=1e-9
        )


def test_write_refuses_shared_ids(tmp_path: Path) -> None:
    d = read_g2o(_write(tmp_path, SMALL))
    clash = type(d)(
        "x", None, d.odometry, d.odometry_cov, d.obs_pose, [0, 1, 0], d.obs_z, d.obs_cov, d.pose_ids
    )
    with pytest.raises(ValueError, match="both pose and landmark ids"):
        write_g2o(clash, tmp_path / "clash.g2o")


V = "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nVERTEX_XY 5 3 4\n"
E01 = f"EDGE_SE2 0 1 1 0 0 {INFO3}\n"
BAD_CASES = [
    ("short vertex", "VERTEX_SE2 0 0 0\n", 1, "needs 4 fields"),
    ("unknown tag", V + "EDGE_SE3:QUAT 0 1\n", 4, "unknown tag .*a 3-D data set"),
    ("ISAM text", "ODOMETRY 0 1 1 0 0 1 0 0 1 0 1\n", 1, "ISAM text, which the .txt reader takes"),
    ("edge to unknown pose", V + f"EDGE_SE2 0 9 1 0 0 {INFO3}\n", 4, "EDGE_SE2 to unknown pose 9"),
    (
        "information not PD",
        V + "EDGE_SE2 0 1 1 0 0 100 10 0 200 0 -1\n",
        4,
        "information matrix is not positive",
    ),
    ("observation from unknown pose", V + E01 + f"EDGE_SE2_XY 4 5 1 1 {INFO2}\n", 5, "unknown pose 4"),
    ("unknown landmark", V + E01 + f"EDGE_SE2_XY 1 7 1 1 {INFO2}\n", 5, "unknown landmark 7"),
    ("observation info not PD", V + E01 + "EDGE_SE2_XY 1 5 1 1 1 2 1\n", 5, "EDGE_SE2_XY information"),
    ("duplicate vertex", V + "VERTEX_XY 1 0 0\n", 4, "id 1 is already defined"),
    ("pose off the chain", V + "VERTEX_SE2 2 0 0 0\n" + E01, 4, "pose 2 is not on the EDGE_SE2"),
    ("no odometry", V, 2, "several poses but no EDGE_SE2"),
    (
        "broken chain",
        V + "VERTEX_SE2 2 0 0 0\nVERTEX_SE2 3 0 0 0\n" + E01 + f"EDGE_SE2 2 3 1 0 0 {INFO3}\n",
        7,
        "ended at pose 1",
    ),
    (
        "loop closure",
        V + "VERTEX_SE2 2 0 0 0\n" + E01 + f"EDGE_SE2 1 2 1 0 0 {INFO3}\nEDGE_SE2 2 0 1 0 0 {INFO3}\n",
        7,
        "returns to pose 0 already in the chain: a loop closure, which lmslam does not take",
    ),
    (
        "loop closure after the chain",
        V + "VERTEX_SE2 2 0 0 0\n" + E01 + f"EDGE_SE2 1 2 1 0 0 {INFO3}\nEDGE_SE2 0 2 1 0 0 {INFO3}\n",
        7,
        "pose 0 is in the chain already: a loop closure",
    ),
    (
        "odometry backwards",
        V + "VERTEX_SE2 2 0 0 0\n" + f"EDGE_SE2 1 0 1 0 0 {INFO3}\nEDGE_SE2 2 1 1 0 0 {INFO3}\n",
        6,
        "it runs backwards",
    ),
    ("landmark with a pose id", E01 + f"EDGE_SE2_XY 1 0 1 1 {INFO2}\n", 2, "landmark 0 has a pose's id"),
    # matrices that pass as positive definite but give no usable covariance
    (
        "covariance overflows",
        V + "EDGE_SE2 0 1 1 0 0 1e-320 0 0 1e-320 0 1e-320\n",
        4,
        "EDGE_SE2 information matrix has no finite covariance",
    ),
    (
        "observation covariance overflows",
        V + E01 + "EDGE_SE2_XY 1 5 1 1 1e-320 0 1e-320\n",
        5,
        "EDGE_SE2_XY information matrix has no finite covariance",
    ),
    ("ill-conditioned", V + "EDGE_SE2 0 1 1 0 0 1 0.99999999999 0 1 0 1\n", 4, "numerically singular"),
    ("weak information", V + "EDGE_SE2 0 1 1 0 0 1e-200 0 0 1e-200 0 1e-200\n", 4, "too weak"),
    (
        "weak observation",
        V + E01 + "EDGE_SE2_XY 1 5 1 1 1e-20 0 1e-20\n",
        5,
        "EDGE_SE2_XY information matrix is too weak",
    ),
    # magnitudes that leave no geometry
    ("huge odometry", V + f"EDGE_SE2 0 1 1e300 1e300 0 {INFO3}\n", 4, "EDGE_SE2: '1e300' exceeds 1e\\+09"),
    ("huge heading", V + f"EDGE_SE2 0 1 1 0 -2e9 {INFO3}\n", 4, "'-2e9' exceeds"),
    ("huge observation", V + E01 + f"EDGE_SE2_XY 1 5 1e300 1e300 {INFO2}\n", 5, "EDGE_SE2_XY: '1e300'"),
    ("huge vertex", "VERTEX_SE2 0 0 0 0\nVERTEX_XY 5 3 1.5e9\n", 2, "VERTEX_XY: '1.5e9' exceeds"),
    ("observation too close", V + E01 + f"EDGE_SE2_XY 1 5 1e-200 0 {INFO2}\n", 5, "1e-200 m has no bearing"),
]


@pytest.mark.parametrize(("text", "line", "why"), [c[1:] for c in BAD_CASES], ids=[c[0] for c in BAD_CASES])
def test_bad_input_names_file_and_line(tmp_path: Path, text: str, line: int, why: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(DataFormatError, match=why) as info:
        read_g2o(path)
    assert info.value.line == line
    assert str(info.value).startswith(f"{path}:{line}: ")


def test_vertices_may_be_left_out_as_in_gtsams_files(tmp_path: Path) -> None:
    """Vertices are initial guesses, which the reader does not keep: without them, the same data set."""
    full = read_g2o(_write(tmp_path, SMALL))
    bare = "".join(line + "\n" for line in SMALL.splitlines() if not line.startswith("VERTEX"))
    without = read_g2o(_write(tmp_path, "\ufeff" + bare))  # and a byte-order mark is not data
    for field in ("pose_ids", "odometry", "odometry_cov", "obs_pose", "obs_landmark", "obs_z", "obs_cov"):
        np.testing.assert_array_equal(getattr(without, field), getattr(full, field))


def test_no_poses_and_single_pose(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="no VERTEX_SE2 or EDGE_SE2"):
        read_g2o(_write(tmp_path, "VERTEX_XY 5 3 4\n"))
    single = read_g2o(_write(tmp_path, f"VERTEX_SE2 3 0 0 0\nVERTEX_XY 5 3 4\nEDGE_SE2_XY 3 5 1 1 {INFO2}\n"))
    assert single.n_poses == 1 and single.odometry.shape == (0, 3) and single.obs_pose.tolist() == [0]


def test_extreme_but_usable_values_are_read(tmp_path: Path) -> None:
    # the limits themselves are usable: coordinates of 1e9, a range of 1e-9, condition 1e7, information 1e300
    text = (
        "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1e9 -1e9 0\nVERTEX_XY 5 3 4\n"
        "EDGE_SE2 0 1 1e9 -1e9 3 1e7 0 0 1 0 1\n"
        "EDGE_SE2_XY 1 5 1e-9 0 1e300 0 1e300\n"
    )
    d = read_g2o(_write(tmp_path, text))
    np.testing.assert_allclose(d.odometry_cov[0], np.diag([1e-7, 1.0, 1.0]))
    np.testing.assert_allclose(d.obs_z, [[1e-9, 0.0]])
    assert np.isfinite(d.obs_cov).all()


def test_sigmas_of_very_different_sizes_are_not_singular(tmp_path: Path) -> None:
    # a condition number of 1e12 from the scales alone (1 mm against 1 km) loses no digits: only
    # correlations make an information matrix numerically singular
    text = "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nEDGE_SE2 0 1 1 0 0 1e6 0 0 1e6 0 1e-6\n"
    d = read_g2o(_write(tmp_path, text))
    np.testing.assert_allclose(d.odometry_cov[0], np.diag([1e-6, 1e-6, 1e6]))

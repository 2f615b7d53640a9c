"""g2o reader and writer: a hand-made file, gtsam.readG2o for the odometry and loop closures, a Victoria
Park round trip, edges backwards or in any order, and every bad-input case."""

from pathlib import Path

import gtsam
import numpy as np
import pytest

from lmslam.datasets import load_dataset, victoria_park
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
    ("LANDMARK2", E01 + "LANDMARK2 1 5 1 1 10 0 10\n", 2, "gtsam's readers skip .*square-root information"),
    ("edge to unknown pose", V + f"EDGE_SE2 0 9 1 0 0 {INFO3}\n", 4,
     r"EDGE_SE2 to unknown pose 9 \(with VERTEX_SE2 lines, every pose needs one; or leave them all out\)$"),
    (
        "information not PD",
        V + "EDGE_SE2 0 1 1 0 0 100 10 0 200 0 -1\n",
        4,
        "information matrix is not positive",
    ),
    (
        "information singular",
        V + "EDGE_SE2 0 1 1 0 0 1 0 0 1 0 0\n",
        4,
        "EDGE_SE2 information matrix is not positive definite",
    ),
    ("observation from unknown pose", V + E01 + f"EDGE_SE2_XY 4 5 1 1 {INFO2}\n", 5, "unknown pose 4"),
    ("unknown landmark", V + E01 + f"EDGE_SE2_XY 1 7 1 1 {INFO2}\n", 5, "unknown landmark 7"),
    ("observation info not PD", V + E01 + "EDGE_SE2_XY 1 5 1 1 1 2 1\n", 5, "EDGE_SE2_XY information"),
    ("duplicate vertex", V + "VERTEX_XY 1 0 0\n", 4, "id 1 is already defined"),
    ("duplicate pose vertex", V + "VERTEX_SE2 0 2 0 0\n", 4, "VERTEX_SE2 id 0 is already defined"),
    ("pose off the trajectory", V + "VERTEX_SE2 2 0 0 0\n" + E01, 4, "pose 2 is not linked to pose 1"),
    ("no odometry", V, 2, "several poses but no EDGE_SE2"),
    (
        "a gap in the trajectory",
        V + "VERTEX_SE2 2 0 0 0\nVERTEX_SE2 3 0 0 0\n" + E01 + f"EDGE_SE2 2 3 1 0 0 {INFO3}\n",
        4,
        "pose 2 is not linked to pose 1, the pose before it, by any EDGE_SE2",
    ),
    (
        "a gap, without vertices",
        E01 + f"EDGE_SE2 3 4 1 0 0 {INFO3}\nEDGE_SE2 4 0 1 0 0 {INFO3}\n",
        2,
        "pose 3 is not linked to pose 1",
    ),
    ("an edge to itself", V + E01 + f"EDGE_SE2 1 1 1 0 0 {INFO3}\n", 5, "1 -> 1 joins a pose to itself"),
    (
        "a negative pose id, without vertices",
        E01 + f"EDGE_SE2 1 2 1 0 0 {INFO3}\nEDGE_SE2 -2 3 1 0 0 {INFO3}\n",
        3,
        "EDGE_SE2: id -2 is negative; ids must be >= 0",
    ),
    ("a negative vertex id", "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 -1 0 0 0\n", 2, "VERTEX_SE2: id -1 is negative"),
    ("a negative landmark id", E01 + f"EDGE_SE2_XY 1 -5 1 1 {INFO2}\n", 2, "EDGE_SE2_XY: id -5 is negative"),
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


LOOP = V + "VERTEX_SE2 2 0 0 0\n" + E01 + f"EDGE_SE2 1 2 1 0 0 {INFO3}\nEDGE_SE2 2 0 -2 0.1 0.05 {INFO3}\n"


def test_loop_closures_are_kept_beside_the_odometry(tmp_path: Path) -> None:
    d = read_g2o(_write(tmp_path, LOOP))
    assert d.pose_ids.tolist() == [0, 1, 2] and len(d.odometry) == 2
    assert d.loop_pose.tolist() == [[2, 0]]
    np.testing.assert_allclose(d.loop_z, [[-2.0, 0.1, 0.05]])
    info = np.array([[100.0, 10, 0], [10, 200, 0], [0, 0, 300]])
    np.testing.assert_allclose(d.loop_cov[0], np.linalg.inv(info))
    back = read_g2o(write_g2o(d, tmp_path / "back.g2o"))
    for field in ("pose_ids", "odometry", "loop_pose", "loop_z"):
        np.testing.assert_array_equal(getattr(back, field), getattr(d, field))
    np.testing.assert_allclose(back.loop_cov, d.loop_cov, rtol=1e-12)
    assert d.slice(2).n_loop_closures == 0 and d.slice(3).n_loop_closures == 1


def test_odometry_written_backwards_is_the_same_constraint(tmp_path: Path) -> None:
    """A step from the later pose to the earlier one, as TORO-style files write them, is inverted: gtsam's
    factor on the file's edge and on the step read have the same error at any two poses."""
    d = read_g2o(_write(tmp_path, V + f"EDGE_SE2 1 0 0.8 -0.3 0.4 {INFO3}\n"))
    assert d.n_loop_closures == 0
    info = np.array([[100.0, 10, 0], [10, 200, 0], [0, 0, 300]])
    as_written = gtsam.BetweenFactorPose2(
        1, 0, gtsam.Pose2(0.8, -0.3, 0.4), gtsam.noiseModel.Gaussian.Information(info)
    )
    as_read = gtsam.BetweenFactorPose2(
        0, 1, gtsam.Pose2(*d.odometry[0]), gtsam.noiseModel.Gaussian.Covariance(d.odometry_cov[0])
    )
    rng = np.random.default_rng(3)
    for _ in range(5):
        values = gtsam.Values()
        for key in (0, 1):
            values.insert(key, gtsam.Pose2(*rng.normal(size=3)))
        assert as_read.error(values) == pytest.approx(as_written.error(values), rel=1e-9)


def test_edges_may_come_in_any_order(tmp_path: Path) -> None:
    """The trajectory runs through the poses in ascending id, whatever the order of the lines."""
    lines = LOOP.splitlines(keepends=True)
    d = read_g2o(_write(tmp_path, LOOP))
    shuffled = read_g2o(_write(tmp_path, "".join(lines[:4] + lines[4:][::-1])))
    for field in ("pose_ids", "odometry", "odometry_cov", "loop_pose", "loop_z", "loop_cov"):
        np.testing.assert_array_equal(getattr(shuffled, field), getattr(d, field))


def test_gtsams_pose_graph_with_loop_closures() -> None:
    """gtsam's pose2example.txt (g2o lines in a .txt, as gtsam names them): readG2o's 12 between factors are
    the reader's 10 steps and 2 loop closures."""
    path = Path(gtsam.findExampleDataFile("pose2example.txt"))
    d = load_dataset(path)
    graph, _ = gtsam.readG2o(str(path), False)
    assert (d.n_poses, len(d.odometry), d.n_loop_closures, graph.size()) == (11, 10, 2, 12)
    ids = d.pose_ids.tolist()
    ours = {(ids[k], ids[k + 1]): (d.odometry[k], d.odometry_cov[k]) for k in range(10)}
    for p, z, c in zip(d.loop_pose.tolist(), d.loop_z, d.loop_cov, strict=True):
        ours[ids[p[0]], ids[p[1]]] = (z, c)
    for k in range(graph.size()):
        factor = graph.at(k)
        z, cov = ours[tuple(factor.keys())]
        m = factor.measured()
        np.testing.assert_allclose(z, [m.x(), m.y(), m.theta()])
        np.testing.assert_allclose(cov, factor.noiseModel().covariance(), rtol=1e-9)

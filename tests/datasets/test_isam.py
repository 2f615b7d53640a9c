"""ISAM reader: agreement with gtsam.load2D on small files, the noise conversion, and every bad-input case."""

from pathlib import Path

import gtsam
import numpy as np
import pytest

from lmslam.datasets.isam import read_isam
from lmslam.errors import DataFormatError, MissingDataError

COV3 = "0.04 0 0 0.09 0 0.01"
GOOD = f"""ODOMETRY 0 1 1.0 0.5 0.1 {COV3}
ODOMETRY 1 4 0.8 -0.2 -0.3 {COV3}
LANDMARK 4 2 3.0 4.0 0.4 0 0.4
LANDMARK 1 3 -2.0 1.0 0.9 0 0.9
ODOMETRY 4 5 0.3 0.0 0.05 {COV3}
LANDMARK 1 2 5.0 0.0 0.4 0 0.4
"""


def _write(tmp_path: Path, text: str, name: str = "data.txt") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_small_file_agrees_with_load2d(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD)
    d = read_isam(path)
    assert d.pose_ids.tolist() == [0, 1, 4, 5]
    assert d.obs_pose.tolist() == [1, 1, 2]  # sorted by pose, file order kept within a pose
    assert d.obs_landmark.tolist() == [3, 2, 2]
    graph, values = gtsam.load2D(str(path))
    assert graph.size() == len(d.odometry) + d.n_observations
    assert values.size() == d.n_poses + d.n_landmarks
    odo = [graph.at(k) for k in range(graph.size()) if isinstance(graph.at(k), gtsam.BetweenFactorPose2)]
    for k, f in enumerate(odo):
        m = f.measured()
        np.testing.assert_allclose(d.odometry[k], [m.x(), m.y(), m.theta()])
        np.testing.assert_allclose(np.sqrt(np.diag(d.odometry_cov[k])), f.noiseModel().sigmas())
    brs = {}
    for k in range(graph.size()):
        f = graph.at(k)
        if isinstance(f, gtsam.BearingRangeFactor2D):
            lm = gtsam.Symbol(f.keys()[1]).index()
            brs.setdefault((f.keys()[0], lm), []).append(f)
    for k in range(d.n_observations):
        f = brs[(int(d.pose_ids[d.obs_pose[k]]), int(d.obs_landmark[k]))].pop(0)
        assert d.obs_z[k, 0] == pytest.approx(f.measured().range())
        assert d.obs_z[k, 1] == pytest.approx(f.measured().bearing().theta())
        bearing_sigma, range_sigma = f.noiseModel().sigmas()
        np.testing.assert_allclose(np.sqrt(np.diag(d.obs_cov[k])), [range_sigma, bearing_sigma])
        assert d.obs_cov[k, 0, 1] == 0.0


def test_odometry_back_to_an_earlier_pose_is_a_loop_closure(tmp_path: Path) -> None:
    """load2D makes every ODOMETRY line a between factor; the reader keeps the ones beside the trajectory."""
    text = f"ODOMETRY 0 1 1 0 0 {COV3}\nODOMETRY 1 2 1 0 0 {COV3}\nODOMETRY 2 0 -2 0 0 {COV3}\n"
    path = _write(tmp_path, text)
    d = read_isam(path)
    assert len(d.odometry) == 2 and d.loop_pose.tolist() == [[2, 0]]
    graph, _ = gtsam.load2D(str(path))
    assert graph.size() == 3 and tuple(graph.at(2).keys()) == (2, 0)
    np.testing.assert_allclose(graph.at(2).noiseModel().covariance(), d.loop_cov[0])


def test_comments_and_blank_lines_are_skipped(tmp_path: Path) -> None:
    plain = read_isam(_write(tmp_path, GOOD, "plain.txt"))
    noisy = read_isam(
        _write(tmp_path, "# header\n\n" + GOOD.replace("\nODOMETRY 4", "\n  \nODOMETRY 4"), "c.txt")
    )
    for field in ("odometry", "odometry_cov", "obs_pose", "obs_landmark", "obs_z", "obs_cov", "pose_ids"):
        np.testing.assert_array_equal(getattr(plain, field), getattr(noisy, field))


def test_isotropic_landmark_noise_follows_load2d_rule(tmp_path: Path) -> None:
    d = read_isam(_write(tmp_path, GOOD))
    # 0.4 -> range sigma sqrt(0.4) = 0.632, bearing sigma sqrt(0.4 / 10) = 0.2, whatever the range
    np.testing.assert_allclose(d.obs_cov[1], np.diag([0.4, 0.04]))
    np.testing.assert_allclose(d.obs_cov[0], np.diag([0.9, 0.09]))


def test_anisotropic_landmark_noise_is_propagated(tmp_path: Path) -> None:
    text = f"ODOMETRY 0 1 1 0 0 {COV3}\nLANDMARK 1 7 5.0 0.0 0.4 0 0.1\nLANDMARK 1 8 0.0 2.0 0.3 0.1 0.2\n"
    d = read_isam(_write(tmp_path, text))
    # on the x axis at 5 m: range variance = var(x), bearing variance = var(y) / r^2
    np.testing.assert_allclose(d.obs_cov[0], np.diag([0.4, 0.1 / 25.0]), atol=1e-15)
    # on the y axis at 2 m: range along y, bearing against -x; cov(r, b) = -cov(x, y) / r
    np.testing.assert_allclose(d.obs_cov[1], [[0.2, -0.1 / 2], [-0.1 / 2, 0.3 / 4]], atol=1e-15)


def test_isotropic_rule_needs_no_correlation(tmp_path: Path) -> None:
    # equal variances but c12 != 0: load2D would drop c12, so the x-y covariance is propagated instead
    d = read_isam(_write(tmp_path, f"ODOMETRY 0 1 1 0 0 {COV3}\nLANDMARK 1 7 5.0 0.0 0.4 0.1 0.4\n"))
    np.testing.assert_allclose(d.obs_cov[0], [[0.4, 0.1 / 5], [0.1 / 5, 0.4 / 25]], atol=1e-15)


def test_isotropic_tolerance_is_strict(tmp_path: Path) -> None:
    # |c11 - c22| == 1e-4 exactly (2e-4 - 1e-4 is exact in binary) is not isotropic: load2D's test is "<"
    d = read_isam(_write(tmp_path, f"ODOMETRY 0 1 1 0 0 {COV3}\nLANDMARK 1 7 5.0 0.0 2e-4 0 1e-4\n"))
    np.testing.assert_allclose(d.obs_cov[0], np.diag([2e-4, 1e-4 / 25]), rtol=1e-12, atol=1e-20)


PD_BAD = "0.04 0 0 0.09 0 -0.01"
BAD_CASES = [
    ("short line", f"ODOMETRY 0 1 1 0 0 {COV3}\nODOMETRY 1 2 1 0 0 0.04 0 0 0.09 0\n", 2, "needs 11 fields"),
    ("long line", f"ODOMETRY 0 1 1 0 0 {COV3} 7\n", 1, "needs 11 fields after the tag, got 12"),
    (
        "non-number",
        f"ODOMETRY 0 1 1 0 0 {COV3}\nLANDMARK 1 3 2.0 abc 0.4 0 0.4\n",
        2,
        "'abc' is not a number",
    ),
    (
        "non-integer id",
        f"ODOMETRY 0 1 1 0 0 {COV3}\nODOMETRY 1 2.5 1 0 0 {COV3}\n",
        2,
        "'2.5' is not an integer",
    ),
    ("nan", f"ODOMETRY 0 1 1 0 0 {COV3}\nODOMETRY 1 2 nan 0 0 {COV3}\n", 2, "non-finite"),
    (
        "overflowing id",
        f"ODOMETRY 0 1 1 0 0 {COV3}\nODOMETRY 1 99999999999999999999 1 0 0 {COV3}\n",
        2,
        "integer id",
    ),
    ("infinite", f"ODOMETRY 0 1 1 0 0 {COV3}\nLANDMARK 1 3 1e400 0 0.4 0 0.4\n", 2, "non-finite"),
    ("unknown tag", f"ODOMETRY 0 1 1 0 0 {COV3}\n\nPOINT 3 1 2\n", 3, "unknown tag 'POINT'"),
    ("iSAM's own format", "EDGE2 0 1 1 0 0 1 0 0 1 0 1\n", 1, "iSAM's own format, whose matrices are sq"),
    ("g2o in a .txt file", "VERTEX_SE2 0 0 0 0\n", 1, "a g2o file, which the .g2o reader takes"),
    (
        "odometry not PD",
        f"ODOMETRY 0 1 1 0 0 {COV3}\nODOMETRY 1 2 1 0 0 {PD_BAD}\n",
        2,
        "ODOMETRY covariance",
    ),
    (
        "landmark not PD",
        f"ODOMETRY 0 1 1 0 0 {COV3}\nLANDMARK 1 3 2 1 0.4 0.5 0.4\n",
        2,
        "LANDMARK covariance",
    ),
    ("unknown pose", f"ODOMETRY 0 1 1 0 0 {COV3}\nLANDMARK 7 3 2 1 0.4 0 0.4\n", 2, "unknown pose 7"),
    ("only landmarks", "LANDMARK 0 3 2 1 0.4 0 0.4\n", 1, "unknown pose 0"),
    ("a gap", f"ODOMETRY 0 1 1 0 0 {COV3}\nODOMETRY 2 3 1 0 0 {COV3}\n", 2, "pose 2 is not linked to pose 1"),
    ("self loop", f"ODOMETRY 0 1 1 0 0 {COV3}\nODOMETRY 1 1 1 0 0 {COV3}\n", 2, "joins a pose to itself"),
    ("zero range", f"ODOMETRY 0 1 1 0 0 {COV3}\nLANDMARK 1 3 0 0 0.4 0 0.4\n", 2, "range 0 m has no bearing"),
    ("negative landmark", f"ODOMETRY 0 1 1 0 0 {COV3}\nLANDMARK 1 -3 2 1 0.4 0 0.4\n", 2, "negative"),
    ("negative pose", f"ODOMETRY 0 1 1 0 0 {COV3}\nODOMETRY -1 0 1 0 0 {COV3}\n", 2, "ODOMETRY: id -1 is"),
    # covariances that pass as positive definite but are unusable
    (
        "information overflows",
        f"ODOMETRY 0 1 1 0 0 {COV3}\nODOMETRY 1 2 1 0 0 1e-320 0 0 1e-320 0 1e-320\n",
        2,
        "ODOMETRY covariance has no finite information",
    ),
    (
        "landmark information overflows",
        f"ODOMETRY 0 1 1 0 0 {COV3}\nLANDMARK 1 3 2 1 1e-320 0 1e-320\n",
        2,
        "LANDMARK covariance has no finite information",
    ),
    (
        "ill-conditioned",
        f"ODOMETRY 0 1 1 0 0 {COV3}\nODOMETRY 1 2 1 0 0 1 0.99999999999 0 1 0 1\n",
        2,
        "ODOMETRY covariance is numerically singular",
    ),
    (
        "weak odometry",
        f"ODOMETRY 0 1 1 0 0 {COV3}\nODOMETRY 1 2 1 0 0 1e200 0 0 1e200 0 1e200\n",
        2,
        "ODOMETRY covariance is too weak",
    ),
    (
        "weak landmark",
        f"ODOMETRY 0 1 1 0 0 {COV3}\nLANDMARK 1 3 2 1 1e20 0 1e20\n",
        2,
        "LANDMARK covariance is too weak",
    ),
    # magnitudes that leave no geometry
    ("huge odometry", f"ODOMETRY 0 1 1 0 0 {COV3}\nODOMETRY 1 2 1e300 0 0 {COV3}\n", 2, "'1e300' exceeds"),
    ("huge heading", f"ODOMETRY 0 1 1 0 1e10 {COV3}\n", 1, "ODOMETRY: '1e10' exceeds"),
    ("huge landmark", f"ODOMETRY 0 1 1 0 0 {COV3}\nLANDMARK 1 3 2 -1e300 0.4 0 0.4\n", 2, "'-1e300' exceeds"),
    ("landmark too close", f"ODOMETRY 0 1 1 0 0 {COV3}\nLANDMARK 1 3 0 1e-10 0.4 0 0.4\n", 2, "no bearing"),
]


@pytest.mark.parametrize(("text", "line", "why"), [c[1:] for c in BAD_CASES], ids=[c[0] for c in BAD_CASES])
def test_bad_input_names_file_and_line(tmp_path: Path, text: str, line: int, why: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(DataFormatError, match=why) as info:
        read_isam(path)
    assert info.value.line == line
    assert str(info.value).startswith(f"{path}:{line}: ")


@pytest.mark.parametrize("text", ["", "# nothing here\n\n   \n"])
def test_empty_file(tmp_path: Path, text: str) -> None:
    with pytest.raises(DataFormatError, match="empty file") as info:
        read_isam(_write(tmp_path, text))
    assert info.value.line is None


def test_missing_and_binary_files(tmp_path: Path) -> None:
    with pytest.raises(MissingDataError, match="no such data file"):
        read_isam(tmp_path / "absent.txt")
    binary = tmp_path / "binary.txt"
    binary.write_bytes(b"\xff\xfe\x00ODOMETRY")
    with pytest.raises(DataFormatError, match="not a text file"):
        read_isam(binary)

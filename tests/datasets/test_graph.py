"""gtsam .graph reader: gtsam's example.graph against gtsam.load2D, load2D's two noise layouts, and every
bad-input case."""

from pathlib import Path

import gtsam
import numpy as np
import pytest

from lmslam.datasets import load_dataset
from lmslam.datasets.graph import read_graph
from lmslam.errors import DataFormatError

V = "VERTEX2 0 0 0 0\nVERTEX2 1 1 0 0\n"
E01 = "EDGE2 0 1 1 0 0 0.04 0 0.09 0.01 0 0\n"


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "data.graph"
    path.write_text(text)
    return path


def test_gtsams_example_agrees_with_load2d() -> None:
    path = Path(gtsam.findExampleDataFile("example.graph"))
    d = load_dataset(path)
    graph, values = gtsam.load2D(str(path))
    steps = [graph.at(k) for k in range(graph.size()) if isinstance(graph.at(k), gtsam.BetweenFactorPose2)]
    seen = [graph.at(k) for k in range(graph.size()) if isinstance(graph.at(k), gtsam.BearingRangeFactor2D)]
    assert (d.n_poses, len(d.odometry), d.n_loop_closures, d.n_observations) == (95, 94, 0, 422)
    assert (len(steps), len(seen)) == (94, 422)
    for k, factor in enumerate(steps):  # the file's order is the trajectory's
        m = factor.measured()
        assert tuple(factor.keys()) == (k, k + 1)
        np.testing.assert_allclose(d.odometry[k], [m.x(), m.y(), m.theta()])
        np.testing.assert_allclose(d.odometry_cov[k], factor.noiseModel().covariance())
    for k, factor in enumerate(seen):  # the file lists them by pose, which the sort by pose keeps
        pose, landmark = factor.keys()
        m = factor.measured()
        assert d.obs_pose[k] == pose and gtsam.symbol("l", int(d.obs_landmark[k])) == landmark
        np.testing.assert_allclose(d.obs_z[k], [m.range(), m.bearing().theta()])
        sigmas = factor.noiseModel().sigmas()  # gtsam: bearing, range
        np.testing.assert_allclose(np.sqrt(np.diag(d.obs_cov[k])), sigmas[::-1])


@pytest.mark.parametrize(
    ("noise", "variances"),
    [("0.04 0 0.09 0.01 0 0", [0.04, 0.09, 0.01]), ("0.04 0 0 0.09 0 0.01", [0.04, 0.09, 0.01])],
    ids=["TORO order", "row order"],
)
def test_load2ds_two_layouts(tmp_path: Path, noise: str, variances: list[float]) -> None:
    path = _write(tmp_path, V + f"EDGE2 0 1 1 0 0 {noise}\n")
    d = read_graph(path)
    np.testing.assert_allclose(d.odometry_cov[0], np.diag(variances))
    graph, _ = gtsam.load2D(str(path))
    np.testing.assert_allclose(graph.at(0).noiseModel().covariance(), d.odometry_cov[0])


def test_gtsams_w100_with_its_equiv_lines() -> None:
    """load2D skips EQUIV lines, and so does the reader: w100.graph's 300 edges are 99 steps and 201 loop
    closures."""
    d = load_dataset(gtsam.findExampleDataFile("w100.graph"))
    graph, _ = gtsam.load2D(gtsam.findExampleDataFile("w100.graph"))
    assert (d.n_poses, len(d.odometry), d.n_loop_closures, graph.size()) == (100, 99, 201, 300)


def test_loop_closures_and_backwards_steps(tmp_path: Path) -> None:
    text = V + "VERTEX2 2 0 0 0\n" + E01 + "EDGE2 2 1 -1 0 0 1 0 1 1 0 0\nEDGE2 0 2 2 0 0 1 0 1 1 0 0\n"
    d = read_graph(_write(tmp_path, text))
    np.testing.assert_allclose(d.odometry[1], [1.0, 0.0, 0.0], atol=1e-15)
    assert d.loop_pose.tolist() == [[0, 2]]


BAD_CASES = [
    ("no poses", "BR 0 1 0.1 5 0.01 0.1\n", None, "no VERTEX2 or EDGE2"),
    ("neither layout", V + "EDGE2 0 1 1 0 0 1 0.1 1 1 0 0\n", 3, "EDGE2 noise 1 0.1 1 1 0 0 is in neither"),
    ("g2o lines", "VERTEX_SE2 0 0 0 0\n", 1, "a g2o file, which the .g2o reader takes"),
    ("edge to unknown pose", V + "EDGE2 0 7 1 0 0 1 0 1 1 0 0\n", 3, "EDGE2 to unknown pose 7"),
    ("zero sd", V + E01 + "BR 1 4 0.1 5 0 0.1\n", 4, "BR standard deviations must be positive"),
    ("negative range", V + E01 + "BR 1 4 0.1 -5 0.01 0.1\n", 4, "BR range -5 m: a range must be at least"),
    ("observation from unknown pose", V + E01 + "BR 3 4 0.1 5 0.01 0.1\n", 4, "unknown pose 3"),
    ("several poses, no odometry", V, 2, "several poses but no EDGE2"),
    ("negative landmark id", V + E01 + "BR 1 -4 0.1 5 0.01 0.1\n", 4, "BR: id -4 is negative; ids must be"),
]


@pytest.mark.parametrize(("text", "line", "why"), [c[1:] for c in BAD_CASES], ids=[c[0] for c in BAD_CASES])
def test_bad_input_names_file_and_line(tmp_path: Path, text: str, line: int | None, why: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(DataFormatError, match=why) as info:
        read_graph(path)
    assert info.value.line == line


def test_gtsams_examples_are_found_by_name_unless_this_folder_has_one(tmp_path: Path, monkeypatch) -> None:
    """`lmslam replay example.graph` as gtsam's own examples name it: the wheel's Data folder is found
    without importing gtsam (only lmslam.slam does); a file of that name here comes first."""
    from lmslam.datasets import gtsam_example

    monkeypatch.chdir(tmp_path)
    assert gtsam_example("example.graph") == Path(gtsam.findExampleDataFile("example.graph"))
    assert gtsam_example("no-such.graph") is None
    assert load_dataset("example.graph").n_poses == read_graph(gtsam_example("example.graph")).n_poses
    (tmp_path / "example.graph").write_text(V + E01)
    assert load_dataset("example.graph").n_poses == 2

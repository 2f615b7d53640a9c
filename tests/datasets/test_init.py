"""load_dataset: dispatch on extension and on registered names, clear errors otherwise."""

from pathlib import Path

import pytest

from lmslam.datasets import load_dataset, victoria_park, write_g2o
from lmslam.errors import DataFormatError, MissingDataError


def test_dispatch(tmp_path: Path) -> None:
    vp = victoria_park()
    assert load_dataset("victoria-park") is vp
    assert load_dataset(vp.path).n_observations == vp.n_observations
    g2o = write_g2o(vp.slice(50), tmp_path / "short.g2o")
    assert load_dataset(str(g2o)).n_poses == 50


def test_extensions_are_case_insensitive(tmp_path: Path) -> None:
    upper = tmp_path / "SHORT.G2O"
    upper.write_text("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n")
    assert load_dataset(upper).n_poses == 2


def test_unknown_extension_and_missing_file(tmp_path: Path) -> None:
    other = tmp_path / "data.csv"
    other.write_text("1,2\n")
    with pytest.raises(DataFormatError, match=r"unknown data set format .\.csv.*\.txt.*\.g2o.*\.graph"):
        load_dataset(other)
    with pytest.raises(MissingDataError, match="victoria-park"):
        load_dataset(tmp_path / "nowhere.txt")


def test_a_txt_of_g2o_lines_is_read_as_g2o(tmp_path: Path) -> None:
    """gtsam names some g2o files .txt (pose2example.txt): the first tag decides."""
    g2o = write_g2o(victoria_park().slice(50), tmp_path / "short.g2o")
    txt = tmp_path / "short.txt"
    txt.write_text("# a comment first\n" + g2o.read_text())
    assert load_dataset(txt).n_observations == load_dataset(g2o).n_observations > 0
    txt.write_text("FIX 0\n" + g2o.read_text())
    assert load_dataset(txt).n_observations == load_dataset(g2o).n_observations
    graph = tmp_path / "tiny.graph"
    graph.write_text("EDGE2 0 1 1 0 0 1 0 1 1 0 0\nBR 1 3 0.2 4 0.01 0.1\n")
    assert load_dataset(graph).n_observations == 1

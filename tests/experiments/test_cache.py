"""experiments.common.cache: arrays kept in a results folder, keyed by what they depend on."""

from pathlib import Path

import numpy as np

from experiments.common.cache import CACHE_DIR, ReplayCache


def test_an_entry_is_computed_once_and_then_read_keyed_by_its_parts(tmp_path: Path) -> None:
    cache = ReplayCache(tmp_path)
    calls: list[int] = []

    def compute() -> dict:
        calls.append(1)
        return {"path": np.arange(6.0).reshape(3, 2), "rate": 0.25}

    first = cache.get("reference", ("vp", {"markers": 5}), compute)
    again = ReplayCache(tmp_path).get("reference", ("vp", {"markers": 5}), compute)
    assert len(calls) == 1 and cache.computed == ["reference"]
    np.testing.assert_array_equal(first["path"], again["path"])
    assert float(again["rate"]) == 0.25 and again["path"].dtype == np.float64
    ReplayCache(tmp_path).get("reference", ("vp", {"markers": 4}), compute)  # a changed config: anew
    assert len(calls) == 2 and len(list((tmp_path / CACHE_DIR).glob("reference-*.npz"))) == 2


def test_force_clears_the_cache_an_estimate_writes_nothing_and_a_damaged_file_is_computed_again(
    tmp_path: Path,
) -> None:
    ReplayCache(tmp_path).store("odometry", {"scale": [1.0, 1.0, 9.7]}, "vp")
    assert ReplayCache(tmp_path, force=True, read_only=True).has("odometry", "vp")  # an estimate: kept
    assert not ReplayCache(tmp_path, force=True).has("odometry", "vp")
    estimate = ReplayCache(tmp_path, read_only=True)
    estimate.get("odometry", ("vp",), lambda: {"scale": [1.0, 1.0, 9.7]})
    assert not estimate.has("odometry", "vp")
    cache = ReplayCache(tmp_path)
    cache.store("odometry", {"scale": [1.0, 1.0, 9.7]}, "vp")
    cache.file("odometry", "vp").write_bytes(b"torn")
    assert cache.load("odometry", "vp") is None
    assert cache.get("odometry", ("vp",), lambda: {"scale": [2.0]})["scale"].tolist() == [2.0]
    assert not list((tmp_path / CACHE_DIR).glob(".*"))  # no temporary file left behind

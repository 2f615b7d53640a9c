"""Ambiguous features: on free floor, spaced apart, same seed same features."""

import numpy as np
import pytest

from lmslam.errors import ConfigError
from lmslam.world.features import FeatureConfig, sample_features
from lmslam.world.manhattan import manhattan_world


def test_features_on_free_floor_and_spaced() -> None:
    occ, _ = manhattan_world()
    xy = sample_features(occ, 96, np.random.default_rng(0), min_separation_m=0.5)
    assert xy.shape == (96, 2) and occ.is_free(xy).all()
    d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
    assert d[np.triu_indices(96, 1)].min() >= 0.5


def test_same_seed_same_features() -> None:
    occ, _ = manhattan_world()
    a = sample_features(occ, 30, np.random.default_rng(3))
    b = sample_features(occ, 30, np.random.default_rng(3))
    c = sample_features(occ, 30, np.random.default_rng(4))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_features_spread_over_the_floor() -> None:
    occ, _ = manhattan_world()
    xy = sample_features(occ, 400, np.random.default_rng(1), min_separation_m=0.0)
    # Uniform by area: each half of the world gets about half of them.
    left = (xy[:, 0] < 19.0).mean()
    assert 0.4 < left < 0.6


def test_clearance_and_impossible_requests() -> None:
    occ, _ = manhattan_world()
    xy = sample_features(occ, 50, np.random.default_rng(0), min_clearance_m=0.8)
    rc = occ.to_cell(xy)
    from scipy import ndimage as ndi

    clear = ndi.distance_transform_edt(np.pad(occ.free, 1))[1:-1, 1:-1] * occ.resolution
    assert (clear[rc[:, 0], rc[:, 1]] >= 0.8).all()
    with pytest.raises(ConfigError, match="features.count"):
        sample_features(occ, 5000, np.random.default_rng(0), min_separation_m=1.0)
    with pytest.raises(ConfigError, match="min_clearance_m"):
        sample_features(occ, 5, np.random.default_rng(0), min_clearance_m=5.0)
    assert sample_features(occ, 0, np.random.default_rng(0)).shape == (0, 2)


def test_count_or_density() -> None:
    assert FeatureConfig(count=7).n_for(1000.0) == 7
    assert FeatureConfig(density_per_m2=0.1).n_for(250.0) == 25
    with pytest.raises(ConfigError, match="features.count"):
        FeatureConfig(count=-1)


@pytest.mark.parametrize("key", ["density_per_m2", "min_separation_m", "min_clearance_m"])
@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_feature_values_must_be_finite(key: str, value: float) -> None:
    """NaN passed ``value < 0``; a NaN or inf density then failed in int(round(...)) naming no key."""
    with pytest.raises(ConfigError) as info:
        FeatureConfig(**{key: value})
    assert info.value.key == f"features.{key}"


def test_zero_stays_valid_for_every_feature_value() -> None:
    assert FeatureConfig(density_per_m2=0.0, min_separation_m=0.0, min_clearance_m=0.0).n_for(100.0) == 0


@pytest.mark.parametrize("n", [20_000, 200_000, 10**8])
def test_a_count_that_cannot_fit_fails_at_once(n: int) -> None:
    """Discs of half the spacing about the features cannot overlap: more than fit is refused before any
    candidate is drawn (200000 took minutes and 10 GB, 10^8 hung)."""
    import time

    occ, _ = manhattan_world()
    start = time.perf_counter()
    with pytest.raises(ConfigError, match="features.count") as info:
        sample_features(occ, n, np.random.default_rng(0), min_separation_m=0.5)
    assert time.perf_counter() - start < 2.0
    msg = str(info.value)
    assert f"cannot place {n} features 0.5 m apart on 868 m^2" in msg and "at most" in msg


@pytest.mark.parametrize(("sep", "res"), [(0.5, 0.1), (0.3, 0.1), (1.0, 0.25), (0.12, 0.1), (3.0, 0.5)])
def test_the_upfront_bound_is_never_below_what_can_be_placed(sep: float, res: float,
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """The bound may only refuse what cannot be placed: neither the dart throwing without it (until it
    stalls) nor the densest packing, a hexagonal lattice, puts more points on the floor."""
    from lmslam.world import features
    from lmslam.world.types import OccupancyMap

    free = np.zeros((int(4 / res), int(6 / res)), dtype=bool)
    free[1:-1, 1:-1] = True
    free[: free.shape[0] // 2, free.shape[1] // 2] = False  # a wall
    occ = OccupancyMap(free=free, resolution=res)
    most = features._most_spaced(free, res, sep)
    with pytest.raises(ConfigError, match=f"at most {most} fit"):
        sample_features(occ, most + 1, np.random.default_rng(0), min_separation_m=sep)
    monkeypatch.setattr(features, "_most_spaced", lambda *args: 10**9)
    with pytest.raises(ConfigError, match="placed") as info:
        sample_features(occ, 2 * most, np.random.default_rng(0), min_separation_m=sep)
    assert int(str(info.value).rsplit("placed ", 1)[1].rstrip(")")) <= most
    for dx, dy in [(0.0, 0.0), (0.3, 0.1), (0.7, 0.5)]:
        row = np.arange(-1.0, 8.0, sep)
        ys = np.arange(-1.0, 6.0, sep * np.sqrt(3) / 2)
        hexes = np.array([(x + (k % 2 / 2 + dx) * sep, y + dy * sep) for k, y in enumerate(ys) for x in row])
        assert occ.is_free(hexes).sum() <= most


def test_a_density_rounds_to_the_nearest_count() -> None:
    assert FeatureConfig(density_per_m2=0.1).n_for(19.0) == 2  # 1.9 features: 2, not 1
    assert FeatureConfig(density_per_m2=0.1).n_for(14.0) == 1  # 1.4: 1


def test_a_count_of_zero_is_valid() -> None:
    assert FeatureConfig(count=0).n_for(100.0) == 0


def test_a_cell_exactly_at_the_clearance_is_allowed() -> None:
    """A 3 x 3 free block walled in: only its centre cell is 2 cells (1.0 m) from an obstacle."""
    from lmslam.world.types import OccupancyMap

    free = np.zeros((5, 5), dtype=bool)
    free[1:4, 1:4] = True
    occ = OccupancyMap(free=free, resolution=0.5)
    xy = sample_features(occ, 3, np.random.default_rng(0), min_separation_m=0.0, min_clearance_m=1.0)
    assert (occ.to_cell(xy) == [2, 2]).all()


@pytest.mark.parametrize("sep", [1.5, 10.0])
def test_one_feature_fits_on_one_free_cell_at_any_spacing(sep: float) -> None:
    """The up-front bound refuses only more than fit: one feature always fits (at most 5 for a spacing of
    1.5 on a 1 m cell, its discs within the 3 x 3 cells about it; 1 for 10, 121 m^2 / (25 pi m^2))."""
    from lmslam.world import features
    from lmslam.world.types import OccupancyMap

    occ = OccupancyMap(free=np.ones((1, 1), dtype=bool), resolution=1.0)
    assert features._most_spaced(occ.free, 1.0, sep) == {1.5: 5, 10.0: 1}[sep]
    xy = sample_features(occ, 1, np.random.default_rng(0), min_separation_m=sep)
    assert xy.shape == (1, 2) and occ.is_free(xy).all()


def test_spacing_keeps_candidates_in_draw_order() -> None:
    """The earlier of two close candidates stays; one already dropped removes nothing."""
    from lmslam.world.features import _spaced

    chain = np.array([[0.0, 0.0], [0.4, 0.0], [0.8, 0.0], [3.0, 0.0]])
    kept = _spaced(chain, np.zeros((0, 2)), 0.5)
    assert kept.tolist() == [[0.0, 0.0], [0.8, 0.0], [3.0, 0.0]]
    kept = _spaced(chain, np.array([[0.0, 0.3]]), 0.5)  # (0, 0) is too near an accepted point
    assert kept.tolist() == [[0.4, 0.0], [3.0, 0.0]]

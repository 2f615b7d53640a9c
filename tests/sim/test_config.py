import pytest

from lmslam.config import from_dict, qualified, to_dict
from lmslam.errors import ConfigError
from lmslam.sim.config import Detector, SimConfig
from lmslam.sim.episode import EpisodeConfig


def test_defaults_follow_the_paper() -> None:
    cfg = SimConfig()
    assert cfg.markers == 5
    assert cfg.detector.radius == 2.0
    assert from_dict(SimConfig, to_dict(cfg)) == cfg


@pytest.mark.parametrize("radius", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_radius_names_the_key(radius: float) -> None:
    with pytest.raises(ConfigError, match=r"detector\.radius"):
        Detector(radius=radius)


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"detector": {"radius": 0}}, "detector.radius"),
        ({"detector": {"radius": 1.0, "min_range": 1.0}}, "detector.min_range"),
        ({"battery": {"capacity_m": -5}}, "battery.capacity_m"),
        ({"step_length": 0}, "step_length"),
        ({"step_length": 1e-6}, "step_length"),  # 1.5e8 poses on the default battery
        ({"markers": -1}, "markers"),
        ({"laser": {"beams": 0}}, "laser.beams"),
        ({"navigation": {"goal_radius_m": 1.0}}, "navigation.goal_radius_m"),
        ({"motion": {"along": -0.1}}, "motion.along"),
        ({"detector": {"colour": "red"}}, "detector.colour"),
    ],
)
def test_bad_values_raise_config_errors(data: dict, key: str) -> None:
    with pytest.raises(ConfigError) as err:
        from_dict(SimConfig, data)
    assert err.value.key == key


@pytest.mark.parametrize(
    ("data", "key"),
    [
        # SlamConfig's check names "robust_scale", EvaluationConfig's "evaluation.relation_every"
        ({"slam": {"robust_scale": -1.0}}, "slam.robust_scale"),
        ({"evaluation": {"relation_every": 0}}, "evaluation.relation_every"),
        ({"sim": {"detector": {"radius": 0}}}, "sim.detector.radius"),
        ({"sim": {"markers": -1}}, "sim.markers"),
    ],
)
def test_a_nested_config_error_names_the_whole_key(data: dict, key: str) -> None:
    with pytest.raises(ConfigError) as err:
        from_dict(EpisodeConfig, data)
    assert err.value.key == key
    with pytest.raises(ConfigError) as err:
        from_dict(EpisodeConfig, data, prefix="episode")
    assert err.value.key == f"episode.{key}"


def test_qualified_joins_where_the_key_and_its_table_overlap() -> None:
    assert qualified("", "runs") == "runs"
    assert qualified("episode.slam", "robust_scale") == "episode.slam.robust_scale"
    assert qualified("episode.evaluation", "evaluation.runs") == "episode.evaluation.runs"
    assert qualified("a.b.c", "b.c.d") == "a.b.c.d"
    assert qualified("a.b", "c.b") == "a.b.c.b"  # no overlap at the joint


def test_small_radii_of_the_experiments_are_valid() -> None:
    for r in (1.0, 0.5, 0.9):
        assert from_dict(SimConfig, {"detector": {"radius": r}}).detector.radius == r


def test_example_config_documents_exactly_the_defaults() -> None:
    from pathlib import Path

    from lmslam.config import load, read_toml
    from lmslam.sim.episode import EpisodeConfig

    path = Path(__file__).resolve().parents[2] / "experiments" / "configs" / "sim-default.toml"
    assert load(EpisodeConfig, path) == EpisodeConfig()
    assert read_toml(path) == to_dict(EpisodeConfig())  # every key is there, none is stale

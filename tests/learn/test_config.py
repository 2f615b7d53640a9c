import pytest

from lmslam.config import from_dict
from lmslam.errors import ConfigError
from lmslam.learn.config import LearnConfig


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"alpha": 1.5}, "alpha"),
        ({"tolerance": 0.0}, "tolerance"),
        ({"min_count": 1}, "min_count"),
        ({"min_fraction": 1.0}, "min_fraction"),
        ({"environments": []}, "environments"),
        ({"environments": ["synthetic", "manhattan"]}, "environments"),
        ({"policy": {"tau": 0.0}}, "policy.tau"),
        ({"improvement": "greedy"}, "improvement"),
        ({"episode": {"sim": {"detector": {"radius": -1.0}}}}, "detector.radius"),
        ({"episode": {"slam": {"association": "bogus"}}}, "episode.slam.association"),
        ({"episode": {"slam": {"association": "no_such_pkg:fn"}}}, "episode.slam.association"),
        ({"nonsense": 1}, "nonsense"),
        ({"seed": -1}, "'seed': a seed must be an integer >= 0"),
        ({"world_seed": -3}, "world_seed"),
        ({"seed": True}, "'seed'"),
        ({"episode": {"sim": {"markers": 0}}}, "'episode.sim.markers': must be >= 1 to learn"),
        ({"environments": ["synthetic"], "synthetic": {"markers": 0}}, "'synthetic.markers': must be >= 1"),
    ],
)
def test_bad_values_name_their_key(data, key):
    with pytest.raises(ConfigError, match=key):
        from_dict(LearnConfig, data)


@pytest.mark.parametrize(
    ("key", "value"),
    [("episodes", 0), ("alpha", 0.0), ("tolerance", float("inf")), ("min_fraction", -0.1),
     ("max_generations", 0), ("patience", 0), ("n_features", -1), ("returns", "reward")],
)
def test_values_just_outside_a_range_name_their_key(key, value):
    with pytest.raises(ConfigError, match=key):
        LearnConfig(**{key: value})


def test_the_shipped_smoke_config_loads_as_a_small_run_of_what_its_comment_says():
    """experiments/configs/learn-smoke.toml, which usage.md times runs with: a bad key there would fail only
    when someone ran it by hand."""
    from pathlib import Path

    from lmslam.config import load

    path = Path(__file__).resolve().parents[2] / "experiments" / "configs" / "learn-smoke.toml"
    config, default = load(LearnConfig, path), LearnConfig()
    assert config.episodes < default.episodes and config.tolerance > default.tolerance  # tiny, loose
    assert config.policy.bins.n_states < default.policy.bins.n_states  # coarse bins

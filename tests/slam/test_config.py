"""SlamConfig: defaults, TOML loading, and a ConfigError naming the key for bad values."""

import pytest

from lmslam.config import from_dict, to_dict
from lmslam.errors import ConfigError
from lmslam.slam import SlamConfig


def test_round_trip_through_plain_data() -> None:
    cfg = SlamConfig(association="jcbb", odometry_noise_scale=(1.0, 1.0, 9.0))
    assert from_dict(SlamConfig, to_dict(cfg)) == cfg


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("confidence", 1.5),
        ("new_feature_confidence", 0.5),  # below confidence
        ("pairing_margin", -1.0),
        ("local_map_scans", 0),
        ("local_map_drift", 0.0),
        ("odometry_noise_scale", [1.0, 0.0, 1.0]),
        ("factorization", "LU"),
        ("optimizer", "newton"),
        ("max_iterations", -1),
        ("association", ""),
    ],
)
def test_bad_values_name_their_key(key: str, value: object) -> None:
    with pytest.raises(ConfigError, match=key):
        from_dict(SlamConfig, {key: value})


def test_a_new_option_at_its_neutral_default_keeps_old_fingerprints(monkeypatch) -> None:
    import lmslam.results
    from lmslam.config import identity
    from lmslam.results import fingerprint
    from lmslam.sim.episode import EpisodeConfig

    plain = identity(SlamConfig())
    assert "local_map_drift" not in plain and plain["local_map_scans"] == 50  # ordinary defaults stay
    assert identity(SlamConfig(local_map_drift=0.3))["local_map_drift"] == 0.3
    # The default episode's fingerprint from before local_map_drift existed (commit dc43b48): finished
    # results keyed by it stay valid after the upgrade (at the numbers' revision of then).
    monkeypatch.setattr(lmslam.results, "NUMBERS_REVISION", 1)
    assert fingerprint(identity(EpisodeConfig())) == "9a45ab4f0d32"


@pytest.mark.parametrize("key", ["local_map_scale", "candidate_slack", "relinearize_threshold",
                                 "wildfire_threshold"])
@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_nan_and_inf_are_rejected_naming_the_key(key: str, value: float) -> None:
    """NaN fails every comparison, so a ``value <= 0`` check let it through to the front and back end."""
    with pytest.raises(ConfigError, match=key) as info:
        from_dict(SlamConfig, {key: value})
    assert info.value.key == key


def test_an_infinite_odometry_noise_scale_is_rejected() -> None:
    with pytest.raises(ConfigError, match="odometry_noise_scale"):
        from_dict(SlamConfig, {"odometry_noise_scale": [1.0, float("inf"), 1.0]})


def test_slam_overrides_from_the_command_line_reject_nan() -> None:
    from lmslam.config import load, parse_override
    from lmslam.sim.episode import EpisodeConfig

    key, value = parse_override("slam.local_map_scale=nan")
    with pytest.raises(ConfigError, match="slam.local_map_scale"):
        load(EpisodeConfig, None, {key: value})

@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("confidence", 0.0),
        ("pairing_margin", float("nan")),
        ("candidate_slack", 0.5),
        ("index_refresh_scans", 0),
        ("relinearize_skip", 0),
    ],
)
def test_values_just_outside_their_range_name_their_key(key: str, value: object) -> None:
    with pytest.raises(ConfigError, match=key):
        from_dict(SlamConfig, {key: value})


def test_the_odometry_noise_scale_has_three_components_when_built_directly() -> None:
    # from_dict checks the tuple's length by its type; SlamConfig itself must too (Python callers)
    for scale in ((1.0, 1.0), (1.0, 1.0, 1.0, 1.0)):
        with pytest.raises(ConfigError, match="must be 3 finite numbers"):
            SlamConfig(odometry_noise_scale=scale)  # type: ignore[arg-type]


def test_the_documented_limits_are_allowed() -> None:
    # 0 iterations: iSAM2's single step; wildfire 0: full back-substitution; equal confidences: one gate
    cfg = SlamConfig(max_iterations=0, wildfire_threshold=0.0, new_feature_confidence=0.95, confidence=0.95,
                     candidate_slack=1.0, relinearize_skip=1, index_refresh_scans=1, local_map_scans=1)
    assert from_dict(SlamConfig, to_dict(cfg)) == cfg

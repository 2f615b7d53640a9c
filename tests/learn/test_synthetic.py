"""SyntheticConfig: every key checked when the config is built, as one ConfigError naming synthetic.<key>."""

import pytest

from lmslam.config import load
from lmslam.errors import ConfigError
from lmslam.learn.config import LearnConfig
from lmslam.learn.synthetic import SyntheticConfig, SyntheticRunner


@pytest.mark.parametrize(
    ("key", "value"),
    [("decisions", -1), ("decisions", 0), ("markers", -1), ("step_m", 0.0), ("step_m", float("nan")),
     ("p_junction", 7.0), ("p_junction", float("nan")), ("p_fail", -0.1), ("p_fail", 1.5),
     ("cover_m", -1.0), ("cover_m", float("inf")), ("junction_cost", float("nan")), ("waste_cost", -1.0),
     ("waste_cost", float("inf")), ("noise", -1.0), ("noise", float("nan")), ("delay_s", float("inf")),
     ("delay_s", -1.0)],
)
def test_bad_values_name_their_key(key: str, value: object) -> None:
    """They reached numpy (a negative noise scale, a negative array size) or time.sleep naming no key."""
    with pytest.raises(ConfigError) as info:
        SyntheticConfig(**{key: value})  # type: ignore[arg-type]
    assert info.value.key == f"synthetic.{key}"
    with pytest.raises(ConfigError) as info:  # as `lmslam learn --set synthetic.KEY=VALUE` loads it
        load(LearnConfig, None, {"environments": ["synthetic"], f"synthetic.{key}": value})
    assert info.value.key == f"synthetic.{key}"


def test_the_edges_stay_valid() -> None:
    config = SyntheticConfig(markers=0, p_junction=1.0, p_fail=0.0, cover_m=0.0, noise=0.0, junction_cost=0.0,
                             waste_cost=0.0)
    assert SyntheticRunner(config).config.p_junction == 1.0

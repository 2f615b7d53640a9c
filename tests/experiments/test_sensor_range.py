"""experiments.sensor_range's config: the detector radii it learns one policy for each."""

import pytest

from experiments.sensor_range import SensorRangeConfig
from lmslam.config import from_dict
from lmslam.errors import ConfigError


@pytest.mark.parametrize("ranges", [[], [-1.0], [2.0, float("nan")], [1.0, 1.0]])
def test_bad_ranges_name_their_key(ranges: list[float]) -> None:
    with pytest.raises(ConfigError, match="'ranges'"):
        from_dict(SensorRangeConfig, {"ranges": ranges})


def test_the_default_ranges_are_the_papers() -> None:
    assert SensorRangeConfig().ranges == (2.0, 1.0, 0.5)

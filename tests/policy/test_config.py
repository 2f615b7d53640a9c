"""The learned policy's configuration: its defaults and the values it refuses."""

import math

import pytest

from lmslam.errors import ConfigError
from lmslam.policy.config import PolicyConfig


def test_the_defaults_are_the_documented_ones() -> None:
    config = PolicyConfig()
    assert (config.tau, config.prior_drop) == (0.5, 0.035)


@pytest.mark.parametrize(
    ("values", "key"),
    [({"tau": 0.0}, "policy.tau"), ({"tau": -1.0}, "policy.tau"), ({"tau": math.nan}, "policy.tau"),
     ({"tau": math.inf}, "policy.tau"),
     ({"prior_drop": -0.01}, "policy.prior_drop"), ({"prior_drop": 1.01}, "policy.prior_drop"),
     ({"prior_drop": math.nan}, "policy.prior_drop")],  # fmt: skip
)
def test_out_of_range_values_name_their_key(values: dict, key: str) -> None:
    with pytest.raises(ConfigError, match=f"config key '{key}'"):
        PolicyConfig(**values)


def test_the_ends_of_the_prior_s_range_are_valid() -> None:
    assert PolicyConfig(prior_drop=0.0).prior_drop == 0.0
    assert PolicyConfig(prior_drop=1.0).prior_drop == 1.0
    assert PolicyConfig(tau=1e-9).tau == 1e-9

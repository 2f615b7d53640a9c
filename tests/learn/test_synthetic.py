"""SyntheticConfig: every key checked when the config is built, as one ConfigError naming synthetic.<key>."""

import dataclasses

import numpy as np
import pytest

from lmslam.config import load
from lmslam.errors import ConfigError
from lmslam.learn.config import LearnConfig
from lmslam.learn.synthetic import SyntheticConfig, SyntheticRunner, drive, synthetic_steps
from lmslam.sim.interfaces import EpisodeInfo
from lmslam.world.types import Place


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


class Dropping:
    """A policy that drops wherever it may (at places of ``where``)."""

    name = "dropping"

    def __init__(self, where=(Place.JUNCTION, Place.CORRIDOR)) -> None:
        self.where = where

    def reset(self, info, rng) -> None:
        pass

    def act(self, state, rng) -> bool:
        return state.place in self.where


def test_e_charges_uncovered_junctions_from_the_cover_distance_on_and_no_waste_at_junctions():
    """All junctions, one marker, dropped at the first: junctions 1..3 m behind it are covered, those at
    4 m (= cover_m) and 5 m are not; a marker dropped at a junction is not wasted."""
    config = SyntheticConfig(decisions=6, markers=1, p_junction=1.0, noise=0.0, cover_m=4.0,
                             junction_cost=2.0, waste_cost=1.0)  # fmt: skip
    r = SyntheticRunner(config)("synthetic", Dropping(), 0)
    assert r.E == 4.0 and r.markers_dropped == 1
    assert len(r.decisions) == 1  # no decision is asked once the markers are used up
    r = SyntheticRunner(dataclasses.replace(config, p_junction=0.0))("synthetic", Dropping(), 0)
    assert r.E == 1.0  # the marker dropped in a corridor is wasted; corridors need no cover


def test_e_to_go_is_e_less_what_was_made_before_each_decision():
    config = SyntheticConfig(decisions=10, markers=4, p_junction=0.5, noise=1.0)
    for seed in range(5):
        made: list[float] = []
        steps = synthetic_steps(config, seed, on_decision=made.append)
        r = drive(steps, Dropping((Place.CORRIDOR,)), EpisodeInfo(markers=4, expected_decisions=10),
                  np.random.default_rng(0))  # fmt: skip
        assert made[0] == 0.0 and r.E_to_go[0] == r.E
        np.testing.assert_allclose(r.E - np.array(made), r.E_to_go, rtol=0, atol=1e-12)
        steps_at = np.arange(len(r.decisions))  # a decision at every step while markers last
        np.testing.assert_allclose(r.decisions[:, 0], 100.0 * (1.0 - steps_at / 10))
    assert r.E_to_go[-1] != r.E_to_go[0]


def test_a_boolean_is_not_a_count():
    with pytest.raises(ConfigError) as info:
        SyntheticConfig(decisions=True)
    assert info.value.key == "synthetic.decisions"

import math

import numpy as np
import pytest

from lmslam.errors import ConfigError
from lmslam.policy import make_policy
from lmslam.policy.place import PlaceParams, PlacePolicy
from lmslam.sim.interfaces import DecisionState, EpisodeInfo
from lmslam.world.types import Place


def at(place: Place, nearest: float = math.inf) -> DecisionState:
    return DecisionState(50.0, 3, nearest, int(place), 0)


def test_drops_at_doorways_once_per_spot() -> None:
    policy = make_policy("doorway")
    rng = np.random.default_rng(0)
    policy.reset(EpisodeInfo(markers=5, expected_decisions=10), rng)
    assert [policy.act(at(p), rng) for p in Place] == [False, True, False, False]
    assert not policy.act(at(Place.DOORWAY, nearest=0.4), rng)  # its marker from an earlier pass is here
    assert policy.act(at(Place.DOORWAY, nearest=1.0), rng)
    assert not policy.act(DecisionState(50.0, 3, math.inf, -1, 0), rng)  # no place known: never


def test_other_places_and_bad_parameters() -> None:
    policy = PlacePolicy(PlaceParams(places=("junction", "doorway"), min_gap_m=0.0))
    rng = np.random.default_rng(0)
    assert [policy.act(at(p, nearest=0.0), rng) for p in Place] == [False, True, False, True]
    assert policy.name == "junction+doorway" and make_policy("doorway").name == "doorway"
    with pytest.raises(ConfigError, match="place.places"):
        PlaceParams(places=("hallway",))
    with pytest.raises(ConfigError, match="place.places"):
        PlaceParams(places=())
    with pytest.raises(ConfigError, match="place.min_gap_m"):
        PlaceParams(min_gap_m=-1.0)


def test_every_place_class_can_be_named() -> None:
    rng = np.random.default_rng(0)
    for place in Place:
        policy = PlacePolicy(PlaceParams(places=(place.name.lower(),)))
        assert [policy.act(at(p), rng) for p in Place] == [p == place for p in Place]

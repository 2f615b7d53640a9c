"""User code as a researcher would write it, outside lmslam: a policy and an association method that the
tests name by import spec (``tests.plugin_examples:...``)."""

from __future__ import annotations

import numpy as np

from lmslam.association import nearest_neighbour
from lmslam.sim.interfaces import DecisionState, EpisodeInfo


class DropAtStart:
    """Drops every marker at the first decision points."""

    name = "drop-at-start"

    def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
        pass

    def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
        return True


def counting_nn(z, z_hat, C, R, confidence=0.95):
    """Nearest neighbour that also counts its calls in the process it runs in (``calls``)."""
    global calls
    calls += 1
    return nearest_neighbour(z, z_hat, C, R, confidence)


def pairs_all_with_the_first(z, z_hat, C, R, confidence=0.95):
    """A method with a bug: every observation gets candidate 0."""
    return np.zeros(len(z), dtype=int)


def pairs_nothing(z, z_hat, C, R, confidence=0.95):
    """Leaves every observation unpaired: E counts no wrong pairing, so what it leaves out must show."""
    return np.full(len(z), -1)


def unfinished(z, z_hat, C, R, confidence=0.95):
    """A method not written yet."""
    raise NotImplementedError("TODO")


def two_arguments(z, z_hat):
    """Not an association method: it cannot take the front end's call."""
    return np.full(len(z), -1)


def broken_factory():
    """A policy factory with a bug."""
    raise RuntimeError("boom")


class RaisesInReset(DropAtStart):
    """A policy with a bug in ``reset``."""

    def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
        raise KeyError("boom")


class RaisesInAct(DropAtStart):
    """A policy with a bug in ``act``."""

    def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
        return 1 // 0 == 0


def many_answers(z, z_hat, C, R, confidence=0.95):
    """A method with a bug: far more answers than observations."""
    return np.zeros(99, dtype=int)


def raises_value_error(z, z_hat, C, R, confidence=0.95):
    """A method with a bug that is no RuntimeError."""
    raise ValueError("bad shapes")


def breaks_down(z, z_hat, C, R, confidence=0.95):
    """A method that meets a broken estimate, as one that calls the toolkit's gating may."""
    from lmslam.association.gating import NotACovariance

    raise NotACovariance("C must be positive semi-definite")


calls = 0
not_callable = 42


class NoReset:
    """A policy without its reset method."""

    name = "no-reset"

    def act(self, state, rng):
        return False


def makes_a_dict():
    """A factory that makes no policy."""
    return {}

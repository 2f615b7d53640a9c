"""episode_figure: a simulated episode on its map, place recognition's loop closures drawn on its path."""

import matplotlib.pyplot as plt

from lmslam.config import replace
from lmslam.plots.episode import episode_figure
from lmslam.policy.baselines import NeverPolicy
from lmslam.sim.episode import EpisodeConfig, run_episode
from tests.sim.maps import manhattan

ENV = manhattan(rows=3, n_features=40, seed=1)


def test_an_episode_with_place_recognition_shows_its_loop_closures() -> None:
    every_step = {"sim.battery.capacity_m": 60.0, "sim.loop_closures.probability": 1.0}
    config = replace(EpisodeConfig(), **every_step)
    result = run_episode(ENV, NeverPolicy(), config, 3)
    assert result.loop_closures > 0
    fig = episode_figure(ENV, result)
    (ax,) = fig.axes
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[:3] == ["true path", "estimated path", "loop closures"]
    plt.close(fig)

"""Beyond the paper: do markers still pay off on a robot that closes loops by itself? The naive deployments
and the heuristics over the same seeds, without and with simulated place recognition
(`lmslam.sim.config.LoopClosures`: back near a place it passed well before, the robot recognises it with
probability P per step, and its scan matcher's relative pose enters the SLAM as a loop closure). A marker is
a loop closure the robot plants; place recognition finds them for free where the route comes back.
Nothing is learned.

    python -m experiments.place_recognition [--quick] [--force] [--workers N] [--out DIR]
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from experiments.common.experiment import main
from experiments.common.variants import SweepConfig, VariantSweep
from lmslam.sim.config import LoopClosures
from lmslam.world.registry import environment_title

#: The journal column of the variants.
COLUMN = "loop_closure_probability"


@dataclasses.dataclass(frozen=True)
class PlaceRecognitionConfig(SweepConfig):
    #: ``sim.loop_closures.probability`` values, the first the reference (0: no place recognition); the
    #: rest of ``episode.sim.loop_closures`` (radius, gap, noise) holds for all of them.
    probabilities: tuple[float, ...] = (0.0, 0.1, 0.5)

    def __post_init__(self) -> None:
        self.check_values("probabilities", self.probabilities, lambda p: LoopClosures(probability=p))
        self.check_left_out({"sim.loop_closures.probability": "probabilities"})
        super().__post_init__()


class PlaceRecognition(VariantSweep):
    name = "place_recognition"
    title = "Beyond the paper: what markers gain on a robot with place recognition"
    config_cls = PlaceRecognitionConfig
    groups = {COLUMN: float}
    columns = ("loop_closures",)

    def variants(self) -> dict[Any, tuple[str, dict[str, Any]]]:
        return {p: (f"P = {p:g}", {"sim.loop_closures.probability": p}) for p in self.config.probabilities}

    def describe(self) -> str:
        lc = self.config.episode.sim.loop_closures
        sx, sy, sh = lc.sigma
        return (
            f"Back within {lc.radius_m:g} m of a place it passed at least {lc.min_gap_m:g} m of travel "
            "earlier, the robot recognises it with probability P per step; its scan matcher's noise is "
            f"({sx:g} m, {sy:g} m, {sh:g} rad)."
        )

    def draw(self, summary: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]) -> dict[str, str]:
        """E and E relative to Never's against P, one figure per environment."""
        from experiments.figures import sweep_curves

        drawn = {}
        for env in meta["environments"]:
            counts = meta["per_episode"]["loop closures"][env]
            sweep_curves(
                summary,
                self.config.evaluation.approaches,
                COLUMN,
                self.config.probabilities,
                self.figure(f"curves-{env}"),
                f"What markers gain in {environment_title(env)} with place recognition "
                f"({self.config.evaluation.runs} runs per point, 95 % CI)",
                "place recognition per step (loop closures per episode)",
                [f"P = {p:g}\n({n:.1f})" for p, n in zip(self.config.probabilities, counts, strict=True)],
                where={"environment": env},
            )
            drawn[f"curves-{env}.png"] = f"Place recognition, {environment_title(env)}"
        return drawn


if __name__ == "__main__":
    raise SystemExit(main(PlaceRecognition))

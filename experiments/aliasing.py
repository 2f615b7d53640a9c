"""Beyond the paper: what markers gain when place recognition is fooled. A robot with place recognition
(`lmslam.sim.config.LoopClosures`, probability P per step) that also aliases places: where it recognises
nothing, it takes the place for another one passed before with ``false_probability`` per step, and closes
a false loop. The naive deployments and the heuristics over the same seeds, without and with aliasing,
in a Gaussian back end and under a robust kernel (which holds the loop closures too). The paper's markers
are uniquely identifiable; places are not. Nothing is learned.

    python -m experiments.aliasing [--quick] [--force] [--workers N] [--out DIR]
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from experiments.common.experiment import main
from experiments.common.variants import SweepConfig, VariantSweep
from lmslam.errors import ConfigError
from lmslam.sim.config import LoopClosures
from lmslam.slam.config import SlamConfig
from lmslam.world.registry import environment_title


@dataclasses.dataclass(frozen=True)
class AliasingConfig(SweepConfig):
    #: ``sim.loop_closures.probability`` in every variant.
    probability: float = 0.1
    #: ``sim.loop_closures.false_probability`` values, each with every kernel; the first with the first
    #: kernel is the reference.
    false_probabilities: tuple[float, ...] = (0.0, 0.01)
    #: ``slam.robust_kernel`` values ("none": Gaussian), at ``robust_scale``.
    kernels: tuple[str, ...] = ("none", "cauchy")
    robust_scale: float = 1.0

    def __post_init__(self) -> None:
        self.check_values("probability", [self.probability], lambda p: LoopClosures(probability=p), least=1)
        def aliasing(f: float) -> LoopClosures:
            return LoopClosures(probability=self.probability, false_probability=f)

        self.check_values("false_probabilities", self.false_probabilities, aliasing, least=1)
        SlamConfig(robust_scale=self.robust_scale)
        self.check_values("kernels", self.kernels, lambda k: SlamConfig(robust_kernel=k), least=1)
        if len(self.false_probabilities) * len(self.kernels) < 2:
            raise ConfigError("false_probabilities", "with the kernels, name at least two variants")
        self.check_left_out({
            "sim.loop_closures.probability": "probability",
            "sim.loop_closures.false_probability": "false_probabilities",
            "slam.robust_kernel": "kernels",
            "slam.robust_scale": "robust_scale",
        })  # fmt: skip
        super().__post_init__()


def variant_tick(false_probability: float, kernel: str) -> str:
    """A variant as the bar chart's axis names it, in words (the tables' "false 0.01, none" is short for
    "false loop closures with probability 0.01 per step, a Gaussian back end")."""
    aliasing = (f"false loops\n{false_probability:g} per step" if false_probability > 0
                else "no false loops\n")  # fmt: skip
    back_end = "Gaussian back end" if kernel == "none" else f"{kernel.capitalize()} kernel"
    return f"{aliasing}\n{back_end}"


class Aliasing(VariantSweep):
    name = "aliasing"
    title = "Beyond the paper: what markers gain when place recognition aliases"
    config_cls = AliasingConfig
    groups = {"aliasing": str}
    columns = ("loop_closures", "false_loop_closures")

    def variants(self) -> dict[Any, tuple[str, dict[str, Any]]]:
        c = self.config
        out = {}
        for k in c.kernels:
            for f in c.false_probabilities:
                label = f"false {f:g}, {k}"
                out[label] = (label, {
                    "sim.loop_closures.probability": c.probability,
                    "sim.loop_closures.false_probability": f,
                    "slam.robust_kernel": k,
                    "slam.robust_scale": c.robust_scale,
                })  # fmt: skip
        return out

    def draw(self, summary: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]) -> dict[str, str]:
        """E per approach and variant, one bar chart per environment."""
        from experiments.figures import grouped_bars

        drawn = {}
        for env in meta["environments"]:
            cells = {(r["aliasing"], r["approach"]): (r["mean"], r["half"]) for r in summary
                     if r["metric"] == "E" and r["environment"] == env}  # fmt: skip
            c, where = self.config, environment_title(env)
            title = f"E in {where}, P = {c.probability:g} ({c.evaluation.runs} runs, 95 % CI)"
            out = self.figure(f"bars-{env}")
            ticks = [variant_tick(o["sim.loop_closures.false_probability"], o["slam.robust_kernel"])
                     for _, o in self.variants().values()]  # fmt: skip
            grouped_bars(cells, meta["variant_labels"], c.evaluation.approaches, out, title, ticks=ticks,
                         xlabel="false loop closures (place recognition aliasing), back end")  # fmt: skip
            drawn[f"bars-{env}.png"] = f"Aliasing, {where}"
        return drawn

    def describe(self) -> str:
        c = self.config
        lc = c.episode.sim.loop_closures
        return (
            f"Place recognition closes a loop with probability {c.probability:g} per step back within "
            f"{lc.radius_m:g} m of a place passed at least {lc.min_gap_m:g} m of travel earlier; where it "
            "recognises nothing, it takes the place for another passed that long before with the false "
            "probability per step, and reports a relative pose as a match looks, as confidently. The kernel "
            f"(scale {c.robust_scale:g}) holds the feature observations and the loop closures; markers stay "
            "Gaussian."
        )


if __name__ == "__main__":
    raise SystemExit(main(Aliasing))

"""Beyond the paper: does a robust back end let the markers gain more? The naive deployments and the
heuristics over the same seeds, with the feature observations in iSAM2 Gaussian and under an M-estimator
(`lmslam.slam.config.SlamConfig.robust_kernel`; markers stay Gaussian). In a Gaussian graph a marker's loop
closure is averaged with the features that were associated wrongly; under a robust kernel it can outvote
them. Nothing is learned.

    python -m experiments.robust_backend [--quick] [--force] [--workers N] [--out DIR]
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from experiments.common.experiment import main
from experiments.common.variants import SweepConfig, VariantSweep
from lmslam.slam.config import SlamConfig


@dataclasses.dataclass(frozen=True)
class RobustBackendConfig(SweepConfig):
    #: ``slam.robust_kernel`` values, the first the reference ("none": Gaussian), at ``robust_scale``.
    kernels: tuple[str, ...] = ("none", "cauchy")
    robust_scale: float = 1.0

    def __post_init__(self) -> None:
        SlamConfig(robust_scale=self.robust_scale)
        self.check_values("kernels", self.kernels, lambda k: SlamConfig(robust_kernel=k))
        self.check_left_out({"slam.robust_kernel": "kernels", "slam.robust_scale": "robust_scale"})
        super().__post_init__()


class RobustBackend(VariantSweep):
    name = "robust_backend"
    title = "Beyond the paper: what markers gain with a robust back end"
    config_cls = RobustBackendConfig
    groups = {"robust_kernel": str}

    def variants(self) -> dict[Any, tuple[str, dict[str, Any]]]:
        scale = self.config.robust_scale
        return {k: (k, {"slam.robust_kernel": k, "slam.robust_scale": scale}) for k in self.config.kernels}

    def describe(self) -> str:
        return (f"The kernels act on the feature observations in iSAM2 (scale {self.config.robust_scale:g}); "
                "markers stay Gaussian.")  # fmt: skip

    def extra_meta(self, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        return {"kernels": list(self.config.kernels), "robust_scale": self.config.robust_scale}


if __name__ == "__main__":
    raise SystemExit(main(RobustBackend))

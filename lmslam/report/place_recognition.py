"""The report's section beyond the paper on what markers gain on a robot with place recognition."""

from __future__ import annotations

from lmslam.report import variants
from lmslam.report.common import Results

#: The section's heading in REPORT.md.
TITLE = "Beyond the paper: what markers gain on a robot with place recognition"
#: The paper's robot closes loops through markers only: this section checks none of its claims.
CHECKS_CLAIMS = False


def section(res: Results) -> tuple[str, list[str]]:
    """Beyond the paper: E relative to Never and the translational error at each probability of place
    recognition, with the loop closures it found per episode and a figure per environment."""
    return variants.section(res, TITLE)

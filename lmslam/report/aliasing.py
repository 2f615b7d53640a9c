"""The report's section beyond the paper on what markers gain when place recognition aliases."""

from __future__ import annotations

from lmslam.report import variants
from lmslam.report.common import Results

#: The section's heading in REPORT.md.
TITLE = "Beyond the paper: what markers gain when place recognition aliases"
#: The paper's robot has no place recognition: this section checks none of its claims.
CHECKS_CLAIMS = False


def section(res: Results) -> tuple[str, list[str]]:
    """Beyond the paper: E relative to Never and the translational error with and without aliasing, in a
    Gaussian and a robust back end, with the loop closures per episode, all and the false ones."""
    return variants.section(res, TITLE)

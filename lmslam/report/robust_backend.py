"""The report's section beyond the paper on what markers gain with a robust back end."""

from __future__ import annotations

from lmslam.report import variants
from lmslam.report.common import Results

#: The section's heading in REPORT.md.
TITLE = "Beyond the paper: what markers gain with a robust back end"
#: The paper has no robust back end: this section checks none of its claims.
CHECKS_CLAIMS = False


def section(res: Results) -> tuple[str, list[str]]:
    """Beyond the paper: E relative to Never and the translational error with each back-end kernel."""
    return variants.section(res, TITLE)

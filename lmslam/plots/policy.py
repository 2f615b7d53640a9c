"""The paper's Fig. 4: a learned policy's p(drop | s) over place class x distance to the nearest marker.

Each cell averages p(drop | s) over the battery and markers-left bins, *weighted by the visits of the
critic that estimated each state* (the counts in ``policy.json``), so the picture shows the policy where
it acts. A learned state is either converged (both actions' confidence intervals within the tolerance:
its row comes from a critic) or still at the prior; a cell with no converged state shows the prior and is
hatched (the paper's "not converged" cell). Red is p(drop) = 1, white 0. A dot marks a cell where the
choice of some state rests on evidence (``SoftmaxPolicy.resolved``; only for files with standard errors).
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lmslam.plots.style import new_figure, save
from lmslam.policy.state import PLACE_LABELS
from lmslam.policy.tabular import SoftmaxPolicy


def policy_grid(policy: SoftmaxPolicy) -> tuple[np.ndarray, np.ndarray]:
    """(p, converged), each (distance bins, place bins): the cells of Fig. 4."""
    shape = policy.bins.shape
    p = policy.p_drop_.reshape(shape)
    decided = np.all(policy.converged, axis=1).reshape(shape)
    visits = np.where(decided, policy.counts.sum(axis=1).reshape(shape), 0).astype(float)
    w = visits.sum(axis=(0, 1))
    weighted = (p * visits).sum(axis=(0, 1)) / np.where(w > 0, w, 1.0)
    return np.where(w > 0, weighted, p.mean(axis=(0, 1))), w > 0


def resolved_grid(policy: SoftmaxPolicy) -> np.ndarray:
    """(distance bins, place bins) bool: some state of the cell has a resolved choice, at the learning
    run's alpha (0.05 when the file does not say)."""
    alpha = float(policy.metadata.get("config", {}).get("alpha", 0.05))
    return np.asarray(policy.resolved(alpha).reshape(policy.bins.shape).any(axis=(0, 1)))


def plot_policies(
    policies: Sequence[SoftmaxPolicy],
    out: str | Path,
    titles: Sequence[str] | None = None,
    suptitle: str | None = None,
) -> Path:
    """Fig. 4 for one or more policies side by side (e.g. one per sensor range), saved as PNG at ``out``.
    Place columns are those any of the policies learned (all when none did)."""
    import matplotlib.colors as mcolors

    grids = [policy_grid(p) for p in policies]
    seen = np.any([g[1].any(axis=0) for g in grids], axis=0)
    cols = np.flatnonzero(seen) if seen.any() else np.arange(len(PLACE_LABELS))
    fig, axes = new_figure(ncols=len(policies), width=2.2 + 0.9 * len(cols), height=4.2)
    cmap = mcolors.LinearSegmentedColormap.from_list("drop", ["white", "red"])
    image = None
    for k, (ax, policy, (cell, converged)) in enumerate(zip(axes, policies, grids, strict=True)):
        labels = policy.bins.labels()["distance"]
        image = ax.imshow(cell[:, cols], cmap=cmap, vmin=0.0, vmax=1.0, origin="lower", aspect="auto")
        resolved = resolved_grid(policy)
        for i in range(cell.shape[0]):
            for j, c in enumerate(cols):
                if not converged[i, c]:
                    ax.add_patch(_hatch(j, i))
                if resolved[i, c]:
                    ax.plot(j, i, "o", color="0.15", ms=4)
        ax.set_xticks(range(len(cols)), [PLACE_LABELS[c] for c in cols])
        ax.set_yticks(range(len(labels)), labels)
        ax.set_xlabel("place class")
        if k == 0:
            ax.set_ylabel("distance to nearest marker")
        if titles is not None:
            ax.set_title(titles[k])
    from mpl_toolkits.axes_grid1 import make_axes_locatable

    cax = make_axes_locatable(axes[-1]).append_axes("right", size="6%", pad=0.12)
    fig.colorbar(image, cax=cax, label="p(drop | s)")
    key = ["hatched: no converged state, the prior's p(drop)"]
    if any(p.q_se is not None for p in policies):
        key.append("dot: a choice there rests on a significant Q difference")
    # wrapped to the figure's width (a 7 pt character is about 1/17 in wide), with room kept below the axes
    lines = textwrap.wrap("; ".join(key), width=int(17 * fig.get_figwidth()))
    fig.text(0.01, 0.01, "\n".join(lines), fontsize=7, va="bottom")
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    out = Path(out)
    save(fig, str(out), bottom=(len(lines) * 9.5 + 4) / 72 / fig.get_figheight())
    return out


def _hatch(x: float, y: float):  # type: ignore[no-untyped-def]
    from matplotlib.patches import Rectangle

    return Rectangle((x - 0.5, y - 0.5), 1.0, 1.0, fill=False, hatch="///", edgecolor="0.4", lw=0.0)

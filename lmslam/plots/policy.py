"""The paper's Fig. 4: a learned policy's p(drop | s) over place class x distance to the nearest marker.

Each cell averages p(drop | s) over the battery and markers-left bins, *weighted by the visits of the
critic that estimated each state* (the counts in ``policy.json``), so the picture shows the policy where
it acts. A learned state is either converged (both actions' confidence intervals within the tolerance:
its row comes from a critic) or still at the prior; a cell with no converged state shows the prior and is
hatched (the paper's "not converged" cell). White is p(drop) = 0; red is the top of the colour scale
(`colour_ceiling`: the paper's 1 where some cell comes near it, else less), and every cell prints its value.
A dot marks a cell where the choice of some state rests on evidence (``SoftmaxPolicy.resolved``; only for
files with standard errors).
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lmslam.plots.style import new_figure, save, wrap_title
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


#: The tops the colour scale of Fig. 4 may have (`colour_ceiling`).
CEILINGS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)


def colour_ceiling(cells: Sequence[np.ndarray]) -> float:
    """The top of Fig. 4's colour scale: the smallest of `CEILINGS` at or above every cell drawn.

    Why not the paper's fixed 0-1: a policy that barely learned stays near its prior, a few per cent, and on
    a 0-1 scale every such cell looks as white as p = 0 (in a quick run every value lay at 0.017-0.043).
    Scaled to the data, the cells can be told apart and read off the colour bar; the scale starts at 0 (white
    still means never dropping), rounds up to a round number that the colour bar names, and is shared by the
    panels so that they compare. A policy that drops for sure somewhere gets the paper's 0-1."""
    top = max((float(np.nanmax(c)) for c in cells if np.isfinite(c).any()), default=1.0)
    return next((c for c in CEILINGS if top <= c + 1e-12), 1.0)


def plot_policies(
    policies: Sequence[SoftmaxPolicy],
    out: str | Path,
    titles: Sequence[str] | None = None,
    suptitle: str | None = None,
    places: Sequence[str] | None = None,
) -> Path:
    """Fig. 4 for one or more policies side by side (e.g. one per sensor range), saved as PNG at ``out``.

    Place columns: ``places`` (names in ``PLACE_LABELS``, e.g. the classes the environment's decision points
    have, hatched where no policy learned them) and every class some policy learned, in ``PLACE_LABELS``
    order; without ``places``, the learned ones (all when none is). Titles are wrapped to their panel."""
    import matplotlib.colors as mcolors

    grids = [policy_grid(p) for p in policies]
    seen = np.any([g[1].any(axis=0) for g in grids], axis=0)
    unknown = sorted(set(places or ()) - set(PLACE_LABELS))
    if unknown:
        raise ValueError(f"places {unknown} are not place classes ({', '.join(PLACE_LABELS)})")
    if places is not None:
        seen = seen | np.isin(np.array(PLACE_LABELS), list(places))
    cols = np.flatnonzero(seen) if seen.any() else np.arange(len(PLACE_LABELS))
    panel = 2.2 + 0.9 * len(cols)
    fig, axes = new_figure(ncols=len(policies), width=panel, height=4.4)
    cmap = mcolors.LinearSegmentedColormap.from_list("drop", ["white", "red"])
    top = colour_ceiling([cell[:, cols] for cell, _ in grids])
    image = None
    for k, (ax, policy, (cell, converged)) in enumerate(zip(axes, policies, grids, strict=True)):
        labels = policy.bins.labels()["distance"]
        image = ax.imshow(cell[:, cols], cmap=cmap, vmin=0.0, vmax=top, origin="lower", aspect="auto")
        resolved = resolved_grid(policy)
        for i in range(cell.shape[0]):
            for j, c in enumerate(cols):
                if not converged[i, c]:
                    ax.add_patch(_hatch(j, i))
                if resolved[i, c]:
                    ax.plot(j, i + 0.28, "o", color="0.15", ms=4)
                ax.text(j, i, _value(cell[i, c], top), ha="center", va="center", fontsize=7,
                        bbox={"facecolor": "white", "alpha": 0.85, "lw": 0, "pad": 1.5})  # fmt: skip
        ax.set_xticks(range(len(cols)), [PLACE_LABELS[c] for c in cols])
        ax.set_yticks(range(len(labels)), labels)
        ax.set_xlabel("place class")
        if k == 0:
            ax.set_ylabel("distance to nearest marker")
        if titles is not None:
            ax.set_title(wrap_title(titles[k], panel, 9), fontsize=9)
    from mpl_toolkits.axes_grid1 import make_axes_locatable

    cax = make_axes_locatable(axes[-1]).append_axes("right", size="6%", pad=0.12)
    scale = "0-1" if top == 1.0 else f"scale 0-{top:g}, not the paper's 0-1"
    fig.colorbar(image, cax=cax, label=f"p(drop | s) ({scale})")
    key = ["hatched: no converged state, the prior's p(drop)"]
    if any(p.q_se is not None for p in policies):
        key.append("dot: a choice there rests on a significant Q difference")
    # wrapped to the figure's width (a 7 pt character is about 1/17 in wide), with room kept below the axes
    lines = textwrap.wrap("; ".join(key), width=int(17 * fig.get_figwidth()))
    fig.text(0.01, 0.01, "\n".join(lines), fontsize=7, va="bottom")
    if suptitle:
        fig.suptitle(wrap_title(suptitle, fig.get_figwidth(), 10), fontsize=10)
    out = Path(out)
    save(fig, str(out), bottom=(len(lines) * 9.5 + 4) / 72 / fig.get_figheight())
    return out


def _value(p: float, top: float) -> str:
    """A cell's p(drop | s) as printed in it: three decimals on a scale below 0.1, else two."""
    return f"{p:.3f}" if top < 0.1 else f"{p:.2f}"


def _hatch(x: float, y: float):  # type: ignore[no-untyped-def]
    from matplotlib.patches import Rectangle

    return Rectangle((x - 0.5, y - 0.5), 1.0, 1.0, fill=False, hatch="///", edgecolor="0.4", lw=0.0)

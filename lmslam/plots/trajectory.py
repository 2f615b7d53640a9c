"""Estimated path and map in the style of the paper's Fig. 5 (features blue, markers red triangles)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from lmslam.plots import style


def plot_estimate(
    ax: Any,
    path: ArrayLike,
    features: ArrayLike,
    markers: Mapping[int, ArrayLike] | None = None,
    true_path: ArrayLike | None = None,
    title: str | None = None,
    loops: ArrayLike | None = None,
) -> Any:
    """Draw an estimated ``path`` (T, >=2), its ``features`` (q, 2), optional ``markers`` {id: xy}, a
    reference ``true_path`` and ``loops`` (K, 2), the pose index pairs of loop closures, on ``ax``; returns
    ``ax``. Axes are metres, equal aspect."""
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[1] < 2:
        raise ValueError(f"path must have shape (T, 2) or (T, 3), got {p.shape}")
    if true_path is not None:
        t = np.asarray(true_path, dtype=float)
        ax.plot(t[:, 0], t[:, 1], label="true path", **style.PATH_TRUE)
    ax.plot(p[:, 0], p[:, 1], label="estimated path", **style.PATH)
    if loops is not None:
        draw_loop_closures(ax, p, loops)
    f = np.asarray(features, dtype=float).reshape(-1, 2)
    if len(f):
        ax.scatter(f[:, 0], f[:, 1], label="features", **style.FEATURE)
    if markers:
        m = np.array([np.asarray(xy, dtype=float) for xy in markers.values()]).reshape(-1, 2)
        ax.scatter(m[:, 0], m[:, 1], label="markers", **style.MARKER)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title, fontsize=9)
    ax.legend(loc="best", fontsize=7, frameon=False)
    return ax


def draw_loop_closures(ax: Any, path: ArrayLike, pairs: ArrayLike, false: ArrayLike | None = None) -> None:
    """The loop closures ``pairs`` (K, 2), pose index pairs into ``path`` (T, >=2), as one line whose
    segments NaN rows keep apart (one legend entry, one artist however many there are); those ``false``
    marks (simulated perceptual aliasing's) as a second, red line."""
    p, ij = np.asarray(path, dtype=float), np.asarray(pairs, dtype=int).reshape(-1, 2)
    wrong = np.zeros(len(ij), bool) if false is None else np.asarray(false, dtype=bool)
    for mine, label, look in ((~wrong, "loop closures", style.LOOP_CLOSURE),
                              (wrong, "false loop closures", style.FALSE_LOOP_CLOSURE)):  # fmt: skip
        if mine.any():
            gaps = np.full((int(mine.sum()), 1, 2), np.nan)
            ends = np.concatenate([p[ij[mine]][:, :, :2], gaps], axis=1).reshape(-1, 2)
            ax.plot(ends[:, 0], ends[:, 1], label=label, **look)

"""An environment drawn in the style of the paper's Fig. 2: free space coloured by place class, walls
black, features blue, deployed markers red triangles, the robot's path grey."""

from __future__ import annotations

from typing import Any

import numpy as np

from lmslam.plots import style
from lmslam.world.types import NO_PLACE, Environment, Place


def place_image(env: Environment) -> np.ndarray:
    """RGB float (H, W, 3), row 0 at the bottom: class colours on free cells, black on the walls that
    bound them, white elsewhere."""
    from matplotlib.colors import to_rgb
    from scipy import ndimage as ndi

    free = env.map.free
    img = np.ones(free.shape + (3,))
    for cls in Place:
        img[env.places == cls] = to_rgb(style.PLACE_COLORS[int(cls)])
    unclassified = free & (env.places == NO_PLACE)
    img[unclassified] = (0.85, 0.85, 0.85)
    wall = ~free & ndi.binary_dilation(free, structure=np.ones((3, 3), bool))
    img[wall] = (0.0, 0.0, 0.0)
    return img


def plot_environment(env: Environment, ax: Any = None, path: np.ndarray | None = None,
                     markers: np.ndarray | None = None, features: np.ndarray | None = None,
                     legend: bool = True, title: str | None = None) -> Any:
    """Draw ``env`` on ``ax`` (a new figure when None) and return the axes.

    ``features`` (n, 2) world xy, default ``env.features`` (pass an empty array to hide them);
    ``markers`` (k, 2) deployed markers; ``path`` (T, >=2) robot poses, only x and y are drawn.
    """
    if ax is None:
        _, axes = style.new_figure(width=7.2, height=6.0 * env.map.shape[0] / max(env.map.shape[1], 1) + 0.8)
        ax = axes[0]
    h, w = env.map.shape
    x0, y0 = env.map.origin_xy
    res = env.map.resolution
    ax.imshow(place_image(env), origin="lower", interpolation="nearest",
              extent=(x0, x0 + w * res, y0, y0 + h * res))
    if path is not None and len(path):
        path = np.asarray(path, dtype=float)
        ax.plot(path[:, 0], path[:, 1], **style.PATH)
    feats = env.features if features is None else np.asarray(features, dtype=float).reshape(-1, 2)
    if len(feats):
        ax.scatter(feats[:, 0], feats[:, 1], **style.FEATURE)
    if markers is not None and len(markers):
        markers = np.asarray(markers, dtype=float).reshape(-1, 2)
        ax.scatter(markers[:, 0], markers[:, 1], **style.MARKER)
    if legend:
        from matplotlib.patches import Patch

        present = [c for c in Place if np.any(env.places == c)]
        handles = [Patch(color=style.PLACE_COLORS[int(c)], label=style.PLACE_NAMES[int(c)]) for c in present]
        if handles:
            ax.legend(
                handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=8
            )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(env.meta.get("label", env.name) if title is None else title)
    ax.set_aspect("equal")
    return ax

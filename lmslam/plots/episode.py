"""One simulated episode on its map: what ``lmslam simulate --plot`` writes and the Gymnasium env renders."""

from __future__ import annotations

from typing import Any

import numpy as np

from lmslam.plots import style
from lmslam.plots.trajectory import draw_loop_closures


def episode_figure(environment: Any, result: Any | None = None) -> Any:
    """The map with the true (dashed) and estimated (grey) paths, the loop closures of place recognition
    (green; red dashed: perceptual aliasing's), true features (open circles), estimated features (blue) and
    the markers' true (outlined) and estimated (red) positions; the map alone when ``result`` is None (no
    episode has ended yet). The caller saves or closes the figure."""
    from lmslam.world import environment_title

    occ = environment.map
    height = 6.0 * occ.size_m[1] / max(occ.size_m[0], 1e-9)
    fig, (ax,) = style.new_figure(width=7.6, height=height)  # the map 6 wide, and the legend
    x0, y0 = occ.origin_xy
    w, h = occ.size_m
    ax.imshow(np.where(occ.free, 1.0, 0.75), cmap="gray", vmin=0, vmax=1, origin="lower",
              extent=(x0, x0 + w, y0, y0 + h), interpolation="nearest")  # fmt: skip
    shown = [np.array([[x0, y0], [x0 + w, y0 + h]])]  # the map, and the estimates drift took beyond it
    if result is not None:
        _draw(ax, result)
        estimates = (result.est_path[:, :2], result.features_est, result.markers_est)
        shown += [np.asarray(p, dtype=float).reshape(-1, 2) for p in estimates if len(p)]
        # a policy's name when the result has one (an agent's episode in the Gymnasium env has none)
        name = ", ".join(filter(None, (environment_title(result.environment), result.policy)))
        ax.set_title(f"{name}: E = {result.E:g}, seed {result.seed}")
    else:
        ax.set_title(environment_title(environment.name))
    lo, hi = np.min([p.min(axis=0) for p in shown], axis=0), np.max([p.max(axis=0) for p in shown], axis=0)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return fig


def _draw(ax: Any, result: Any) -> None:
    ax.plot(result.true_path[:, 0], result.true_path[:, 1], label="true path", **style.PATH_TRUE)
    if len(result.est_path):
        ax.plot(result.est_path[:, 0], result.est_path[:, 1], label="estimated path", **style.PATH)
        draw_loop_closures(ax, result.est_path, result.loop_pose, result.loop_false)
    ax.scatter(result.features_true[:, 0], result.features_true[:, 1], label="true features",
               **style.FEATURE_TRUE)  # fmt: skip
    if len(result.features_est):
        ax.scatter(result.features_est[:, 0], result.features_est[:, 1], label="estimated features",
                   **style.FEATURE)  # fmt: skip
    if len(result.markers_true):
        ax.scatter(result.markers_true[:, 0], result.markers_true[:, 1], marker="^", s=60,
                   facecolors="none", edgecolors="darkred", zorder=4, label="true markers")  # fmt: skip
        ax.scatter(result.markers_est[:, 0], result.markers_est[:, 1], label="estimated markers",
                   **style.MARKER)  # fmt: skip
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)


def figure_pixels(fig: Any) -> np.ndarray:
    """The figure drawn as an (H, W, 3) uint8 RGB array (Gymnasium's ``rgb_array``), then closed."""
    import matplotlib.pyplot as plt

    style.layout(fig)
    fig.canvas.draw()
    rgb = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()
    plt.close(fig)
    return rgb

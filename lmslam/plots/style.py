"""The paper's drawing conventions, in one place: features blue circles, markers red triangles, path grey."""

from __future__ import annotations

from pathlib import Path
from typing import Any

FEATURE = {"color": "tab:blue", "marker": "o", "s": 14, "linewidths": 0, "zorder": 3}
FEATURE_TRUE = {"facecolors": "none", "edgecolors": "0.3", "marker": "o", "s": 18, "zorder": 2}
MARKER = {"color": "red", "marker": "^", "s": 60, "edgecolors": "darkred", "zorder": 4}
PATH = {"color": "0.55", "linewidth": 0.8, "zorder": 1}
PATH_TRUE = {"color": "black", "linewidth": 0.6, "linestyle": "--", "zorder": 1}
LOOP_CLOSURE = {"color": "tab:green", "linewidth": 0.6, "alpha": 0.7, "zorder": 2}
FALSE_LOOP_CLOSURE = {"color": "tab:red", "linewidth": 0.8, "alpha": 0.8, "linestyle": "--", "zorder": 2}
#: Place classes coloured as in the paper's Fig. 2 (corridors yellow, doorways orange, rooms blue).
PLACE_COLORS = {0: "#9ecae1", 1: "#fd8d3c", 2: "#fee391", 3: "#74c476"}
PLACE_NAMES = {0: "room", 1: "doorway", 2: "corridor", 3: "junction"}


def new_figure(ncols: int = 1, width: float = 5.0, height: float = 4.5, nrows: int = 1) -> tuple[Any, Any]:
    """A figure with ``nrows`` x ``ncols`` equal-aspect axes (row by row, in one flat array), using the
    non-interactive backend; ``width`` and ``height`` are one panel's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows), squeeze=False)
    for ax in axes.flat:
        ax.set_aspect("equal")
    return fig, axes.ravel()


#: What would make the files of identical runs differ: the creation date a PDF or SVG records, and, in
#: SVG, ids drawn at random unless salted. PostScript records its date whatever the metadata (``_undate``).
_UNDATED = {".pdf": {"CreationDate": None}, ".svg": {"Date": None}}
_POSTSCRIPT = (".eps", ".ps")


def _undate(path: Path) -> None:
    """Drop the ``%%CreationDate`` comment matplotlib writes into PostScript (an optional DSC comment)."""
    lines = path.read_bytes().split(b"\n")
    path.write_bytes(b"\n".join(line for line in lines if not line.startswith(b"%%CreationDate:")))


def wrap_title(title: str, inches: float, points: float) -> str:
    """``title``, each of its lines wrapped to ``inches`` at ``points`` (a character is about half a point
    size wide; 0.9 of the width, for the panel's margins): matplotlib cuts a long title off at the edge."""
    import textwrap

    width = max(int(0.9 * inches * 72 / (0.55 * points)), 10)
    return "\n".join(part for line in title.split("\n") for part in textwrap.wrap(line, width) or [""])


def overflow(fig: Any) -> float:
    """How far (inches) the figure's drawn artists reach beyond its edges, the farthest side; 0 when
    nothing is clipped."""
    box = fig.get_tightbbox()
    width, height = fig.get_size_inches()
    return max(0.0, -box.x0, -box.y0, box.x1 - width, box.y1 - height)


def layout(fig: Any, bottom: float = 0.0) -> None:
    """``tight_layout``, again while something still sticks out of the figure (at most 3 times).

    An equal-aspect axes fills its box in one direction only. ``tight_layout`` measures the labels and an
    outside legend as they are drawn, inside the box, then widens the box to the figure's edge; the axes,
    now filling it the other way, carries them past the edge (a tall map's "y [m]" and legend were cut
    off). A second pass measures them where they now are. A figure that fits after one pass is unchanged."""
    for _ in range(3):
        fig.tight_layout(rect=(0.0, bottom, 1.0, 1.0))
        if overflow(fig) <= 0.0:
            return


def save(fig: Any, path: str, pdf: bool = False, bottom: float = 0.0) -> None:
    """Save the figure as PNG at ``path``; with ``pdf=True`` also a vector PDF beside it (for papers).
    ``bottom``: the share of the height kept free below the axes (for a key set with ``fig.text``). The same
    figure gives the same bytes, whenever it is drawn."""
    import matplotlib
    import matplotlib.pyplot as plt

    layout(fig, bottom)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with matplotlib.rc_context({"svg.hashsalt": "lmslam"}):
        fig.savefig(path, dpi=150, metadata=_UNDATED.get(Path(path).suffix.lower()))
        if Path(path).suffix.lower() in _POSTSCRIPT:
            _undate(Path(path))
        if pdf:
            fig.savefig(Path(path).with_suffix(".pdf"), metadata=_UNDATED[".pdf"])
    plt.close(fig)

"""The learning curve: E of every episode and the running mean E of the actor that produced it, with the
points where a critic converged and became the actor."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from lmslam.errors import DataFormatError
from lmslam.plots.style import new_figure, save
from lmslam.results import plural


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """The numeric columns of a learning ``log.csv`` as arrays (non-numeric columns as strings)."""
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return {}
    out: dict[str, np.ndarray] = {}
    for key in rows[0]:
        values = [r[key] for r in rows]
        try:
            out[key] = np.array([float(v) if v != "" else np.nan for v in values])
        except ValueError:
            out[key] = np.array(values)
    for key in ("episode", "generation", "E", "failed", "actor_mean_E"):
        if key not in out:
            raise DataFormatError(path, 1, f"not a learning log: no column {key!r}")
    return out


def learning_title(log: dict[str, np.ndarray], run: str | None = None, stop_reason: str | None = None) -> str:
    """The curve's title: the run (its folder's name, say), the environments it learned in (as the log
    names them, in order of appearance), the episodes and why it stopped."""
    first = f"Learning curve: {run}" if run else "Learning curve"
    envs = list(dict.fromkeys(str(e) for e in log.get("environment", [])))
    parts = [", ".join(envs)] if envs else []
    if log:
        parts.append(plural(len(log["episode"]), "episode"))
    if stop_reason:
        parts.append(f"stopped: {stop_reason}")
    return f"{first}\n{'; '.join(parts)}" if parts else first


def plot_learning_curve(
    log: dict[str, np.ndarray], out: str | Path, run: str | None = None, stop_reason: str | None = None
) -> Path:
    """Episodes vs E (dots) and the current actor's running mean E (line); saved as PNG at ``out``, titled
    by `learning_title`. The E axis starts a little below 0, so that episodes with E = 0 show as dots above
    the axis rather than on it."""
    fig, (ax,) = new_figure(width=7.0, height=4.0)
    ax.set_aspect("auto")
    if log:
        ep, e, ok = log["episode"], log["E"], log["failed"] == 0
        ax.scatter(ep[ok], e[ok], s=6, color="0.55", lw=0, label="E of an episode", zorder=2)
        switches = ep[1:][np.diff(log["generation"]) > 0]
        actor = "mean E of the " + ("current actor" if len(switches) else "actor (no critic became actor)")
        ax.plot(ep, log["actor_mean_E"], color="tab:red", lw=1.4, label=actor, zorder=3)
        for i, x in enumerate(switches):
            ax.axvline(x, color="0.3", lw=0.6, ls="--", label="critic becomes actor" if i == 0 else None)
        if (~ok).any():
            ax.plot([], [], " ", label=f"{plural(int((~ok).sum()), 'failed episode')} (not shown)")
        top = 1.0  # every E zero: a flat line near the bottom
        if ok.any():  # a few outliers should not flatten the curve
            top = max(float(np.percentile(e[ok], 99)), float(np.nanmax(log["actor_mean_E"])))
            top = 1.15 * top if top > 0 else 1.0
        ax.set_ylim(-0.04 * top, top)
        ax.axhline(0.0, color="0.85", lw=0.6, zorder=1)
        ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel("episode")
    ax.set_ylabel("wrong correspondences E")
    ax.set_title(learning_title(log, run, stop_reason), fontsize=9)
    out = Path(out)
    save(fig, str(out))
    return out

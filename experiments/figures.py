"""Figures the experiments share: bars of the errors per approach with 95 % CIs (Fig. 3, Table I, Victoria
Park), E against a swept setting (marker_benefit's odometry noise, place recognition) and against the marker
returns (marker_benefit), and estimated maps side by side (Fig. 1, Fig. 5), in the paper's conventions
(``lmslam.plots.style``: features blue, markers red triangles, path grey). Each is saved as PNG and PDF."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from experiments.common.tables import METRIC_LABELS, approach_label
from lmslam.plots import style
from lmslam.stats import mean_ci

#: One colour per approach, the same in every figure; ours in the markers' red.
APPROACH_COLORS = {
    "ours": "#d62728",
    "density": "#ff7f0e",
    "uncertainty": "#bcbd22",
    "always": "#1f77b4",
    "equidistant": "#2ca02c",
    "random": "#9467bd",
    "never": "#7f7f7f",
}


def error_bars(
    summary: Sequence[Mapping[str, Any]],
    approaches: Sequence[str],
    metrics: Sequence[str],
    out: str,
    title: str,
    where: Mapping[str, Any] | None = None,
    paper: Mapping[str, Mapping[str, float]] | None = None,
    reference: str = "never",
) -> str:
    """One panel per metric, one bar per approach: the mean with its 95 % CI as error bar (no bar where an
    approach has a single run). ``where`` selects summary rows (e.g. ``{"association": "nn"}``).

    ``paper`` (approach -> metric -> value) adds a second row: each metric relative to ``reference``'s,
    with the paper's ratios as black diamonds. The paper's robot and environments are not ours, so its
    absolute values would only set the scale; what the two can share is how much each approach gains."""
    where = where or {}
    rows = {(r["approach"], r["metric"]): r for r in summary if all(r.get(k) == v for k, v in where.items())}
    present = [a for a in approaches if any((a, m) in rows for m in metrics)]
    relative = bool(paper) and reference in present
    fig, axes = style.new_figure(ncols=len(metrics), nrows=2 if relative else 1,
                                 width=max(2.6, 0.55 * len(present) + 1.2), height=3.6)  # fmt: skip
    x = np.arange(len(present))
    for k, metric in enumerate(metrics):
        means = np.array([rows[(a, metric)]["mean"] if (a, metric) in rows else np.nan for a in present])
        halves = np.array([rows[(a, metric)]["half"] if (a, metric) in rows else np.nan for a in present])
        _bars(axes[k], x, means, halves, present, METRIC_LABELS.get(metric, metric))
        if not relative:
            continue
        assert paper is not None
        scale = means[present.index(reference)]
        ax = axes[len(metrics) + k]
        name = METRIC_LABELS.get(metric, metric).split(" [")[0]  # a ratio has no unit
        ylabel = f"{name} / {approach_label(reference)}'s"
        _bars(ax, x, _over(means, scale), _over(halves, scale), present, ylabel)
        pv = np.array([paper.get(a, {}).get(metric, np.nan) for a in present])
        pv = pv / paper.get(reference, {}).get(metric, np.nan)
        if np.isfinite(pv).any():
            ax.scatter(x, pv, marker="D", s=22, color="black", zorder=4, label="paper")
            ax.legend(fontsize=7, frameon=False, loc="best")
        ax.axhline(1.0, color=APPROACH_COLORS["never"], lw=0.8, zorder=1)
    if relative:
        ref = approach_label(reference)
        title += (f"\nbelow: relative to {ref}'s mean (bars: each approach's CI divided by that mean); "
                  "diamonds: the paper's, relative to its own")  # fmt: skip
    fig.suptitle(style.wrap_title(title, fig.get_figwidth(), 10), fontsize=10)
    style.save(fig, out, pdf=True)
    return out


def _over(value: Any, reference: float) -> Any:
    """``value / reference``, NaN (nothing drawn) where the reference is not positive: no ratio to a 0."""
    return np.asarray(value, dtype=float) / reference if reference > 0 else np.full(np.shape(value), np.nan)


def _bars(ax: Any, x: np.ndarray, means: np.ndarray, halves: np.ndarray, approaches: Sequence[str],
          ylabel: str) -> None:  # fmt: skip
    """One bar per approach in its colour, with its CI half-width as error bar where it is finite."""
    ax.set_aspect("auto")
    ax.bar(x, means, color=[APPROACH_COLORS.get(a, "0.5") for a in approaches], width=0.7, zorder=2)
    ok = np.isfinite(halves)
    ax.errorbar(x[ok], means[ok], yerr=halves[ok], fmt="none", ecolor="black", capsize=3, lw=1, zorder=3)
    ax.set_xticks(x, [approach_label(a) for a in approaches], rotation=40, ha="right", fontsize=8)
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", color="0.9", zorder=0)
    ax.set_ylim(bottom=0)


def grouped_bars(
    cells: Mapping[tuple[str, str], tuple[float, float]],
    groups: Sequence[str],
    approaches: Sequence[str],
    out: str,
    title: str,
    ylabel: str = "E",
    paper: Mapping[tuple[str, str], float] | None = None,
    reference: str = "never",
    ticks: Sequence[str] | None = None,
    xlabel: str = "",
) -> str:
    """Bars per group (e.g. environment) and approach: ``cells[(group, approach)] = (mean, CI half-width)``
    (NaN half: no error bar). ``paper[(group, approach)]`` adds a second panel: each mean relative to
    ``reference``'s in its group, with the paper's ratios as black diamonds (as in `error_bars`).
    ``ticks``: the groups as the axis names them (the groups themselves without), ``xlabel`` under it."""
    relative = bool(paper) and reference in approaches
    # wide enough for the titles' words however few the bars
    fig, axes = style.new_figure(width=max(4.0, 1.6 + 0.18 * len(groups) * len(approaches)), height=3.8,
                                 nrows=2 if relative else 1)  # fmt: skip
    panel = fig.get_figwidth() - 0.7  # the axes' width
    nan = (np.nan, np.nan)
    _grouped(axes[0], cells, groups, approaches, ylabel)
    axes[0].set_title(style.wrap_title(title, panel, 9), fontsize=9)
    for ax in axes:
        ax.set_xticks(range(len(groups)), list(ticks or groups), fontsize=8)
        ax.set_xlabel(xlabel, fontsize=8)
    if relative:
        assert paper is not None
        ref = {g: cells.get((g, reference), nan)[0] for g in groups}
        scaled = {(g, a): (_over(m, ref[g]), _over(h, ref[g])) for (g, a), (m, h) in cells.items()
                  if g in ref}  # fmt: skip
        _grouped(axes[1], scaled, groups, approaches, f"{ylabel} / {approach_label(reference)}'s",
                 {(g, a): v / paper.get((g, reference), np.nan) for (g, a), v in paper.items()})  # fmt: skip
        axes[1].axhline(1.0, color=APPROACH_COLORS["never"], lw=0.8, zorder=1)
        relative_title = (f"Relative to {approach_label(reference)}'s mean in the same environment (bars: "
                          "each approach's CI divided by that mean); diamonds: the paper's")  # fmt: skip
        axes[1].set_title(style.wrap_title(relative_title, panel, 9), fontsize=9)
    style.save(fig, out, pdf=True)
    return out


def _grouped(ax: Any, cells: Mapping[tuple[str, str], tuple[float, float]], groups: Sequence[str],
             approaches: Sequence[str], ylabel: str,
             diamonds: Mapping[tuple[str, str], float] | None = None) -> None:  # fmt: skip
    """One panel of `grouped_bars`: the approaches' bars side by side in each group."""
    ax.set_aspect("auto")
    w = 0.8 / len(approaches)
    x = np.arange(len(groups))
    for k, a in enumerate(approaches):
        xs = x + (k - (len(approaches) - 1) / 2) * w
        mean = np.array([cells.get((g, a), (np.nan, np.nan))[0] for g in groups])
        half = np.array([cells.get((g, a), (np.nan, np.nan))[1] for g in groups])
        label = None if diamonds else approach_label(a)  # the panel above names the colours
        ax.bar(xs, mean, w, color=APPROACH_COLORS.get(a, "0.5"), label=label, zorder=2)
        ok = np.isfinite(half)
        ax.errorbar(xs[ok], mean[ok], yerr=half[ok], fmt="none", ecolor="black", capsize=2, lw=0.8, zorder=3)
        if diamonds:
            pv = np.array([diamonds.get((g, a), np.nan) for g in groups])
            ax.scatter(xs, pv, marker="D", s=14, color="black", zorder=4, label="paper" if k == 0 else None)
    ax.set_xticks(x, list(groups), fontsize=8)
    ax.set_ylabel(ylabel)
    tops = [m + (h if np.isfinite(h) else 0.0) for m, h in cells.values() if np.isfinite(m)]
    tops += [v for v in (diamonds or {}).values() if np.isfinite(v)]
    # as many legend columns as the panel's width holds (about 1.3 inches each), room above for its rows
    entries = 1 if diamonds else len(approaches)
    columns = max(1, min(4, entries, int((ax.get_figure().get_figwidth() - 0.7) / 1.3)))
    ax.set_ylim(0, (1.0 + 0.1 * math.ceil(entries / columns)) * max(tops, default=0.0) or 1.0)
    ax.grid(axis="y", color="0.9", zorder=0)
    ax.legend(fontsize=7, frameon=False, ncol=columns)


#: The key of the ratio panels' error bars (`sweep_curves`): what the interval is of, and what it leaves out.
RATIO_BARS = "bars: 95 % CI of each approach's mean E, divided by Never's mean E (Never's own CI left out)"


def sweep_curves(
    summary: Sequence[Mapping[str, Any]],
    approaches: Sequence[str],
    column: str,
    values: Sequence[Any],
    out: str,
    title: str,
    xlabel: str,
    ticks: Sequence[str],
    note: str = RATIO_BARS,
    paper_ratio: Mapping[str, float] | None = None,
    where: Mapping[str, Any] | None = None,
) -> str:
    """Two panels over one numeric setting swept (``column``'s ``values``, equally spaced, as ``ticks``):
    E per approach with its 95 % CI, and E relative to Never's under the same value (``note`` heads it),
    each approach's CI divided by Never's mean as error bars, side by side (shaded bands of six approaches
    overlap into one block). ``paper_ratio`` (approach -> ratio) draws the paper's ratios as dashed lines in
    the approach's colour, each named in the legend, so the gap between the paper's regime and ours is one
    glance. The ratio axis reaches the highest bar and line: nothing is cut off. ``where`` selects summary
    rows."""
    paper, where = paper_ratio or {}, where or {}
    rows = {(float(r[column]), r["approach"]): r for r in summary
            if r["metric"] == "E" and all(r.get(k) == v for k, v in where.items())}  # fmt: skip
    xs = np.arange(len(values), dtype=float)
    fig, (left, right) = style.new_figure(ncols=2, width=4.4, height=3.8)
    tops = [1.0, *paper.values()]
    shown = [a for a in approaches if a != "never"]
    for k, a in enumerate(approaches):
        cells = [rows.get((float(v), a)) for v in values]
        mean = np.array([c["mean"] if c else np.nan for c in cells])
        half = np.array([c["half"] if c else np.nan for c in cells])
        ratio = np.array([c["ratio_to_reference"] if c else np.nan for c in cells])
        color = APPROACH_COLORS.get(a, "0.5")
        dodge = xs + 0.06 * (k - (len(approaches) - 1) / 2)  # side by side, so the CIs stay readable
        left.errorbar(dodge, mean, yerr=np.nan_to_num(half), color=color, marker="o", ms=3, capsize=2, lw=1,
                      label=approach_label(a))  # fmt: skip
        if a == "never":
            continue
        scale = np.divide(ratio, mean, out=np.full_like(ratio, np.nan), where=mean > 0)  # 1 / Never's E
        spread = np.nan_to_num(half * scale)
        dodge = xs + 0.07 * (shown.index(a) - (len(shown) - 1) / 2)
        right.errorbar(dodge, ratio, yerr=spread, color=color, marker="o", ms=3, capsize=2, lw=0.9,
                       elinewidth=0.8)  # fmt: skip
        tops += [float(t) for t in ratio + spread if np.isfinite(t)]
    for a, value in paper.items():  # the paper's learned policy too, though it does not run here
        right.axhline(value, color=APPROACH_COLORS.get(a, "0.5"), lw=0.8, ls="--", zorder=1,
                      label=f"{approach_label(a)} {value:.2f}")  # fmt: skip
    for ax in (left, right):
        ax.set_aspect("auto")
        ax.set_xticks(xs, list(ticks))
        ax.set_xlabel(textwrap.fill(xlabel, 44))  # two panels' labels side by side
        ax.grid(color="0.9", zorder=0)
    left.set_ylabel("E")
    left.set_ylim(bottom=0)
    left.legend(fontsize=7, frameon=False)
    right.axhline(1.0, color=APPROACH_COLORS["never"], lw=0.8)
    right.set_ylim(0, 1.08 * max(1.2, max(tops)))
    right.set_ylabel("E / E of Never")
    right.set_title(textwrap.fill(note, 60), fontsize=7)
    if paper:  # the left panel's legend names the approaches' colours
        right.legend(fontsize=6.5, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                     title="dashed: the paper's\nE / E of Never", title_fontsize=6.5)  # fmt: skip
    fig.suptitle(title, fontsize=10)
    style.save(fig, out, pdf=True)
    return out


@dataclass(frozen=True)
class MapPanel:
    """One estimated map: the path and feature estimates, the markers' estimates, and optionally the
    reference (true) features and path drawn faintly underneath."""

    title: str
    path: np.ndarray  # (T, >=2)
    features: np.ndarray  # (q, 2)
    markers: np.ndarray  # (j, 2), may be empty
    features_true: np.ndarray | None = None
    path_true: np.ndarray | None = None


def gain_curves(gains: Mapping[float, Mapping[int, Any]], out: str, title: str, cap: int) -> str:
    """E minus Never's E on the same seed against the number of marker returns in the run (the last bin
    ``cap`` and more), one line with 95 % CIs per noise scale (``MeanCI`` per bin, from
    experiments.marker_benefit.gain_by_returns)."""
    fig, (ax,) = style.new_figure(width=6.0, height=3.8)
    for k, (scale, bins) in enumerate(gains.items()):
        xs = np.asarray(list(bins), dtype=float) + 0.08 * (k - (len(gains) - 1) / 2)  # dodge the CIs
        mean = np.array([ci.mean for ci in bins.values()])
        half = np.nan_to_num(np.array([ci.half for ci in bins.values()]))
        ax.errorbar(xs, mean, yerr=half, marker="o", ms=3, capsize=2, lw=1, label=f"noise x{scale:g}")
    ax.set_aspect("auto")
    ax.axhline(0.0, color=APPROACH_COLORS["never"], lw=0.8)
    ticks = sorted({k for bins in gains.values() for k in bins})
    ax.set_xticks(ticks, [f">={k}" if k == cap else str(k) for k in ticks])
    ax.set_xlabel("times the run's markers came back into view")
    ax.set_ylabel("E - E of Never (same seed)")
    ax.grid(color="0.9", zorder=0)
    ax.legend(fontsize=7, frameon=False)
    fig.suptitle(title, fontsize=10)
    style.save(fig, out, pdf=True)
    return out


def headroom_scatter(
    first: Sequence[Sequence[float]],
    test: Sequence[Sequence[float]],
    picks: Mapping[str, Sequence[int]],
    fixed: Mapping[str, Sequence[Sequence[float]]],
    select_draws: int,
    out: str,
    title: str,
) -> str:
    """Left: each random schedule's E (seed x schedule) on the first and on the test draw of the sensor
    noise, both minus its seed's mean over the schedules, jittered (a cloud along the diagonal: where the
    markers go decides E; a round one: luck); in red the schedule best on each seed's first draw, in green
    the one best on the mean of the selection draws. Right: the mean E of those, of all schedules, of
    the first draw's worst and of the ``fixed`` approaches (name -> per-seed E on the first and the test
    draw: Equidistant, Never), on either draw, with 95 % CIs over the seeds. ``picks``: per seed the
    schedule index of "best" (selection draws), "best_first" and "worst" (first draw), as marker_benefit's
    headroom_stats gives them."""
    a, b = np.asarray(first, dtype=float), np.asarray(test, dtype=float)
    da, db = a - a.mean(axis=1, keepdims=True), b - b.mean(axis=1, keepdims=True)
    jitter = np.random.default_rng(0).uniform(-0.12, 0.12, (2, *da.shape))  # E is a count: points stack
    da, db = da + jitter[0], db + jitter[1]
    idx = np.arange(len(a))
    chosen = {"first draw's best": (picks["best_first"], APPROACH_COLORS["ours"])}
    if select_draws > 1:  # with one selection draw the two choices are the same
        chosen = {f"best on {select_draws} draws": (picks["best"], "#2ca02c"), **chosen}
    fig, (left, right) = style.new_figure(ncols=2, width=4.2, height=3.8)
    left.scatter(da.ravel(), db.ravel(), s=6, color="0.6", alpha=0.6, lw=0, label="a schedule")
    for label, (pick, color) in chosen.items():
        left.scatter(da[idx, pick], db[idx, pick], s=14, color=color, lw=0, label=label)
    lim = float(np.nanmax(np.abs(np.concatenate([da.ravel(), db.ravel()])))) * 1.05 + 1e-9
    left.plot([-lim, lim], [-lim, lim], color="0.3", lw=0.8, ls="--")
    left.set_xlim(-lim, lim)
    left.set_ylim(-lim, lim)
    left.set_xlabel("E - seed mean, first draw")
    left.set_ylabel("E - seed mean, test draw")
    left.legend(fontsize=7, frameon=False, loc="upper left")
    # per bar, each seed's E on the first and on the test draw
    series = {label: (a[idx, pick], b[idx, pick]) for label, (pick, _) in chosen.items()}
    series["all schedules"] = (a.mean(axis=1), b.mean(axis=1))
    series["first draw's worst"] = (a[idx, picks["worst"]], b[idx, picks["worst"]])
    series.update({approach_label(name): (draws[0], draws[1]) for name, draws in fixed.items()})
    x = np.arange(len(series))
    for k, label in enumerate(("first draw", "test draw")):
        cis = [mean_ci(draws[k]) for draws in series.values()]
        right.bar(x + (k - 0.5) * 0.38, [c.mean for c in cis], width=0.36, label=label,
                  color=("0.35", "0.7")[k], zorder=2, yerr=[c.half for c in cis], capsize=2,
                  error_kw={"elinewidth": 0.7, "ecolor": "0.15"})  # fmt: skip
    right.set_aspect("auto")
    right.set_xticks(x, [textwrap.fill(g, 12) for g in series], fontsize=6.5, rotation=35, ha="right")
    right.set_ylabel("mean E (95 % CI over seeds)")
    right.grid(axis="y", color="0.9", zorder=0)
    right.legend(fontsize=7, frameon=False)
    fig.suptitle(title, fontsize=10)
    style.save(fig, out, pdf=True)
    return out


def map_panels(panels: Sequence[MapPanel], out: str, title: str, occupancy: Any = None) -> str:
    """Estimated maps side by side with a shared extent (Fig. 1, Fig. 5); ``occupancy`` (an
    ``OccupancyMap``) draws the floor plan faintly behind each."""
    pts = [np.asarray(p.path, float)[:, :2] for p in panels] + [np.asarray(p.features, float) for p in panels]
    pts += [np.asarray(p.features_true, float) for p in panels if p.features_true is not None]
    allp = np.vstack([p.reshape(-1, 2) for p in pts if p.size]) if pts else np.zeros((1, 2))
    lo, hi = np.nanmin(allp, axis=0), np.nanmax(allp, axis=0)
    pad = 0.04 * float(np.max(hi - lo)) + 1e-9
    lo, hi = lo - pad, hi + pad
    aspect = float((hi[1] - lo[1]) / max(hi[0] - lo[0], 1e-9))
    width = 4.6
    fig, axes = style.new_figure(
        ncols=len(panels), width=width, height=min(max(width * aspect, 2.5), 7.0) + 0.9
    )
    for ax, p in zip(axes, panels, strict=True):
        if occupancy is not None:
            x0, y0 = occupancy.origin_xy
            h, w = occupancy.free.shape
            res = occupancy.resolution
            ax.imshow(
                np.where(occupancy.free, 1.0, 0.88),
                cmap="gray",
                vmin=0,
                vmax=1,
                origin="lower",
                extent=(x0, x0 + w * res, y0, y0 + h * res),
                interpolation="nearest",
                zorder=0,
            )
        if p.path_true is not None and len(p.path_true):
            ax.plot(p.path_true[:, 0], p.path_true[:, 1], label="true path", **style.PATH_TRUE)
        if p.features_true is not None and len(p.features_true):
            ax.scatter(
                p.features_true[:, 0], p.features_true[:, 1], label="true features", **style.FEATURE_TRUE
            )
        if len(p.path):
            ax.plot(p.path[:, 0], p.path[:, 1], label="estimated path", **style.PATH)
        if len(p.features):
            ax.scatter(p.features[:, 0], p.features[:, 1], label="estimated features", **style.FEATURE)
        markers = np.asarray(p.markers, float).reshape(-1, 2)
        markers = markers[np.all(np.isfinite(markers), axis=1)]
        if len(markers):
            ax.scatter(markers[:, 0], markers[:, 1], label="deployed markers", **style.MARKER)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(p.title, fontsize=9)
    handles, labels = {}, []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in handles:
                handles[lab] = h
                labels.append(lab)
    fig.legend(
        [handles[lab] for lab in labels],
        labels,
        loc="lower center",
        ncol=min(len(labels), 5),
        frameon=False,
        fontsize=8,
    )
    fig.suptitle(title, fontsize=10)
    style.save(fig, out, pdf=True, bottom=0.07)
    return out

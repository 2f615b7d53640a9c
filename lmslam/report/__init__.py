"""``results/REPORT.md``: every experiment's tables and figures next to the paper's numbers.

Everything measured comes from the experiments' results folders (``summary.csv``, ``meta.json``,
``table.md`` and the figures); the only numbers written here are the paper's own (Tables I and II, the
Victoria Park values of Sec. V-E, the learning time of Sec. V-A). Each section states the paper's claim,
whether our measurements bear it out, and, where they do not or where the numbers differ much, the best
explanation we have. A missing experiment is reported as not run.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

from lmslam.files import atomic_write_text
from lmslam.report import (
    crossval,
    manhattan,
    marker_benefit,
    real_robot,
    robust_backend,
    sensor_range,
    victoria_park,
)
from lmslam.report.common import Results, as_float, learning_runs
from lmslam.report.paper import PAPER_LEARNING
from lmslam.results import code_sessions
from lmslam.world.registry import environment_label

__all__ = ["REPORT_FILE", "build_report", "write_report"]

REPORT_FILE = "REPORT.md"
#: Each experiment's section, in the order of the paper, then those beyond it: (its text, the claims that do
#: not hold here) from its results folder.
SECTIONS = {
    "manhattan": manhattan.section,
    "crossval": crossval.section,
    "sensor_range": sensor_range.section,
    "victoria_park": victoria_park.section,
    "real_robot": real_robot.section,
    "marker_benefit": marker_benefit.section,
    "robust_backend": robust_backend.section,
}


def _learning_speed(results: Mapping[str, Results]) -> str:
    """The paper's 2,800 episodes in 37.48 min against our Manhattan learning run."""
    res = results.get("manhattan")
    paper = (
        f"The paper learned in {PAPER_LEARNING['episodes']:,} episodes in {PAPER_LEARNING['minutes']} min "
        f"({60 * PAPER_LEARNING['minutes'] / PAPER_LEARNING['episodes']:.2f} s per episode, "
        "multi-threaded, Intel Core i7 2.8 GHz)."
    )
    if res is None or not res.ok or "learning" not in res.meta:
        return paper + " Our Manhattan learning run is missing.\n"
    lr = res.meta["learning"]
    eps, wall = int(lr.get("episodes", 0)), as_float(lr.get("wall_s"))
    per = wall / eps if eps else math.nan
    return (
        paper + f" Ours (Manhattan, {res.meta.get('workers')} worker processes on this machine): "
        f"{eps:,} episodes in {wall / 60:.2f} min ({per:.2f} s per episode), "
        f"{'converged' if lr.get('converged') else 'stopped: ' + str(lr.get('stop_reason'))}.\n"
    )


def _versions(present: Mapping[str, Results]) -> str:
    """The versions the runs were computed with (`lmslam.results.code_sessions`): one list when every
    experiment's runs came from one commit, else the commits per experiment with the runs each added."""
    sessions = {name: code_sessions(res.path) for name, res in present.items()}
    sessions = {name: s for name, s in sessions.items() if s}
    if not sessions:
        return ""
    worked = {name: [(v, n) for v, n in s if n != 0] or s[-1:] for name, s in sessions.items()}
    found = [v for s in worked.values() for v, _ in s]
    same = [f"{k} {v}" for k, v in found[0].items()
            if k not in ("git_commit", "runs_at_start") and all(f.get(k) == v for f in found)]  # fmt: skip
    commits = {str(v.get("git_commit", "unknown")) for v in found}
    uncounted = any(n is None for s in worked.values() for _, n in s)
    head = " Versions: "
    if uncounted:
        head = (" Versions (where a folder does not count the runs each session added, of the last session "
                "that wrote it, not necessarily the code that computed its runs): ")  # fmt: skip
    if len(commits) == 1:
        return f"{head}{', '.join(same)}, git_commit {commits.pop()}."

    def short(commit: str) -> str:
        return commit[:7] + ("-dirty" if commit.endswith("-dirty") else "")

    def added(n: int | None) -> str:
        return "runs not counted" if n is None else f"{n} runs"

    per = [f"{name} " + ", ".join(f"{short(str(v.get('git_commit')))} ({added(n)})" for v, n in s)
           for name, s in worked.items()]  # fmt: skip
    return f"{head}{', '.join(same)}; the runs' git commits: {'; '.join(per)}."


def _substitutions(present: Mapping[str, Results]) -> list[str]:
    """Where the experiments that ran differ from the paper's set-up, from their meta.json."""
    subs = []
    places = {"crossval": "its column in Table II", "sensor_range": "its place in Fig. 4"}
    fr101 = [what for name, what in places.items()
             if name in present and "fr101" in _environments(present[name])]  # fmt: skip
    if fr101:
        subs.append(
            "**FR101 stands in for FR106**: the paper's FR106 has no public map; FR101 (another Freiburg "
            f"office building) takes {' and '.join(fr101)}."
        )
    if "real_robot" in present:
        meta = present["real_robot"].meta
        detector = meta.get("detector", {})
        subs.append(
            f"**Table I is simulated**: there is no robot; the RFID reader ({detector.get('radius')} m "
            f"circular field of view, range sigma {detector.get('range_sigma')} m) and "
            f"{meta.get('n_features')} tags are simulated in the "
            f"{environment_label(str(meta.get('environment')))} map."
        )
    if "victoria_park" in present:
        subs.append(
            "**Victoria Park markers are simulated** at the trajectory estimated with the ground-truth "
            "associations (the data set has neither markers nor a true trajectory), observed with the data "
            "set's sensor model."
        )
    variants = {name: res.meta.get("associations", [])[1:] for name, res in present.items()}
    where = [f"{name} ({', '.join(a).upper()})" for name, a in variants.items() if a]
    if where:
        subs.append(
            f"**Association variants (beyond the paper)** in {', '.join(where)}: evaluations with another "
            "front end, with the policies learned with NN (each table says on how many seeds)."
        )
    return subs


def _environments(res: Results) -> list[str]:
    env = res.meta.get("environments", res.meta.get("environment", []))
    return [env] if isinstance(env, str) else list(env)


def build_report(root: str | Path) -> str:
    """The text of REPORT.md from the results under ``root``."""
    root = Path(root)
    results = {name: Results(root, name) for name in SECTIONS}
    present = {k: v for k, v in results.items() if v.ok}
    modes = sorted({v.meta.get("mode", "?") for v in present.values()})
    timing_file = root / "timing.json"
    timing = json.loads(timing_file.read_text()) if timing_file.is_file() else {}
    out = [
        "# Reproduction report: Deploying Artificial Landmarks to Foster Data Association in SLAM\n",
        "Beinhofer, Kretzschmar, Burgard (ICRA 2013), reproduced with lmslam. Generated from the measured "
        "results in this folder by `lmslam.report` (the paper's numbers are quoted, ours are read from each "
        "experiment's results folder: summary.csv, meta.json, table.md).\n",
    ]
    run = f"Mode: {', '.join(modes) or 'nothing run'}."
    if timing:
        run += (
            f" Wall time of all experiments: {as_float(timing.get('total_s')) / 60:.1f} min over every "
            "session "
            f"(the last `run_all`: {as_float(timing.get('session_s', timing.get('total_s'))) / 60:.1f} min; "
            f"{timing.get('mode')}, {timing.get('workers')} workers)."
        )
    out.append(run + _versions(present) + "\n")
    if "quick" in modes:
        out.append(
            "**This is a quick run**: few runs and tiny learning budgets, so the policies are barely "
            "learned and the confidence intervals wide; it checks the pipeline, not the paper's claims.\n"
        )
    out.append("## Substitutions\n")
    subs = _substitutions(present)
    accumulated = [
        n
        for n, v in present.items()
        if any(lr.get("improvement") == "accumulate" for lr in learning_runs(v.meta))
    ]
    if accumulated:
        subs.append(
            f"**Policy improvement (beyond the paper)** in {', '.join(accumulated)}: each converged critic's "
            "Q-hat is added to the actor's (mirror-descent policy iteration) instead of replacing it; "
            '`improvement = "replace"` is the paper\'s rule (lmslam.learn.config.LearnConfig says why).'
        )
    if any(not v.meta.get("real_maps", True) for v in present.values()):
        subs.append(
            "**No real maps here**: the indoor experiments ran on procedural office buildings "
            "(office-<seed>), because the data folder with the Intel, FR079 and FR101 maps was not found."
        )
    out += [f"- {s}" for s in subs] + [""]
    out += ["## Learning time\n", _learning_speed(results)]
    notes: list[str] = []
    body = []
    for name in SECTIONS:
        res = results[name]
        if not res.ok:
            body.append(f"## {name}\n\nNot run (no summary in {res.path}).\n")
            continue
        text, n = SECTIONS[name](res)
        body.append(text)
        notes += n
    out.append("## Where the paper's claims do not hold here\n")
    out += [f"- {n}" for n in notes] if notes else ["- Every claim checked below holds in these results."]
    out.append("")
    out += body
    out.append("## Per-experiment tables\n")
    for name in SECTIONS:
        if results[name].table:
            out.append(f"<details><summary>{name}/table.md</summary>\n\n{results[name].table}\n</details>\n")
    return "\n".join(out)


def write_report(root: str | Path) -> Path:
    """Write ``root/REPORT.md`` and return its path."""
    root = Path(root)
    return atomic_write_text(root / REPORT_FILE, build_report(root))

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
import shlex
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from lmslam.files import atomic_write_text
from lmslam.report import (
    aliasing,
    crossval,
    manhattan,
    marker_benefit,
    place_recognition,
    real_robot,
    robust_backend,
    sensor_range,
    victoria_park,
)
from lmslam.report.common import (
    Results,
    as_float,
    association_label,
    described,
    learning_runs,
    unlearned_section,
)
from lmslam.report.paper import PAPER_LEARNING
from lmslam.results import code_sessions, git_commit, plural
from lmslam.world.registry import environment_label

__all__ = ["REPORT_FILE", "build_report", "write_report"]

REPORT_FILE = "REPORT.md"
#: Each experiment's section module, in the order of the paper, then those beyond it: its ``TITLE``, and
#: ``section(results)`` giving its text and the claims that do not hold here.
SECTIONS = {
    "manhattan": manhattan,
    "crossval": crossval,
    "sensor_range": sensor_range,
    "victoria_park": victoria_park,
    "real_robot": real_robot,
    "marker_benefit": marker_benefit,
    "robust_backend": robust_backend,
    "place_recognition": place_recognition,
    "aliasing": aliasing,
}
#: The make target that runs each, named in the report when it has not run.
MAKE_TARGETS = {
    "manhattan": "fig-1", "crossval": "table-2", "sensor_range": "fig-4", "victoria_park": "fig-5",
    "real_robot": "table-1", "marker_benefit": "marker-benefit", "robust_backend": "robust-backend",
    "place_recognition": "place-recognition", "aliasing": "aliasing",
}  # fmt: skip
#: The words the sections use, defined once at the top.
GLOSSARY = (
    "**How to read it.** `±` is the half-width of the 95 % confidence interval of the mean (Student t), "
    "not a standard deviation. *Ours* is the policy the paper's learner learned here. A *critic "
    "generation* is one critic's life: it collects episodes under a fixed actor until its Student-t test "
    "(Sec. IV-D) passes, then becomes the actor. The states a learned policy *decides* are those its table "
    "holds a Q-hat for with both actions; its choice there is *resolved* when the sign of Q(drop) - Q(keep) "
    "is significant at 0.05 (`lmslam policy show`). A *marker return* is a deployed marker coming back into "
    "view after the robot had driven a detector diameter without seeing it: a loop closure the deployment "
    "offered. A *twin* (paired critic) is an episode on the same seed with one decision flipped; a *draw* "
    "(headroom) is one sample of the sensor noise on an unchanged route. The numbers have *revisions* "
    "(`lmslam.results.NUMBERS_REVISION`): a change of the toolkit that gives other numbers for the same "
    "seed and config bumps it, and every run's fingerprint with it, so numbers of two revisions do not "
    "compare. The p-values are per comparison, not corrected for the many comparisons of a table: where "
    "no true difference exists, about one comparison in twenty still shows p < 0.05. Each folder's "
    "runs.csv journals every run ever made there, superseded configurations too; the rows behind its "
    "tables are those whose fingerprint its meta.json lists under `runs_used`."
)


def _learning_speed(results: Mapping[str, Results]) -> str:
    """The paper's 2,800 episodes in 37.48 min (Sec. V-A: the real robot's policy) against our learning run
    of its counterpart, the Table I analog, and of the Manhattan world."""
    paper = (
        f"The paper learned the real robot's policy (Sec. V-A) in {PAPER_LEARNING['episodes']:,} episodes "
        f"in {PAPER_LEARNING['minutes']} min "
        f"({60 * PAPER_LEARNING['minutes'] / PAPER_LEARNING['episodes']:.2f} s per episode, multi-threaded, "
        "Intel Core i7 2.8 GHz); it gives no time for the other experiments."
    )
    ours = []
    for name, what in (("real_robot", "the Table I analog, its counterpart"), ("manhattan", "Manhattan")):
        res = results.get(name)
        if res is None or not res.ok or "learning" not in res.meta:
            ours.append(f"{what}: not run")
            continue
        if "not_learned" in res.meta:
            ours.append(f"{what}: nothing learned ({res.meta['not_learned']})")
            continue
        lr = res.meta["learning"]
        eps, wall = int(lr.get("episodes", 0)), as_float(lr.get("wall_s"))
        per = wall / eps if eps else math.nan
        end = "policy stable" if lr.get("converged") else "stopped: " + str(lr.get("stop_reason"))
        ours.append(f"{what}, {eps:,} episodes in {wall / 60:.2f} min ({per:.2f} s per episode; {end})")
    workers = next((r.meta.get("workers") for r in results.values() if r.ok), None)
    pool = "" if workers is None else f", on {plural(workers, 'worker process', 'worker processes')}"
    return f"{paper} Ours{pool} on this machine: {'; '.join(ours)}.\n"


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
    head = " Versions of the code that computed the runs: "
    if uncounted:
        head = (" Versions (\"runs not counted\": a session from before the versions file counted runs; it "
                "names the last session that wrote the folder, not necessarily the code that computed its "
                "runs): ")  # fmt: skip
    written = git_commit()
    by = "" if commits == {written} else f" This report was written by git_commit {written}."
    if len(commits) == 1:
        return f"{head}{', '.join(same)}, git_commit {commits.pop()}.{by}"

    def short(commit: str) -> str:
        return commit[:7] + ("-dirty" if commit.endswith("-dirty") else "")

    def added(n: int | None) -> str:
        return "runs not counted" if n is None else f"{n} runs"

    per = [f"{name} " + ", ".join(f"{short(str(v.get('git_commit')))} ({added(n)})" for v, n in s)
           for name, s in worked.items()]  # fmt: skip
    dirty = " (-dirty: the working tree had changes not yet committed)" if any(
        c.endswith("-dirty") for c in commits) else ""  # fmt: skip
    return (f"{head}{', '.join(same)}; the git commits each folder's sessions ran, with the runs each "
            f"added{dirty}: {'; '.join(per)}.{by}")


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
            "**Table I is simulated**: there is no robot; the RFID reader (a circular field of view of "
            f"radius {detector.get('radius')} m, the paper's; range sigma {detector.get('range_sigma')} m "
            f"and bearing sigma {detector.get('bearing_sigma')} rad, ours: the paper says only \"very "
            "noisy\") and "
            f"{meta.get('n_features')} tags are simulated in the "
            f"{environment_label(table1 := str(meta.get('environment')))} map{described(table1)}."
        )
    if "victoria_park" in present:
        subs.append(
            "**Victoria Park markers are simulated** at the trajectory estimated with the ground-truth "
            "associations (the data set has neither markers nor a true trajectory), observed with the data "
            "set's sensor model."
        )
    subs += _method_changes(present)
    variants = {name: res.meta.get("associations", [])[1:] for name, res in present.items()}
    where = [f"{name} ({', '.join(map(association_label, a))})" for name, a in variants.items() if a]
    if where:
        subs.append(
            f"**Association variants (beyond the paper)** in {', '.join(where)}: evaluations with another "
            "front end, with the policies learned with NN (each table says on how many seeds)."
        )
    return subs


def _method_changes(present: Mapping[str, Results]) -> list[str]:
    """Where the SLAM system and the learner depart from the paper's, read from the configs that ran."""
    slam = next((c for c in (r.setting("episode", "slam") for r in present.values()) if c), None)
    learners = [r for r in present.values() if "not_learned" not in r.meta]  # its [learn] table went unused
    learn = next((c for c in (r.setting("learn") for r in learners) if c), None)
    out = []
    if slam:
        out.append(
            f"**The SLAM system**: iSAM2 ({slam.get('optimizer')} steps, up to "
            f"{slam.get('max_iterations')} relinearizations per update) stands in for the paper's back end "
            f"[9]. The nearest-neighbour front end pairs within the chi2_2({slam.get('confidence')}) gate, "
            "but an observation outside it and inside the "
            f"chi2_2({slam.get('new_feature_confidence')}) *ambiguity gate* of a feature is left out "
            "instead of becoming a new feature (`SlamConfig`). The paper's plain rule makes every unpaired "
            "observation a new one: that is most of why our Never's E is a fraction of the paper's (the "
            "marker-benefit section measures it)."
        )
    if learn:
        pol = learn.get("policy") or {}
        share = float(learn.get("min_fraction", 0))
        out.append(
            "**The learner's stop rule is ours**: the paper specifies the critic's Student-t test "
            f"(Sec. IV-D; here confidence {1 - float(learn.get('alpha', 0.05)):g}, tolerance "
            f"{learn.get('tolerance')} E, at least {learn.get('min_count')} first visits, on the "
            f"state-action pairs seen in at least {share:.0%} of the episodes rather than on all) but not "
            "when learning ends; ours ends when no greedy choice flips significantly for "
            f"{learn.get('patience')} generations. The softmax of Eq. 6 (tau {pol.get('tau')}) is weighted "
            f"by a prior p(drop) of {pol.get('prior_drop')} (`lmslam.policy.tabular` says why: about 150 "
            "decisions per episode)."
        )
    if any("density" in (r.meta.get("approaches") or []) for r in present.values()):
        out.append(_density_tuning())
    if any("uncertainty" in (r.meta.get("approaches") or []) for r in present.values()):
        out.append(
            "**Uncertainty (beyond the paper)** is a heuristic of ours: drop when the pose's marginal "
            "covariance has grown past a threshold since the last marker. The paper's baselines are "
            "Density, Always, Equidistant, Random and Never."
        )
    return out


def _density_tuning(path: str | Path | None = None) -> str:
    """How Density's parameters were chosen, and whether on the model that computed these numbers."""
    from lmslam.policy.density import TUNED_FILE, tuned_revision
    from lmslam.results import NUMBERS_REVISION

    revision = tuned_revision(path)
    at = "" if revision is None else f" (tuned at numbers revision {revision})"
    stale = (f"; **the numbers are at revision {NUMBERS_REVISION}**, so other values may be best now"
             if revision != NUMBERS_REVISION else "")  # fmt: skip
    return (
        "**Density is tuned by grid search**, where the paper hand-tuned it per scenario: "
        f"`experiments/tune_density.py` chose each scenario's parameters in data/{TUNED_FILE} by their mean "
        f"E on tuning seeds no evaluation uses{at}{stale}."
    )


def _environments(res: Results) -> list[str]:
    env = res.meta.get("environments", res.meta.get("environment", []))
    return [env] if isinstance(env, str) else list(env)


def _learners_where(present: Mapping[str, Results], test: Callable[[Mapping[str, Any]], bool]) -> list[str]:
    """The experiments with a learning run whose summary passes ``test``."""
    return [n for n, v in present.items() if any(test(lr) for lr in learning_runs(v.meta))]


def _prior_only(present: Mapping[str, Results]) -> list[str]:
    """The experiments whose learned policies (some or all) decide no state: "crossval (5 of 5 policies)"."""
    out = []
    for name, res in present.items():
        runs = [lr for lr in learning_runs(res.meta) if "decided" in lr]
        prior = sum(lr["decided"] == 0 for lr in runs)
        if prior:
            out.append(name if len(runs) == 1 else f"{name} ({prior} of {len(runs)} policies)")
    return out


def build_report(root: str | Path, options: Sequence[str] = ()) -> str:
    """The text of REPORT.md from the results under ``root``. ``options``: what ``run_all`` needs besides
    ``--only`` to run an experiment into ``root`` (``["--quick", "--out", "resall"]``), for the hints of
    those not run; none, the defaults (full runs into results/), and the hints name the make targets."""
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
        GLOSSARY + "\n",
    ]
    run = f"Mode: {', '.join(modes) or 'nothing run'}."
    if timing:
        run += (
            f" Wall time of all experiments: {as_float(timing.get('total_s')) / 60:.1f} min over every "
            "session "
            f"(the last `run_all`, report included: "
            f"{as_float(timing.get('session_s', timing.get('total_s'))) / 60:.1f} min; "
            f"{timing.get('mode')}, {plural(timing.get('workers'), 'worker')})."
        )
    out.append(run + _versions(present) + "\n")
    if "quick" in modes:
        out.append(
            "**This is a quick run**: few runs and tiny learning budgets, so the policies are barely "
            "learned and the confidence intervals wide; it checks the pipeline, not the paper's claims. The "
            "baselines' and heuristics' numbers are real measurements, on few seeds.\n"
        )
    if prior := _prior_only(present):
        out.append(
            f"**Where ours is only the prior**: in {', '.join(prior)}, the learned policy decides no state "
            "(its critics converged on none within the budget), so ours there is the untrained prior, "
            "which drops with the same probability at every decision. It compares with the baselines as a "
            "second Random would, and says nothing about what the learner finds.\n"
        )
    subs = _substitutions(present)
    accumulated = _learners_where(present, lambda lr: lr.get("improvement") == "accumulate")
    if accumulated:
        subs.append(
            f"**Policy improvement (beyond the paper)** in {', '.join(accumulated)}: each converged critic's "
            "Q-hat is added to the actor's (mirror-descent policy iteration) instead of replacing it; "
            '`improvement = "replace"` is the paper\'s rule (lmslam.learn.config.LearnConfig says why).'
        )
    promoted = _learners_where(present, lambda lr: bool(lr.get("promoted_at_budget")))
    if promoted:
        subs.append(
            f"**Policy at the budget (beyond the paper)** in {', '.join(promoted)}: a learning run its "
            "episode budget cut off returns the policy the open critic's converged rows make, not its last "
            'actor; `at_budget = "actor"` is the paper\'s (each learning line below says which runs).'
        )
    if any(not v.meta.get("real_maps", True) for v in present.values()):
        subs.append(
            "**No real maps here**: the indoor experiments ran on procedural office buildings "
            "(office-<seed>), because the data folder with the Intel, FR079 and FR101 maps was not found."
        )
    if subs:
        out += ["## Substitutions\n", *(f"- {s}" for s in subs), ""]
    out += ["## Learning time\n", _learning_speed(results)]
    notes: list[str] = []
    body = []
    for name in SECTIONS:
        res = results[name]
        if not res.ok:
            command = shlex.join([".venv/bin/python", "-m", "experiments.run_all", "--only", name, *options])
            runs = f"`{command}`" if options else f"`make {MAKE_TARGETS[name]}`"
            body.append(f"## {SECTIONS[name].TITLE}\n\nNot run here (no summary in {res.path}): "
                        f"{runs} runs it; `{command} --estimate` says how long it takes.\n")
            continue
        text, n = (unlearned_section(res, SECTIONS[name].TITLE), []) if res.meta.get("not_learned") else (
            SECTIONS[name].section(res))  # fmt: skip
        body.append(text)
        notes += n
    out.append("## Where the paper's claims do not hold here\n")
    if "quick" in modes and notes:
        out.append("In a quick run, read these as checks of the pipeline, not as evidence about the paper.\n")
    checked = [n for n in present if getattr(SECTIONS[n], "CHECKS_CLAIMS", True) and "not_learned" not in
               present[n].meta]  # fmt: skip
    if notes:
        out += [f"- {n}" for n in notes]
    elif checked:
        out.append("- Every claim checked below holds in these results.")
    else:
        out.append("- None was checked: no experiment here compares its results with the paper's.")
    out.append("")
    out += body
    out.append("## Per-experiment tables\n")
    for name in SECTIONS:
        if results[name].table:
            out.append(f"<details><summary>{name}/table.md</summary>\n\n{results[name].table}\n</details>\n")
    return "\n".join(out)


def write_report(root: str | Path, options: Sequence[str] = ()) -> Path:
    """Write ``root/REPORT.md`` and return its path (``options``: as `build_report` takes them)."""
    root = Path(root)
    return atomic_write_text(root / REPORT_FILE, build_report(root, options))

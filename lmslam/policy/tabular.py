"""The learned policy: a softmax over a tabular Q-hat on the binned state (Eq. 6), and its ``policy.json``.

``q[s, a]`` holds Q-hat for action ``a`` (0 = keep, 1 = drop) in flat state ``s`` of ``bins`` (the sum over
the critics when learning accumulates them, ``lmslam.learn.config.LearnConfig.improvement``; only the
difference of a row matters); NaN where the critic had no estimate. The softmax is weighted by the prior
policy, pi(a | s) ~ pi0(a) exp(Q(s, a) / tau) with pi0(drop) = ``prior_drop``: Eq. 6 exactly when the prior
is 0.5. Why the weight: the robot is asked at about 150 decision points per episode for 5 markers, so
Eq. 6's p = 0.5 for two equal Q-hats (a difference inside the critic's noise) drops every marker in the
first metres; weighted, equal Q-hats keep the prior's rate and only a Q difference of several tau moves a
state towards dropping (the KL-regularised policy improvement of entropy-regularised RL). A state without
both Q-hats keeps the prior.

The file holds the bins, Q-hat, the critic's counts and converged mask, the standard error of Q-hat
(``q_se``: what says which choices rest on evidence, ``resolved``; absent from files written before it),
tau, the prior and metadata, and nothing that differs between two identical learning runs (no timestamps,
wall times or host names), so identical runs give byte-identical files.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from statistics import NormalDist
from typing import Any

import numpy as np

from lmslam.config import from_dict, to_dict
from lmslam.errors import ConfigError, DataFormatError, LmslamError
from lmslam.files import atomic_write_text
from lmslam.policy.config import PolicyConfig
from lmslam.policy.state import StateBins
from lmslam.sim.interfaces import DecisionState, EpisodeInfo

FORMAT = "lmslam.policy"
VERSION = 1
#: Column order of the action axis.
ACTIONS = ("keep", "drop")


def drop_probability(q: np.ndarray, tau: float, prior_drop: float) -> np.ndarray:
    """p(drop | s) ~ prior_drop exp(Q(s, drop) / tau) for every row of ``q`` (n, 2), see the module
    docstring; ``prior_drop`` where either Q-hat is NaN."""
    q = np.asarray(q, dtype=float)
    if prior_drop in (0.0, 1.0):  # a certain prior stays certain
        return np.full(len(q), prior_drop)
    known = np.all(np.isfinite(q), axis=1)
    logit = np.where(known, q[:, 1] - q[:, 0], 0.0) / tau + math.log(prior_drop / (1.0 - prior_drop))
    p = 0.5 * (1.0 + np.tanh(0.5 * logit))  # the logistic function, without overflow for large |logit|
    return np.where(known, p, prior_drop)


def choice_sign(q: np.ndarray, q_se: np.ndarray, alpha: float) -> np.ndarray:
    """(n_states,) int: +1 where Q(drop) - Q(keep) is significantly positive at level ``alpha``, -1 where
    significantly negative, 0 elsewhere (two-sided, normal: the critics' counts are in the tens to
    hundreds; the two Q-hats come from different episodes, so their standard errors add in quadrature)."""
    with np.errstate(invalid="ignore"):
        d = q[:, 1] - q[:, 0]
        edge = NormalDist().inv_cdf(1.0 - alpha / 2.0) * np.sqrt(q_se[:, 0] ** 2 + q_se[:, 1] ** 2)
        return np.where(d > edge, 1, np.where(d < -edge, -1, 0))


class SoftmaxPolicy:
    """pi(a | s) ~ pi0(a) exp(Q(s, a) / tau) over the binned state (the module docstring says why the prior
    pi0). Picklable.

    ``counts`` and ``converged`` (same shape as ``q``) record the critic that produced ``q``; ``q_se``
    (same shape, NaN where unknown; None: not recorded) is the standard error of ``q``, sqrt(S^2 / n) of
    that critic, or over the critics ``q`` sums, their errors added in quadrature; ``metadata`` is
    free-form JSON data (environments, episodes, the learning config).
    """

    name = "learned"
    needs_scan = False
    needs_pose_cov = False

    def __init__(
        self,
        bins: StateBins,
        q: np.ndarray | None = None,
        tau: float = 1.0,
        prior_drop: float = 0.5,
        counts: np.ndarray | None = None,
        converged: np.ndarray | None = None,
        metadata: dict[str, Any] | None = None,
        q_se: np.ndarray | None = None,
    ) -> None:
        PolicyConfig(bins=bins, tau=tau, prior_drop=prior_drop)  # validates tau and the prior
        shape = (bins.n_states, len(ACTIONS))
        self.bins = bins
        self.tau = float(tau)
        self.prior_drop = float(prior_drop)
        self.q = np.full(shape, np.nan) if q is None else np.array(q, dtype=float)
        self.counts = np.zeros(shape, dtype=np.int64) if counts is None else np.array(counts, dtype=np.int64)
        self.converged = np.zeros(shape, dtype=bool) if converged is None else np.array(converged, dtype=bool)
        self.q_se = None if q_se is None else np.array(q_se, dtype=float)
        tables = {"q": self.q, "counts": self.counts, "converged": self.converged, "q_se": self.q_se}
        for label, arr in tables.items():
            if arr is not None and arr.shape != shape:
                raise ValueError(f"{label} has shape {arr.shape}, the bins need {shape}")
        self.metadata = dict(metadata or {})
        self.p_drop_ = drop_probability(self.q, self.tau, self.prior_drop)

    @classmethod
    def uniform(cls, config: PolicyConfig) -> SoftmaxPolicy:
        """The policy of no knowledge: ``prior_drop`` everywhere (the first actor of a learning run)."""
        shape = (config.bins.n_states, len(ACTIONS))
        return cls(config.bins, tau=config.tau, prior_drop=config.prior_drop, q_se=np.full(shape, np.nan))

    def with_params(self, changes: Mapping[str, Any]) -> SoftmaxPolicy:
        """The same table with another ``tau`` or ``prior_drop`` (``--set policy.tau=0.05`` evaluates it
        nearly greedily); another key is a ConfigError naming ``policy.KEY``."""
        known = {"tau": self.tau, "prior_drop": self.prior_drop}
        unknown = sorted(set(changes) - set(known))
        if unknown:
            raise ConfigError(f"policy.{unknown[0]}", f"unknown key (known: {', '.join(known)})")
        try:
            values = {k: float(v) for k, v in {**known, **changes}.items()}
        except (TypeError, ValueError) as err:
            raise ConfigError("policy", f"tau and prior_drop must be numbers: {err}") from None
        return SoftmaxPolicy(self.bins, self.q, counts=self.counts, converged=self.converged,
                             metadata=self.metadata, q_se=self.q_se, **values)  # fmt: skip

    # -- the Policy protocol -------------------------------------------------------------------------
    def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
        """Nothing to plan: the table decides state by state."""

    def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
        return bool(rng.random() < self.p_drop_[self.bins.index(state)])

    # -- views ---------------------------------------------------------------------------------------
    def greedy(self) -> np.ndarray:
        """(n_states,) int: 1 where drop has the higher Q-hat, 0 where keep, -1 where undecided."""
        known = np.all(np.isfinite(self.q), axis=1)
        return np.where(known, (self.q[:, 1] > self.q[:, 0]).astype(np.int64), -1)

    def resolved(self, alpha: float = 0.05) -> np.ndarray:
        """(n_states,) bool: the sign of Q(drop) - Q(keep) is significant at level ``alpha`` (`choice_sign`),
        i.e. the state's choice rests on evidence rather than on the critic's noise. All False without
        ``q_se``."""
        if self.q_se is None:
            return np.zeros(self.bins.n_states, dtype=bool)
        return np.asarray(choice_sign(self.q, self.q_se, alpha) != 0)

    def evidence(self, alpha: float = 0.05) -> tuple[int | None, int]:
        """(states whose choice is ``resolved``, None without ``q_se``; states the table decides, i.e. with
        Q-hats for both actions): the counts ``learn``, ``policy show`` and the reports give."""
        decided = int((self.greedy() >= 0).sum())
        return (None if self.q_se is None else int(self.resolved(alpha).sum())), decided

    def rows(self, alpha: float = 0.05) -> list[dict[str, Any]]:
        """One plain-data row per state the critics estimated (``lmslam policy show``): its bins by label,
        the visits, Q-hat and standard error per action, p(drop), converged and ``resolved`` (None without
        ``q_se``)."""
        labels = self.bins.labels()
        names = ("battery", "markers", "distance", "place")
        p_drop, resolved = self.p_drop_, self.resolved(alpha)
        se = np.full(self.q.shape, np.nan) if self.q_se is None else self.q_se
        out = []
        for s in np.flatnonzero(np.any(np.isfinite(self.q), axis=1)):
            bins = self.bins.unravel(np.array([s]))[0]
            row: dict[str, Any] = {n: labels[n][int(b)] for n, b in zip(names, bins, strict=True)}
            for a, action in enumerate(ACTIONS):
                row |= {f"n_{action}": int(self.counts[s, a]), f"q_{action}": _number(self.q[s, a]),
                        f"se_{action}": _number(se[s, a])}  # fmt: skip
            row |= {"p_drop": float(p_drop[s]), "converged": bool(self.converged[s].all()),
                    "resolved": None if self.q_se is None else bool(resolved[s])}  # fmt: skip
            out.append(row)
        return out

    # -- policy.json ---------------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        data = {
            "format": FORMAT,
            "version": VERSION,
            "name": self.name,
            "actions": list(ACTIONS),
            "bins": to_dict(self.bins),
            "tau": self.tau,
            "prior_drop": self.prior_drop,
            "q": _json_table(self.q),
            "counts": self.counts.tolist(),
            "converged": self.converged.tolist(),
        }
        if self.q_se is not None:  # absent for files written before it, so their identity is unchanged
            data["q_se"] = _json_table(self.q_se)
        return {**data, "metadata": self.metadata}

    def save(self, path: str | Path) -> Path:
        """Write ``policy.json`` (one table row per line, so diffs stay readable); atomic."""
        data = self.to_json()
        tables = [k for k in ("q", "counts", "converged", "q_se") if k in data]
        head = {k: v for k, v in data.items() if k not in (*tables, "metadata")}
        lines = ["{"]
        lines += [f"  {json.dumps(k)}: {json.dumps(v, sort_keys=True)}," for k, v in head.items()]
        for key in tables:
            rows = ",\n    ".join(json.dumps(r) for r in data[key])
            lines.append(f'  "{key}": [\n    {rows}\n  ],')
        lines.append(f'  "metadata": {json.dumps(data["metadata"], sort_keys=True, indent=2)}')
        lines.append("}")
        return atomic_write_text(Path(path), "\n".join(lines) + "\n")

    @classmethod
    def from_json(cls, data: Any, source: str | Path = "<policy>") -> SoftmaxPolicy:
        """Rebuild from ``to_json`` data; anything malformed raises DataFormatError naming ``source``.

        A table passes only in a form a critic can give it (null where it has no estimate, per action): a
        hand-edited or damaged one would otherwise act, and be shown by ``policy show``, as evidence."""

        def fail(why: str) -> DataFormatError:
            return DataFormatError(source, None, why)

        if not isinstance(data, dict):
            raise fail("not a policy file (expected a JSON object)")
        if data.get("format") != FORMAT:
            raise fail(f"not a policy file (format is {data.get('format')!r}, expected {FORMAT!r})")
        if data.get("version") != VERSION:
            raise fail(f"policy format version {data.get('version')!r} is not supported (expected {VERSION})")
        missing = [k for k in ("bins", "tau", "prior_drop", "q", "counts", "converged") if k not in data]
        if missing:
            raise fail(f"missing keys: {', '.join(missing)}")
        if data.get("actions", list(ACTIONS)) != list(ACTIONS):
            raise fail(f"actions must be {list(ACTIONS)}, got {data.get('actions')}")
        if not isinstance(data["bins"], dict):
            raise fail("'bins' must be a JSON object of bin edges")
        # the writer records every edge: one left out would silently become today's default, which need not
        # be the bins the table was learned on
        absent = [f"bins.{f.name}" for f in dataclasses.fields(StateBins) if f.name not in data["bins"]]
        if absent:
            raise fail(f"missing keys: {', '.join(absent)}")
        metadata = data.get("metadata", {})
        if not isinstance(metadata, dict):
            raise fail("'metadata' must be a JSON object")
        # what policy show and evaluate's notes read of it (evaluate met a string config with a traceback)
        config, history = metadata.get("config", {}), metadata.get("history", [])
        if not (isinstance(config, dict) and isinstance(history, list)
                and all(isinstance(h, dict) for h in history)):  # fmt: skip
            raise fail("metadata: 'config' must be a table, 'history' a list of tables")
        try:
            bins = from_dict(StateBins, data["bins"], prefix="bins")
            tau, prior = data["tau"], data["prior_drop"]
            if any(isinstance(v, bool) or not isinstance(v, int | float) for v in (tau, prior)):
                raise fail("tau and prior_drop must be numbers")

            def table(key: str, cell: Callable[[Any], bool], what: str) -> list[list[Any]]:
                try:
                    return _check_table(data[key], bins.n_states, cell, what)
                except ValueError as err:
                    raise fail(f"'{key}': {err}") from None

            estimate = "a finite number or null (null marks an estimate that does not exist)"
            q = _float_table(table("q", lambda v: v is None or _finite(v), estimate))
            counts = np.array(table("counts", _count, "an integer >= 0 (visits)"), dtype=np.int64)
            flags = table("converged", lambda v: isinstance(v, bool), "true or false")
            converged = np.array(flags, dtype=bool)
            q_se = None
            if "q_se" in data:
                error = "a finite number >= 0 or null (standard errors are not negative; null: not estimated)"
                q_se = _float_table(table("q_se", lambda v: v is None or _finite(v) and v >= 0, error))
            # no critic tests or gives the error of an estimate it does not have
            unknown = np.isnan(q)
            orphans = [("converged", "is true", converged & unknown)]
            if q_se is not None:
                orphans.append(("q_se", "gives a standard error", np.isfinite(q_se) & unknown))
            for key, what, bad in orphans:
                if bad.any():
                    s, a = np.argwhere(bad)[0]
                    raise fail(f"'{key}' {what} for {ACTIONS[a]} in row {s}, where 'q' is null (no estimate)")
            return cls(bins, q, float(tau), float(prior), counts, converged, metadata, q_se)
        except DataFormatError:
            raise
        except (LmslamError, ValueError, TypeError) as err:
            raise fail(f"invalid policy table: {err}") from None

    @classmethod
    def load(cls, path: str | Path) -> SoftmaxPolicy:
        path = Path(path)
        if path.is_dir():
            inside = path / "policy.json"
            hint = f"; the learned policy in it is {inside}" if inside.is_file() else ""
            raise DataFormatError(path, None, f"a folder, not a policy file{hint}")
        if not path.is_file():
            raise DataFormatError(path, None, "policy file not found")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as err:
            raise DataFormatError(path, err.lineno, f"not valid JSON: {err.msg}") from None
        except UnicodeDecodeError:
            raise DataFormatError(path, None, "not a text file") from None
        except ValueError as err:  # a number of more digits than Python converts
            raise DataFormatError(path, None, f"not valid JSON: {err}") from None
        return cls.from_json(data, path)


def _number(x: float) -> float | None:
    """A table entry as JSON: None for NaN (an estimate that does not exist)."""
    return float(x) if math.isfinite(x) else None


def _json_table(table: np.ndarray) -> list[list[float | None]]:
    return [[_number(v) for v in row] for row in table.tolist()]


def _float_table(rows: Any) -> np.ndarray:
    """The inverse of `_json_table`."""
    return np.array([[np.nan if v is None else v for v in row] for row in rows], dtype=float)


def _check_table(rows: Any, n_states: int, cell: Callable[[Any], bool], what: str) -> list[list[Any]]:
    """``rows`` if they are an (n_states x 2) table as `to_json` writes it with ``cell`` true of every entry,
    else a ValueError saying where not. Checked in Python because numpy takes a ragged table with a message
    about its own internals, and booleans, strings of digits or 3.5 visits as numbers without one."""
    actions = ", ".join(ACTIONS)
    shape = f"{n_states} x {len(ACTIONS)} (a row per state of the bins, a value per action: {actions})"
    if not isinstance(rows, list):
        raise ValueError(f"expected a table of shape {shape}, got {json.dumps(rows)[:40]}")
    if len(rows) != n_states:
        raise ValueError(f"expected a table of shape {shape}, got {len(rows)} rows")
    for s, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != len(ACTIONS):
            got = f"has length {len(row)}" if isinstance(row, list) else f"is {json.dumps(row)[:40]}"
            raise ValueError(f"expected a table of shape {shape}, row {s} {got}")
        for v in row:
            if not cell(v):
                raise ValueError(f"expected {what} in every cell, got {json.dumps(v)[:40]} in row {s}")
    return rows


def _finite(v: Any) -> bool:
    """A JSON number that is a finite float (true and false are no numbers here; NaN and Infinity, which
    Python's json reads, are no JSON numbers)."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond the floats
        return False


def _count(v: Any) -> bool:
    """A visit count: an integer that fits the int64 table."""
    return isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= np.iinfo(np.int64).max

"""Every experiment of the paper's Sec. V (and those beyond it: marker_benefit, robust_backend,
place_recognition, aliasing), then ``results/REPORT.md`` (``make experiments``).

Prints the estimate of each experiment and of all at the start, the wall time of each and the total at the
end. Each experiment writes ``results/<name>/`` and resumes where it stopped when run again; a failing
experiment is reported and the others still run.

    python -m experiments.run_all [--quick] [--force] [--workers N] [--out DIR] [--only NAME,...] [--estimate]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from experiments.aliasing import Aliasing
from experiments.common.cli import QUICK_RESULTS_DIR, RESULTS_DIR
from experiments.common.experiment import Experiment, format_duration, interruptible, run_experiments
from experiments.crossval import Crossval
from experiments.manhattan import Manhattan
from experiments.marker_benefit import MarkerBenefit
from experiments.place_recognition import PlaceRecognition
from experiments.real_robot import RealRobot
from experiments.robust_backend import RobustBackend
from experiments.sensor_range import SensorRange
from experiments.victoria_park import VictoriaPark
from lmslam.errors import LmslamError, print_error
from lmslam.files import atomic_write_text
from lmslam.results import TIMING_FILE, WallClock

PROG = "python -m experiments.run_all"
#: In the order they run: the cheap and central ones first.
EXPERIMENTS: tuple[type[Experiment], ...] = (
    Manhattan, RealRobot, MarkerBenefit, RobustBackend, PlaceRecognition, Aliasing, SensorRange, Crossval,
    VictoriaPark,
)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    first = __doc__.split("\n\n")[0].replace("\n", " ")  # the docstring's first sentence, whole
    p = argparse.ArgumentParser(prog=PROG, description=first)
    p.add_argument("--quick", action="store_true", help="the reduced version of every experiment")
    p.add_argument("--force", action="store_true", help="recompute everything, learned policies included")
    p.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    p.add_argument(
        "--out", type=Path, help=f"results root (default {RESULTS_DIR}, {QUICK_RESULTS_DIR} with --quick)"
    )
    p.add_argument("--only", help="comma-separated experiment names (default: all)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--estimate", action="store_true", help="print the estimates, run nothing")
    args = p.parse_args(argv)
    if args.out is None:
        args.out = QUICK_RESULTS_DIR if args.quick else RESULTS_DIR
    return args


def report_options(args: argparse.Namespace) -> list[str]:
    """The options besides ``--only`` that run an experiment into this session's results root, for the
    report's hints: ``--quick`` and ``--out`` where they were given (an ``--out`` of the default root is
    left out)."""
    default = QUICK_RESULTS_DIR if args.quick else RESULTS_DIR
    return [*(["--quick"] if args.quick else []), *(["--out", str(args.out)] if args.out != default else [])]


def main(argv: Sequence[str] | None = None) -> int:
    from experiments.common.cli import parse_args as driver_args
    from lmslam.report import write_report

    args = parse_args(argv)
    names = None if args.only is None else [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = [n for n in names or () if n not in {e.name for e in EXPERIMENTS}]
    if unknown or names == []:
        known = ", ".join(e.name for e in EXPERIMENTS)
        what = f"names no experiment: {', '.join(map(repr, unknown))}" if unknown else "names none"
        print(f"{PROG}: error: --only {what} (the experiments: {known})", file=sys.stderr)
        return 2
    chosen = [e for e in EXPERIMENTS if names is None or e.name in names]
    start = time.perf_counter()
    experiments = []
    try:
        for cls in chosen:
            argv_e = [
                *(["--quick"] if args.quick else []),
                *(["--force"] if args.force else []),
                *(["--quiet"] if args.quiet else []),
                *(["--estimate"] if args.estimate else []),  # so that it reads its folder only
                "--out",
                str(args.out / cls.name),
                *(["--workers", str(args.workers)] if args.workers is not None else []),
            ]
            experiments.append(cls(driver_args(cls.name, cls.title, argv_e)))
    except (LmslamError, OSError) as err:  # OSError: an --out it cannot create or write in
        print_error(err, f"{PROG}: error")
        return 2
    code = interruptible(lambda: run_experiments(experiments, args.workers, estimate_only=args.estimate),
                         own_command_line=argv is None)  # fmt: skip
    if args.estimate or code in (130, 143):  # interrupted: no report of a half-run session
        return code
    session = time.perf_counter() - start
    # Each experiment's clock counts all its sessions, killed ones too: their sum is the time of a
    # `make experiments` that was interrupted and resumed, where this session alone would be a part.
    total = sum(WallClock.read(exp.folder.path / TIMING_FILE) for exp in experiments)
    if len(chosen) == len(EXPERIMENTS):
        atomic_write_text(
            args.out / "timing.json",
            json.dumps(
                {
                    "mode": "quick" if args.quick else "full",
                    "workers": experiments[0].workers,
                    "total_s": round(total, 1),
                    "session_s": round(session, 1),
                },
                indent=1,
            )
            + "\n"
        )
    report = write_report(args.out, report_options(args))
    print(
        f"[all] {format_duration(session)} in all, {format_duration(total)} over every session of these "
        f"experiments; report -> {report}",
        flush=True,
    )
    return code


if __name__ == "__main__":
    raise SystemExit(main())

"""``lmslam replay``: run a landmark data set through the SLAM front end and score its data association."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from lmslam.cli.outputs import FIGURE_KINDS, figure_file, output_file


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "replay",
        help="replay a landmark data set through SLAM and score the data association (E, Eq. 8-9)",
        description=(
            "Replay victoria-park (the gtsam wheel's copy) or a data file (ISAM .txt, g2o .g2o, gtsam "
            ".graph) through lmslam's iSAM2 SLAM and print E, the number of landmarks created and more as "
            "JSON. The poses are one trajectory in ascending id; edges beside it are loop closures."
        ),
    )
    parser.add_argument(
        "source",
        help="victoria-park, or a data file: PATH.txt (ISAM format, or g2o lines), PATH.g2o or PATH.graph "
        "(gtsam's VERTEX2/EDGE2/BR, read as gtsam.load2D reads it)",
    )
    parser.add_argument(
        "--association",
        help="gt (true ids), nn (the default), jcbb, a registered lmslam.association method or "
        "package.module:function; it overrides --config's association, --set overrides it",
    )
    parser.add_argument(
        "--config",
        metavar="TOML",
        help="SlamConfig keys from a TOML file, or its [slam] table where it has one (an episode config, as "
        "simulate takes; the replay uses only that table)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a SlamConfig key, e.g. robust_kernel=cauchy (slam.robust_kernel, as simulate has "
        "it, also works)",
    )
    parser.add_argument(
        "--calibrate-odometry",
        action="store_true",
        help="first scale the odometry heading noise from a ground-truth replay (needs true ids)",
    )
    parser.add_argument("--poses", type=int, metavar="N", help="replay only the first N poses")
    parser.add_argument(
        "--no-loop-closures",
        action="store_true",
        help="leave the data set's loop closures out: the landmarks alone must find the loops",
    )
    parser.add_argument("--json", metavar="FILE", type=output_file, help="also write the summary to FILE")
    parser.add_argument(
        "--plot", metavar="FILE", type=figure_file,
        help=f"draw the estimated path and features ({FIGURE_KINDS})",
    )
    parser.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    import dataclasses

    from lmslam import config as cfg
    from lmslam.association import method
    from lmslam.datasets import load_dataset
    from lmslam.errors import ConfigError
    from lmslam.files import atomic_write_text
    from lmslam.results import strict_dumps
    from lmslam.slam import replay
    from lmslam.slam.replay import calibrate_odometry

    # the replay's config is a SlamConfig: `slam.KEY`, as simulate spells it, is the same key here
    overrides = {k.removeprefix("slam."): v for k, v in map(cfg.parse_override, args.set)}
    if args.association is not None:
        overrides = {"association": args.association, **overrides}
    config, given = _slam_config(args.config, overrides)
    method(config.association, "association")  # an unknown name fails here, before the data set is read
    if args.calibrate_odometry and "odometry_noise_scale" in given:  # one would silently replace the other
        raise ConfigError("--calibrate-odometry", "sets odometry_noise_scale, which is given too: drop one")
    data = load_dataset(args.source)
    if args.poses is not None:
        if not 1 <= args.poses <= data.n_poses:
            raise ConfigError("--poses", f"must be in 1..{data.n_poses}, got {args.poses}")
        data = data.slice(args.poses)
    if args.no_loop_closures:
        data = data.without_loop_closures()
    if data.n_observations == 0:
        nothing = " and there is nothing to calibrate the odometry against" if args.calibrate_odometry else ""
        print(f"lmslam: note: {data.name} has no landmark observations, so E is 0 by construction{nothing}",
              file=sys.stderr)  # fmt: skip
    elif args.calibrate_odometry:
        config = dataclasses.replace(config, odometry_noise_scale=calibrate_odometry(data, config))
    result = replay(data, config, progress=sys.stderr.isatty())
    summary = {**result.summary(), "config": cfg.to_dict(config)}
    text = strict_dumps(summary, indent=2)
    print(text)
    if args.json:
        atomic_write_text(args.json, text + "\n")
    if args.plot:
        from lmslam.plots.style import new_figure, save
        from lmslam.plots.trajectory import plot_estimate

        fig, (ax,) = new_figure(width=6.0, height=6.0)
        title = f"{data.name}, {config.association}: E = {result.E}, {result.landmarks_created} landmarks"
        markers = result.estimate.markers
        plot_estimate(ax, result.path, result.features, markers, title=title, loops=data.loop_pose)
        save(fig, args.plot)
    return 0


def _slam_config(path: str | None, overrides: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """The SlamConfig of ``--config`` and ``overrides``, and the keys either gives. A file with a table of
    an episode config (``[slam]``, ``[sim]``, ``[evaluation]``: what simulate and the drivers' episodes
    read) is one: it is read whole, so that its errors name their lines, and its other tables are checked
    but not used. (One with ``[sim]`` alone was "unknown key 'sim'" among SlamConfig's keys.)"""
    import dataclasses

    from lmslam import config as cfg
    from lmslam.sim.episode import EpisodeConfig
    from lmslam.slam import SlamConfig

    data = cfg.read_toml(path) if path is not None else {}
    if not any(isinstance(data.get(f.name), dict) for f in dataclasses.fields(EpisodeConfig)):
        return cfg.load(SlamConfig, path, overrides), {**data, **overrides}
    episode = cfg.load(EpisodeConfig, path, {f"slam.{k}": v for k, v in overrides.items()})
    return episode.slam, {**data.get("slam", {}), **overrides}

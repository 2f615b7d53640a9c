"""``lmslam world``: look at an environment (size, free area, features, place classes, a picture)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from lmslam.cli.outputs import FIGURE_KINDS, figure_file, json_file
from lmslam.cli.simulate import seed_argument
from lmslam.files import atomic_write_text


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("world", help="describe and draw environments (maps, places, features)")
    sub = parser.add_subparsers(dest="world_command", required=True, metavar="ACTION")
    summary = "summary of one environment, optionally as JSON and a picture"
    describe = sub.add_parser(
        "describe", help=summary, description=f"Print the {summary}: size, free area, features, places."
    )
    describe.add_argument("env", metavar="ENV", help="a name from data/environments.toml or the files "
                          "$LMSLAM_ENVIRONMENTS names, office-<seed>, manhattan-<rows>, or the path of a ROS "
                          "map YAML")  # fmt: skip
    describe.add_argument(
        "--json", metavar="FILE", type=json_file, help="write the summary as JSON ('-' for stdout)"
    )
    describe.add_argument("--plot", metavar="FILE", type=figure_file,
                          help=f"write a Fig. 2-style picture ({FIGURE_KINDS})")  # fmt: skip
    describe.add_argument("--seed", type=seed_argument, default=0, help="seed of the features (default 0)")
    describe.add_argument("--features", type=int, default=None, metavar="N",
                          help="override the feature count")
    describe.add_argument("--data-dir", default=None, metavar="DIR",
                          help="data folder holding maps/ (default $LMSLAM_DATA, else ../shared/data)")
    describe.set_defaults(func=_describe)
    listing = sub.add_parser("list", help="the names in data/environments.toml and in the files "
                             "$LMSLAM_ENVIRONMENTS names")
    listing.set_defaults(func=_list)


def summary(env: Any) -> dict[str, Any]:
    """The JSON-ready description of an Environment."""
    from lmslam.world.places import place_fractions

    free_area = float(env.map.free.sum()) * env.map.resolution**2
    return {
        "name": env.name,
        "label": env.meta.get("label", env.name),
        "description": env.description,
        "source": env.meta.get("source", env.map.source),
        "size_m": [round(v, 3) for v in env.map.size_m],
        "shape": list(env.map.shape),
        "resolution": env.map.resolution,
        "origin_xy": list(env.map.origin_xy),
        "free_area_m2": round(free_area, 2),
        "features": int(env.features.shape[0]),
        "place_classes": [p.name.lower() for p in env.place_classes],
        "place_fractions": {k: round(v, 4) for k, v in place_fractions(env.places).items()},
        "doors": int(len(env.meta.get("doors", []))),
        "junctions": int(len(env.meta.get("junctions", []))),
        "seed": env.meta.get("seed"),
        "load_s": round(env.meta.get("timings", {}).get("total_s", float("nan")), 3),
    }


def _describe(args: argparse.Namespace) -> int:
    from lmslam.errors import ConfigError
    from lmslam.results import strict_dumps
    from lmslam.world import load_environment

    try:
        env = load_environment(args.env, seed=args.seed, n_features=args.features, data_dir=args.data_dir)
    except ConfigError as err:
        if err.key != "n_features":
            raise
        raise ConfigError("--features", err.why) from None  # the count given here
    info = summary(env)
    fr = info["place_fractions"]
    out = sys.stderr if args.json == "-" else sys.stdout  # stdout holds the JSON alone then
    said = f": {info['description']}" if info["description"] else ""  # a table of one's own may say nothing
    print(f"{info['label']}{said}", file=out)
    print(f"  source      {info['source']}", file=out)
    width, height = info["size_m"]
    print(f"  size        {width:.1f} x {height:.1f} m at {info['resolution']} m/cell, "
          f"{info['free_area_m2']:.1f} m^2 free", file=out)  # fmt: skip
    print(f"  features    {info['features']} (seed {info['seed']})", file=out)
    print("  places      " + ", ".join(f"{k} {100 * v:.1f}%" for k, v in fr.items())
          + f"  (discerned: {', '.join(info['place_classes'])}; {_count(info['doors'], 'door')}, "
          f"{_count(info['junctions'], 'junction')})", file=out)  # fmt: skip
    print(f"  built in    {info['load_s']:.2f} s", file=out)
    if args.json:
        text = strict_dumps(info, indent=2)
        if args.json == "-":
            print(text)
        else:
            atomic_write_text(args.json, text + "\n")
    if args.plot:
        from lmslam.plots import style
        from lmslam.plots.world import plot_environment

        ax = plot_environment(env)
        style.save(ax.figure, args.plot)
    return 0


def _list(args: argparse.Namespace) -> int:
    from lmslam.world.registry import registry

    for name, spec in registry().items():
        print(f"{name:12s} {spec.kind:10s} {spec.description or spec.map or ''}")
    return 0


def _count(n: int, thing: str) -> str:
    return f"{n} {thing}" if n == 1 else f"{n} {thing}s"

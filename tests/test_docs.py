"""The commands, options, config keys, paths, modules and make targets the README and docs/ name exist: a
renamed flag or key, a moved file or a removed target makes the text wrong without a word otherwise."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import io
import re
import shlex
import typing
from pathlib import Path

import pytest

from lmslam.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = ("README.md", "docs/usage.md", "docs/findings.md")
PLACEHOLDER = re.compile(r"[A-Z]{3,}|<|\$|\*|\.\.\.")


def spans(doc: str) -> list[tuple[int, str]]:
    """(line, text) of every backticked span (fenced blocks left out) and indented command line."""
    text = (ROOT / doc).read_text()
    text = re.sub(r"```.*?```", lambda m: "\n" * m.group(0).count("\n"), text, flags=re.S)
    out = [(text.count("\n", 0, m.start()) + 1, " ".join(m.group(1).split()))
           for m in re.finditer(r"`([^`]+)`", text)]  # fmt: skip
    lines = enumerate(text.splitlines(), 1)
    out += [(i, line.strip()) for i, line in lines if line.startswith("    lmslam ")]
    return out


def keys(cls: type, prefix: str = "") -> set[str]:
    """Every dotted key of config dataclass ``cls``, tables included."""
    out: set[str] = set()
    for f in dataclasses.fields(cls):
        sub = typing.get_type_hints(cls)[f.name]
        out.add(prefix + f.name)
        if dataclasses.is_dataclass(sub) and isinstance(sub, type):
            out |= keys(sub, f"{prefix}{f.name}.")
    return out


def subparsers(parser: argparse.ArgumentParser, name: str = "lmslam") -> dict[str, argparse.ArgumentParser]:
    out = {name: parser}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub, p in action.choices.items():
                out |= subparsers(p, f"{name} {sub}")
    return out


def driver_flags(module: str) -> set[str]:
    """The options of ``python -m experiments.MODULE``, from its --help."""
    mod = importlib.import_module(f"experiments.{module}")
    main = mod.main if module in ("run_all", "tune_density") else None
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        if main is not None:
            main(["--help"])
        else:
            from experiments.common.cli import parse_args

            parse_args(module, "", ["--help"])
    return set(re.findall(r"--[\w-]+", out.getvalue()))


def config_keys(command: str) -> set[str]:
    """The keys ``--set`` takes in ``command`` (a driver's are its config class's)."""
    from lmslam.learn.config import LearnConfig
    from lmslam.policy.config import PolicyConfig
    from lmslam.policy.density import DensityParams
    from lmslam.policy.place import PlaceParams
    from lmslam.policy.uncertainty import UncertaintyParams
    from lmslam.sim.episode import EpisodeConfig
    from lmslam.slam.config import SlamConfig

    if command in ("lmslam simulate", "lmslam evaluate", "lmslam consistency"):
        policy = {f"policy.{k}" for c in (PlaceParams, UncertaintyParams, DensityParams, PolicyConfig)
                  for k in keys(c)}  # fmt: skip
        return keys(EpisodeConfig) | policy
    if command == "lmslam learn":
        return keys(LearnConfig)
    if command == "lmslam replay":
        return keys(SlamConfig) | {f"slam.{k}" for k in keys(SlamConfig)}
    module = importlib.import_module(f"experiments.{command.split('.', 1)[1]}")
    configs = [v for v in vars(module).values() if isinstance(v, type) and v.__name__.endswith("Config")
               and v.__module__ == module.__name__]  # fmt: skip
    return set().union(*(keys(c) for c in configs))


def command_problems(text: str) -> list[str]:
    words = shlex.split(text.replace("[", " ").replace("]", " ").replace("|", " "))
    while words and re.fullmatch(r"[A-Z_]+=\S*", words[0]):  # an environment variable set for the command
        words = words[1:]
    if words[:1] == [".venv/bin/lmslam"]:
        words[0] = "lmslam"
    if words[:1] == ["lmslam"]:
        parsers = subparsers(build_parser())
        command = "lmslam"
        for w in words[1:]:
            if f"{command} {w}" not in parsers:
                break
            command = f"{command} {w}"
        flags = {o for a in parsers[command]._actions for o in a.option_strings}
    elif len(words) > 2 and words[0].endswith("python") and words[1] == "-m":
        command = words[2]
        flags = driver_flags(command.split(".", 1)[1])
    else:
        return []
    options = [w.split("=")[0] for w in words if w.startswith("--")]
    found = [f"{command} has no option {o}" for o in options if o not in flags]
    settings = [words[i + 1].split("=")[0] for i, w in enumerate(words[:-1]) if w == "--set"]
    known = config_keys(command) if settings else set()
    return found + [f"{command}: --set {k} is no config key" for k in settings
                    if k not in known and not PLACEHOLDER.search(k)]  # fmt: skip


DRIVERS = ("manhattan", "crossval", "sensor_range", "victoria_park", "real_robot", "marker_benefit",
           "robust_backend", "place_recognition", "aliasing")
#: The first parts of the dotted config keys the docs name outside a command.
TABLES = ("sim", "slam", "evaluation", "policy", "learn", "episode", "replication", "rule_search",
          "robust_backend", "paired_critic", "headroom", "deployment")


#: Dotted names the docs use that are not config keys: meta.json's.
META_KEYS = {"robust_backend.fingerprints"}
FILE_NAME = re.compile(r".*\.(py|json|toml|csv|md|png|pdf|npz|txt|yaml)")


def any_config_key() -> set[str]:
    """Every key some command or driver takes with --set."""
    commands = ["lmslam simulate", "lmslam learn", "lmslam replay", *(f"experiments.{d}" for d in DRIVERS)]
    return set().union(*(config_keys(c) for c in commands))


def reference_problems(text: str) -> list[str]:
    """What is wrong with one span: a command's options and keys, a config key, a path, a module, a make
    target."""
    key = text.removeprefix("--set ").split("=")[0].strip()
    if (text.startswith("--set ") or re.fullmatch(r"[a-z_]+(\.[a-z_]+)+", key) and key.split(".")[0] in TABLES
            ) and not PLACEHOLDER.search(key) and not FILE_NAME.fullmatch(key) and key not in META_KEYS:
        return [] if key in any_config_key() else [f"{key} is no config key"]
    if re.match(r"(\.venv/bin/)?(lmslam|python) |[A-Z_]+=\S* (lmslam|python) ", text):
        return command_problems(text)
    if text.startswith("make "):
        targets = set(re.findall(r"^([\w-]+):", (ROOT / "Makefile").read_text(), re.M))
        return [f"no make target {t}" for t in text.split()[1:] if "=" not in t and t not in targets]
    gym_id = text.startswith("lmslam/") and text.endswith("-v0")  # lmslam/LandmarkDeployment-v0
    if re.fullmatch(r"(lmslam|experiments|tests|bench|data|docs)/[\w./-]+", text) and not gym_id and not (
            PLACEHOLDER.search(text)):
        return [] if (ROOT / text.rstrip("/")).exists() else [f"no file {text}"]
    return [f"{name} does not import" for name in re.findall(r"\blmslam(?:\.[A-Za-z_]\w*)+", text)
            if not importable(name)]  # fmt: skip


def importable(name: str) -> bool:
    """``name`` is a module, or an attribute (a dataclass's field too) of one."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj: object = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            fields = {f.name for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(obj) else set()
            if not hasattr(obj, attr) and attr not in fields:
                return False
            obj = getattr(obj, attr, None)
        return True
    return False


@pytest.mark.parametrize("doc", DOCS)
def test_every_reference_of_the_docs_exists(doc: str) -> None:
    problems = [f"{doc}:{line}: `{text}`: {why}" for line, text in spans(doc)
                for why in reference_problems(text)]  # fmt: skip
    assert not problems, "\n".join(problems)


def test_the_check_finds_what_is_wrong() -> None:
    """It can fail: a flag, a key, a path, a module and a target that do not exist are each found."""
    assert command_problems("lmslam simulate manhattan --frobnicate 3")
    assert command_problems("lmslam learn --env manhattan --set tolerence=1")
    assert command_problems("python -m experiments.manhattan --set evaluation.rnus=3")
    assert reference_problems("experiments/configs/nowhere.toml")
    assert reference_problems("lmslam.sim.episode.run_episodes")
    assert reference_problems("make fig-9")
    assert reference_problems("--set local_map_scanz=1") and reference_problems("sim.battery.capacity")
    assert not reference_problems("lmslam simulate manhattan --policy doorway --set policy.min_gap_m=3")


def test_every_environment_argument_says_that_names_of_ones_own_registry_files_go_too() -> None:
    """$LMSLAM_ENVIRONMENTS' names work wherever an environment goes (usage.md): each help says so."""
    parsers = subparsers(build_parser())
    for name in ("lmslam simulate", "lmslam consistency", "lmslam evaluate", "lmslam world describe"):
        env = next(a for a in parsers[name]._actions if a.dest == "env")
        assert "$LMSLAM_ENVIRONMENTS" in (env.help or "") and "ROS map YAML" in (env.help or ""), name


def test_every_figure_option_names_every_format_it_takes() -> None:
    """They all take `FIGURE_SUFFIXES` (figure_file); the helps said PNG, PNG/PDF or .png, .pdf, .svg."""
    from lmslam.cli.outputs import FIGURE_SUFFIXES, figure_file

    for name, parser in subparsers(build_parser()).items():
        for action in parser._actions:
            if action.type is figure_file:
                named = set(re.findall(r"[A-Z]{3,4}", action.help or ""))
                assert named == {s.removeprefix(".").upper() for s in FIGURE_SUFFIXES}, (name, action.help)


def test_usage_names_every_field_a_policy_sees() -> None:
    """Its paragraph on one's own policy is where a policy's author learns what ``act`` gets."""
    from lmslam.sim.interfaces import DecisionState

    text = (ROOT / "docs/usage.md").read_text()
    paragraph = text[text.index("Your own policy:"):text.index("Name either by its import")]
    named = set(re.findall(r"`(\w+)`", paragraph))
    assert {f.name for f in dataclasses.fields(DecisionState)} <= named

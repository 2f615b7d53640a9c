import io
import json
from pathlib import Path

import numpy as np
import pytest

from lmslam.cli import main
from lmslam.cli.simulate import COLUMNS
from lmslam.policy.tabular import SoftmaxPolicy
from lmslam.world import load_environment
from lmslam.world.types import Place

SHORT = ["--set", "sim.battery.capacity_m=20", "--quiet"]


def test_simulate_writes_runs_and_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, png = tmp_path / "sim.json", tmp_path / "sim.png"
    rc = main(["simulate", "manhattan", "--policy", "always", "--runs", "3", "--seed", "1", "--sensor-range",
               "1.0", "--json", str(out), "--plot", str(png), *SHORT])  # fmt: skip
    assert rc == 0
    doc = json.loads(out.read_text())
    assert (
        len(doc["runs"]) == 3
        and doc["policy"] == "always"
        and doc["config"]["sim"]["detector"]["radius"] == 1.0
    )
    for run in doc["runs"]:
        assert set(COLUMNS) <= set(run)
        assert run["markers_dropped"] == 5 and run["failed"] is False and run["distance_m"] <= 20.0
    assert set(doc["summary"]) == set(COLUMNS)
    for col in COLUMNS:
        s = doc["summary"][col]
        assert s["n"] == 3 and s["ci95"][0] <= s["mean"] <= s["ci95"][1]
    assert doc["summary"]["markers_dropped"]["mean"] == 5.0
    assert png.stat().st_size > 10_000
    assert "policy=always  association=nn  runs=3  seed=1" in capsys.readouterr().out
    # Same seed, same numbers.
    again = tmp_path / "again.json"
    main(["simulate", "manhattan", "--policy", "always", "--runs", "3", "--seed", "1",
          "--sensor-range", "1.0", "--json", str(again), *SHORT])  # fmt: skip
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in json.loads(again.read_text())["runs"]]
    assert strip == [{k: v for k, v in r.items() if k != "wall_s"} for r in doc["runs"]]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["no-such-world"], "no-such-world"),
        (["manhattan", "--sensor-range", "0"], "detector.radius"),
        (["manhattan", "--sensor-range=-1"], "detector.radius"),
        (["manhattan", "--policy", "sometimes"], "sometimes"),
        (["manhattan", "--association", "psychic"], "psychic"),
        (["manhattan", "--set", "sim.detector.colour=1"], "sim.detector.colour"),
        (["manhattan", "--runs", "0"], "--runs"),
        (["manhattan", "--workers", "0"], "option '--workers': must be >= 1, got 0"),
        (["manhattan", "--config", "missing.toml"], "missing.toml: config file not found"),
        (["manhattan", "--policy", "doorway", "--set", "policy.bogus=1"], "'policy.bogus': unknown key"),
        (["manhattan", "--policy", "doorway", "--set", "policy.min_gap_m=-1"], "'policy.min_gap_m'"),
        (["manhattan", "--policy", "never", "--set", "policy.x=1"], "never has no parameters to set"),
    ],
)
def test_bad_input_is_one_line_exit_2(
    argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["simulate", *argv, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "Traceback" not in err[0]


@pytest.mark.parametrize(
    ("command", "table", "key", "line"),
    [
        ("simulate", "[sim.navigation]\nrobot_radius = 3.0", "sim.navigation.robot_radius", 3),
        ("simulate", "[sim.navigation]\nplan_resolution = 100.0", "sim.navigation.plan_resolution", 3),
        ("evaluate", "[sim.battery]\ncapacity_m = 0.1", "sim.battery", 2),
        ("simulate", "[sim.battery]\ncapacity_m = 5.0\n[evaluation]\nrelation_every = 100",
         "evaluation.relation_every", 5),
        ("consistency", "[sim.navigation]\nrobot_radius = 3.0", "sim.navigation.robot_radius", 3),
    ],
)
def test_a_config_value_the_world_or_a_route_refuses_names_its_file_and_line(
    tmp_path: Path, command: str, table: str, key: str, line: int, capsys: pytest.CaptureFixture[str]
) -> None:
    """Checks made only when the route is planned or the episode runs, after --config loaded, named the
    key alone: which file set it was left to guess."""
    path = tmp_path / "episode.toml"
    path.write_text(f"# episode settings\n{table}\n")
    where = ["manhattan"] if command != "evaluate" else ["--env", "manhattan", "--policy", "never"]
    assert main([command, *where, "--config", str(path), "--runs", "1", "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"lmslam: error: config key '{key}': ")
    assert err[0].endswith(f" ({path}:{line})")
    path.write_text("[sim]\nmarkers = 3\n")
    radius = ["--set", "sim.navigation.robot_radius=3"]  # not the file's: the key alone, as at load
    assert main(["simulate", "manhattan", "--config", str(path), *radius, "--runs", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "'sim.navigation.robot_radius': " in err and str(path) not in err


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "manhattan", "--seed", "-1"],
        ["evaluate", "--env", "manhattan", "--policy", "never", "--runs", "1", "--seed", "-5"],
        ["consistency", "manhattan", "--seed", "x"],
        ["world", "describe", "manhattan", "--seed", "-1"],
    ],
)
def test_a_seed_below_zero_is_a_usage_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    """numpy's SeedSequence takes integers >= 0 only; its own error would be a traceback."""
    with pytest.raises(SystemExit) as stop:
        main(argv)
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "argument --seed: must be an integer >= 0" in err
    assert "Traceback" not in err


@pytest.mark.parametrize(("argv", "command"), [
    (["simulate", "manhattan", "--bogus"], "simulate"),
    (["simulate", "--bogus", "1", "manhattan"], "simulate"),
    (["policy", "show", "x.json", "--bogus"], "policy show"),
    (["world", "list", "--bogus"], "world list"),
])  # fmt: skip
def test_an_unknown_option_is_told_with_its_commands_usage(argv, command, capsys) -> None:
    """Not with the top-level `usage: lmslam [-h] COMMAND ...`, which does not show the options there are."""
    with pytest.raises(SystemExit) as stop:
        main(argv)
    usage, *_, error = capsys.readouterr().err.strip().splitlines()
    assert stop.value.code == 2 and usage.startswith(f"usage: lmslam {command} [-h]")
    assert error.startswith(f"lmslam {command}: error: unrecognized arguments: --bogus")


def test_running_out_of_memory_is_one_line(monkeypatch, capsys: pytest.CaptureFixture[str]) -> None:
    """manhattan-1000 asks numpy for 27 GiB: a too-large environment is bad input, not a traceback."""
    import lmslam.world

    def too_large(*args, **kwargs):
        raise MemoryError("Unable to allocate 26.8 GiB")

    monkeypatch.setattr(lmslam.world, "load_environment", too_large)
    assert main(["simulate", "manhattan-1000", "--runs", "1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "out of memory (Unable to allocate 26.8 GiB)" in err[0]


@pytest.mark.parametrize("command", ["evaluate", "simulate", "consistency"])
def test_synthetic_is_named_as_learns_toy_problem_with_what_to_do_instead(
    command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """'lmslam learn --env synthetic' works; its name elsewhere says in one line why not and what instead."""
    where = ["--env", "synthetic", "--policy", "never"] if command == "evaluate" else ["synthetic"]
    assert main([command, *where, "--runs", "1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'synthetic' is the toy problem that only 'lmslam learn' runs" in err[0]
    assert "evaluate the policy.json in a map environment" in err[0]


def test_consistency_prints_the_nees_of_the_pose_covariance(capsys: pytest.CaptureFixture[str]) -> None:
    import re

    rc = main(["consistency", "manhattan", "--runs", "3", "--set", "slam.local_map_scans=1", "--quiet"])
    out = capsys.readouterr().out
    assert rc == 0 and "association=gt" in out
    share = float(re.search(r"beyond chi2_3\(0\.999\)\s+([\d.]+)%", out).group(1))  # type: ignore[union-attr]
    median = float(re.search(r"median NEES\s+([\d.]+)", out).group(1))  # type: ignore[union-attr]
    assert share < 5.0 and 1.0 < median < 4.0
    assert main(["consistency", "manhattan", "--runs", "0"]) == 2
    assert "--runs" in capsys.readouterr().err


def test_consistency_gives_the_same_numbers_on_any_number_of_workers(capsys) -> None:
    printed = []
    for workers in ("1", "2"):
        assert main(["consistency", "manhattan", "--runs", "3", "--association", "nn", "--workers", workers,
                     *SHORT]) == 0  # fmt: skip
        printed.append(capsys.readouterr().out)
    assert printed[0] == printed[1] and "median NEES" in printed[0]


def test_set_policy_keys_change_the_policys_parameters(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                                        ) -> None:  # fmt: skip
    def dropped(*policy: str) -> list[int]:
        out = tmp_path / "rule.json"
        argv = ["simulate", "manhattan", *policy, "--runs", "2", "--seed", "3", "--json", str(out), *SHORT]
        assert main(argv) == 0
        return [r["markers_dropped"] for r in json.loads(out.read_text())["runs"]]

    assert dropped("--policy", "doorway") == [0, 0]  # Manhattan has no doorways, and the command says so
    assert "manhattan discerns only corridor, junction, so a policy that drops at doorway never drops" in (
        capsys.readouterr().err
    )
    rule = ["--set", 'policy.places=["junction"]', "--set", "policy.min_gap_m=3"]
    assert all(k > 0 for k in dropped("--policy", "doorway", *rule))
    assert "never drops" not in capsys.readouterr().err
    assert main(["consistency", "manhattan", "--set", "policy.min_gap_m=3", "--runs", "1", *SHORT]) == 2


def test_with_params_rebuilds_a_heuristic_and_checks_its_keys() -> None:
    from lmslam.errors import ConfigError
    from lmslam.policy import make_policy, with_params

    base = make_policy("doorway")
    rule = with_params(base, {"places": ["junction", "corridor"], "min_gap_m": 2})
    assert rule.params.places == ("junction", "corridor") and rule.params.min_gap_m == 2.0
    assert rule.name == "junction+corridor" and base.params.places == ("doorway",)  # a new policy
    assert with_params(base, {}) is base
    assert with_params(make_policy("uncertainty"), {"growth_m": 0.3}).params.growth_m == 0.3
    with pytest.raises(ConfigError, match="policy.growth_m"):
        with_params(make_policy("uncertainty"), {"growth_m": 0})


def test_the_numbers_do_not_depend_on_the_workers(tmp_path: Path) -> None:
    docs = []
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}.json"
        assert main(["simulate", "manhattan", "--policy", "random", "--runs", "4", "--seed", "5",
                     "--workers", workers, "--json", str(out), *SHORT]) == 0  # fmt: skip
        runs = json.loads(out.read_text())["runs"]
        docs.append([{k: v for k, v in r.items() if k != "wall_s"} for r in runs])
    assert docs[0] == docs[1] and len({r["seed"] for r in docs[0]}) == 4


def test_density_says_when_it_runs_untuned(capsys: pytest.CaptureFixture[str], monkeypatch) -> None:
    import lmslam.policy.density

    assert main(["evaluate", "--env", "manhattan-2", "--policy", "density", "--runs", "1", *SHORT]) == 0
    err = capsys.readouterr().err
    assert "density has no parameters tuned for manhattan-2" in err
    assert "(python -m experiments.tune_density --scenarios manhattan-2, run in " in err  # what to type
    assert main(["evaluate", "--env", "manhattan", "--policy", "density", "--runs", "1", *SHORT]) == 0
    err = capsys.readouterr().err
    assert "no parameters tuned" not in err and "revision" not in err  # the shipped file has [manhattan]
    monkeypatch.setattr(lmslam.policy.density, "tuned_revision", lambda path=None: 1)
    assert main(["evaluate", "--env", "manhattan", "--policy", "density", "--runs", "1", *SHORT]) == 0
    assert "tuned at numbers revision 1" in capsys.readouterr().err


def test_a_killed_run_with_json_resumes_from_its_partial_file(tmp_path: Path, monkeypatch, capsys) -> None:
    import lmslam.files

    def without_wall(doc: dict) -> list[dict]:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in doc["runs"]]

    args = ["simulate", "manhattan", "--policy", "equidistant", "--runs", "3", "--seed", "5",
            "--workers", "1", *SHORT]  # fmt: skip
    assert main([*args, "--json", str(tmp_path / "whole.json")]) == 0
    whole = json.loads((tmp_path / "whole.json").read_text())
    assert not (tmp_path / "whole.json.partial").exists()  # done: nothing is left to resume

    def killed(path: Path, text: str) -> None:
        raise KeyboardInterrupt  # the run is killed just before it writes its JSON

    out = tmp_path / "run.json"
    monkeypatch.setattr(lmslam.files, "atomic_write_text", killed)
    assert main([*args, "--json", str(out)]) == 130
    monkeypatch.undo()
    partial = Path(f"{out}.partial")
    assert len(partial.read_text().splitlines()) == 3
    with partial.open("a") as fh:
        fh.write('{"key": "torn')  # the line being written at the kill
    capsys.readouterr()
    assert main([*args, "--json", str(out)]) == 0
    assert "3 of the 3 runs resumed from" in capsys.readouterr().err
    assert without_wall(json.loads(out.read_text())) == without_wall(whole) and not partial.exists()
    partial.write_text(json.dumps({"key": "another run's", "row": whole["runs"][0]}) + "\n")
    assert main([*args, "--json", str(out)]) == 0
    err = capsys.readouterr().err
    assert "holds runs of another policy, config or environment; they are not used" in err
    assert "resumed" not in err and without_wall(json.loads(out.read_text())) == without_wall(whole)


def test_a_damaged_partial_file_is_left_out_with_a_note(tmp_path: Path, capsys) -> None:
    """The partial file is the toolkit's, not the user's input: what it cannot give is run again."""
    out = tmp_path / "run.json"
    args = ["simulate", "manhattan", "--runs", "2", "--workers", "1", *SHORT, "--json", str(out)]
    assert main(args) == 0
    whole = json.loads(out.read_text())["runs"]
    partial = Path(f"{out}.partial")
    partial.write_bytes(bytes(range(128, 256)) + b"\n\xff\xfe\xfd")
    capsys.readouterr()
    assert main(args) == 0
    err = capsys.readouterr().err.strip()
    assert f"note: {partial} has 2 damaged lines, not used; what they held is run again" in err
    assert "Traceback" not in err and "resumed" not in err and not partial.exists()
    assert [r["E"] for r in json.loads(out.read_text())["runs"]] == [r["E"] for r in whole]


def test_a_line_torn_twice_costs_only_its_own_run(tmp_path: Path, monkeypatch, capsys) -> None:
    """A torn last line is cut off when the run resumes, so that the next run's line is not appended to it."""
    from lmslam.cli.simulate import _finished_runs

    partial = tmp_path / "x.json.partial"
    partial.write_text(json.dumps({"key": "k", "row": {"seed": 1}}) + "\n" + '{"key": "k", "ro')
    assert _finished_runs(partial, "k", [1, 2]) == {1: {"seed": 1}}
    assert partial.read_text().endswith("}\n") and "damaged" not in capsys.readouterr().err
    partial.write_bytes(b"\xff\xfe\x80 no newline: bytes no kill tore")
    assert _finished_runs(partial, "k", [1]) == {} and "has 1 damaged line" in capsys.readouterr().err


def test_simulate_and_evaluate_run_density_with_its_tuned_parameters(tmp_path: Path) -> None:
    """Both commands run the Density the experiments run: tuned for the environment."""
    from lmslam.cli.simulate import deployment_policy
    from lmslam.policy.density import DensityParams, DensityPolicy

    tuned = DensityPolicy.for_environment("manhattan").params
    assert tuned != DensityParams() and deployment_policy("density", "manhattan").params == tuned
    a, b = tmp_path / "sim.json", tmp_path / "eval.json"
    runs = ["--policy", "density", "--runs", "2", *SHORT]
    assert main(["simulate", "manhattan", *runs, "--json", str(a)]) == 0
    assert main(["evaluate", "--env", "manhattan", *runs, "--json", str(b)]) == 0
    es = [[r["E"] for r in json.loads(p.read_text())["runs"]] for p in (a, b)]
    assert es[0] == es[1]


def test_a_learned_policy_run_in_other_episodes_than_its_own_gets_a_note(capsys) -> None:
    from types import SimpleNamespace

    from lmslam.cli.simulate import _note_learned_elsewhere

    learned = {"sim": {"battery": {"capacity_m": 60.0}, "markers": 5}, "slam": {"association": "nn"}}
    here = {"sim": {"battery": {"capacity_m": 150.0}, "markers": 5, "added_since": 1},
            "slam": {"association": "nn"}}  # fmt: skip
    streets = load_environment("manhattan")  # corridors and junctions
    _note_learned_elsewhere(SimpleNamespace(metadata={"config": {"episode": learned}}), here, streets)
    assert capsys.readouterr().err.strip().endswith("(learned -> here): sim.battery.capacity_m 60.0 -> 150.0")
    _note_learned_elsewhere(SimpleNamespace(metadata={"config": {"episode": learned}}), learned, streets)
    _note_learned_elsewhere(SimpleNamespace(), here, streets)  # a heuristic: nothing learned
    assert capsys.readouterr().err == ""
    toy = {"environments": ["synthetic"], "config": {"episode": learned}}  # its episode config: unused
    _note_learned_elsewhere(SimpleNamespace(metadata=toy), here, streets)  # it said nothing of that
    note = "the policy was learned on the 'synthetic' toy problem, not in a simulated environment"
    assert capsys.readouterr().err == f"lmslam: note: {note}\n"


def test_a_learned_policy_run_where_it_never_decided_at_a_place_class_gets_a_note(capsys) -> None:
    from lmslam.cli.simulate import _note_learned_elsewhere
    from lmslam.policy.state import StateBins

    bins = StateBins()
    counts = np.zeros((bins.n_states, 2), dtype=int)
    corridor = bins.index_features(np.array([90.0]), np.array([5.0]), np.array([np.inf]),
                                   np.array([int(Place.CORRIDOR)]))  # fmt: skip
    counts[corridor] = [30, 10]
    learned = {"sim": {"markers": 5}}
    policy = SoftmaxPolicy(bins, counts=counts, metadata={"config": {"episode": learned}})
    _note_learned_elsewhere(policy, learned, load_environment("manhattan"))
    assert capsys.readouterr().err == (
        "lmslam: note: the policy never decided at junction while it learned; manhattan has them, and there "
        "it drops at its prior's rate\n"
    )
    counts[corridor + int(Place.JUNCTION) - int(Place.CORRIDOR)] = [1, 0]  # the next place bin: a junction
    policy = SoftmaxPolicy(bins, counts=counts, metadata={"config": {"episode": learned}})
    _note_learned_elsewhere(policy, learned, load_environment("manhattan"))
    assert capsys.readouterr().err == ""


def test_the_notes_of_place_classes_name_only_those_the_map_has(tmp_path: Path, capsys) -> None:
    """A map YAML discerns all four classes, but two rooms and a door have no corridor or junction: a
    learned policy never decided at doorways there, and a junction policy never drops."""
    from lmslam.cli.simulate import _note_learned_elsewhere
    from lmslam.policy.state import StateBins
    from tests.world.test_registry import two_rooms

    bins = StateBins()
    counts = np.zeros((bins.n_states, 2), dtype=int)
    counts[bins.index_features(np.array([90.0]), np.array([5.0]), np.array([np.inf]),
                               np.array([int(Place.ROOM)]))] = [30, 10]  # fmt: skip
    learned = {"sim": {"markers": 5}}
    policy = SoftmaxPolicy(bins, counts=counts, metadata={"config": {"episode": learned}})
    environment = load_environment(str(two_rooms(tmp_path)))
    assert set(environment.place_classes) == set(Place)
    _note_learned_elsewhere(policy, learned, environment)
    assert "never decided at doorway while it learned; " in capsys.readouterr().err
    assert main(["simulate", str(tmp_path / "two.yaml"), "--policy", "doorway", "--set",
                 'policy.places=["junction"]', "--runs", "1", *SHORT]) == 0  # fmt: skip
    assert "discerns only room, doorway, so a policy that drops at junction never drops" in (
        capsys.readouterr().err
    )


def test_simulate_runs_ten_episodes_and_evaluate_a_hundred_from_root_seed_zero_by_default() -> None:
    from lmslam.cli import build_parser

    args = build_parser().parse_args(["simulate", "manhattan"])
    assert args.runs == 10 and args.seed == 0 and args.policy == "never" and args.workers is None
    args = build_parser().parse_args(["evaluate", "--env", "manhattan", "--policy", "never"])
    assert args.runs == 100 and args.seed == 0 and args.workers is None


def test_the_json_names_the_root_seed_and_the_episode_seeds(tmp_path: Path) -> None:
    from lmslam.sim.episode import run_seeds

    out = tmp_path / "sim.json"
    assert main(["simulate", "manhattan", "--runs", "2", "--seed", "4", "--workers", "1", "--json", str(out),
                 *SHORT]) == 0  # fmt: skip
    doc = json.loads(out.read_text())
    assert set(doc) == {"environment", "policy", "seed", "seeds", "config", "runs", "summary"}
    assert doc["seed"] == 4 and doc["seeds"] == run_seeds(4, 2) == [r["seed"] for r in doc["runs"]]


def test_the_summary_averages_metrics_over_the_runs_that_did_not_fail_and_failed_over_all() -> None:
    from lmslam.cli.simulate import summarize

    good = {c: 1.0 for c in COLUMNS} | {"failed": False}
    bad = {c: 100.0 for c in COLUMNS} | {"failed": True}
    summary = summarize([good, bad])
    assert summary["E"]["mean"] == 1.0 and summary["E"]["n"] == 1
    assert summary["failed"]["mean"] == 0.5 and summary["failed"]["n"] == 2


def test_a_partial_file_resumes_only_the_seeds_of_this_run(tmp_path: Path, capsys) -> None:
    """A partial file of the same config with another --seed or --runs gives only the seeds asked for."""
    from lmslam.cli.simulate import _finished_runs

    partial = tmp_path / "x.json.partial"
    partial.write_text("".join(json.dumps({"key": "k", "row": {"seed": s}}) + "\n" for s in (1, 9)))
    assert _finished_runs(partial, "k", [1, 2]) == {1: {"seed": 1}}
    assert "1 of the 2 runs resumed from" in capsys.readouterr().err


def test_the_json_and_the_figure_go_into_folders_made_for_them(tmp_path: Path) -> None:
    out, png = tmp_path / "a" / "b" / "runs.json", tmp_path / "c" / "d" / "episode.png"
    argv = ["simulate", "manhattan", "--runs", "1", "--json", str(out), "--plot", str(png), *SHORT]
    assert main(argv) == 0
    assert json.loads(out.read_text())["seeds"] and png.read_bytes().startswith(b"\x89PNG")


class ClosedPipe(io.StringIO):
    """stdout after `| head` has exited: every write fails."""

    def __init__(self, sink: io.BufferedWriter) -> None:
        super().__init__()
        self.sink = sink

    def write(self, text: str) -> int:
        raise BrokenPipeError

    def fileno(self) -> int:
        return self.sink.fileno()  # what the CLI points at /dev/null then


@pytest.mark.parametrize("command", [
    ["simulate", "manhattan", "--runs", "1", "--workers", "1", *SHORT],
    ["world", "describe", "manhattan-2"],
])  # fmt: skip
def test_a_reader_of_stdout_that_went_away_costs_the_printout_not_the_json(
    command: list[str], tmp_path: Path, monkeypatch
) -> None:
    out = tmp_path / "out.json"
    with (tmp_path / "stdout").open("wb") as sink:
        monkeypatch.setattr("sys.stdout", ClosedPipe(sink))
        assert main([*command, "--json", str(out)]) == 1  # as a command stopped by the broken pipe was
    assert json.loads(out.read_text()) and not Path(f"{out}.partial").exists()


def test_each_run_says_where_its_markers_went_and_the_summary_has_the_ate(tmp_path: Path) -> None:
    out = tmp_path / "runs.json"
    argv = ["simulate", "manhattan", "--policy", "doorway", "--set", 'policy.places=["junction"]',
            "--runs", "2", "--workers", "1", "--json", str(out), *SHORT]  # fmt: skip
    assert main(argv) == 0
    doc = json.loads(out.read_text())
    for run in doc["runs"]:
        drops = {k: v for k, v in run.items() if k.startswith("drops_")}
        assert sum(drops.values()) == drops["drops_junction"] == run["markers_dropped"] > 0
        assert run["decisions_junction"] >= run["drops_junction"] and run["decisions_corridor"] > 0
    assert doc["summary"]["ate"]["n"] == 2 and doc["summary"]["ate"]["mean"] > 0


def test_runs_that_all_fail_end_with_an_error_after_their_json(tmp_path, capsys):
    """Exit 0 let a script take the summary's NaN for a result."""
    out = tmp_path / "runs.json"
    args = ["evaluate", "--env", "manhattan", "--policy", "never", "--runs", "2", "--workers", "1",
            "--association", "tests.plugin_examples:breaks_down", "--json", str(out), *SHORT]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    met = ("method 'tests.plugin_examples:breaks_down' raised NotACovariance: C must be positive "
           "semi-definite (at tests/plugin_examples.py:84)")  # where the method met the broken estimate
    assert err == [f"lmslam: error: all 2 runs failed (the first: SlamFailure: front end at pose 1: {met})"]
    assert [r["failed"] for r in json.loads(out.read_text())["runs"]] == [True, True]
    capsys.readouterr()
    consistency = ["consistency", "manhattan", "--runs", "2", "--workers", "1", "--association",
                   "tests.plugin_examples:breaks_down", *SHORT]  # fmt: skip
    assert main(consistency) == 2  # it was 1, with no error line
    err = capsys.readouterr().err.strip()
    assert err == f"lmslam: error: all 2 runs failed (the first: seed 2968811710: front end at pose 1: {met})"


@pytest.mark.parametrize("command", [["simulate", "manhattan"], ["consistency", "manhattan"]])
def test_more_runs_than_one_root_seed_gives_are_one_error(capsys, command):
    """--runs 1e20 was numpy's traceback (SeedSequence: maximum allowed dimension exceeded)."""
    assert main([*command, "--runs", "99999999999999999999"]) == 2
    assert capsys.readouterr().err.strip() == ("lmslam: error: option '--runs': must be in 1..1000000, got "
                                               "99999999999999999999")  # fmt: skip

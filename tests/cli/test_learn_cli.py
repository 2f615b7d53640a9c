import csv
import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lmslam.cli import main
from lmslam.config import load
from lmslam.errors import LmslamWarning
from lmslam.learn.config import LearnConfig
from lmslam.policy.tabular import SoftmaxPolicy
from lmslam.world import registry as reg

# A learning run of the synthetic problem: a few hundred episodes, two or three critic generations.
CONFIG = """\
environments = ["synthetic"]
episodes = 2000
tolerance = 1.0
min_count = 10
min_fraction = 0.05
patience = 1

[policy]
tau = 0.5
prior_drop = 0.5

[policy.bins]
battery_edges = []
markers_edges = [2.0]
distance_edges = [4.0]

[synthetic]
decisions = 20
markers = 2
noise = 0.5
delay_s = {delay}
"""


def write_config(tmp_path: Path, delay: float = 0.0) -> Path:
    path = tmp_path / "learn.toml"
    path.write_text(CONFIG.format(delay=delay))
    return path


def log_without_wall(path: Path) -> list[list[str]]:
    with path.open() as fh:
        rows = list(csv.reader(fh))
    wall = rows[0].index("wall_s")
    return [r[:wall] + r[wall + 1 :] for r in rows]


def test_learn_writes_its_outputs(tmp_path, capsys):
    cfg = write_config(tmp_path)
    out = tmp_path / "run"
    assert main(["learn", "--config", str(cfg), "--out", str(out), "--workers", "1", "--batch", "64",
                 "--quiet"]) == 0  # fmt: skip
    names = ("policy.json", "checkpoint", "log.csv", "learning_curve.png", "config.toml", "versions.json")
    for name in names:
        assert (out / name).is_file(), name
    policy = SoftmaxPolicy.load(out / "policy.json")
    assert policy.metadata["converged"] and policy.metadata["generations"] >= 2
    episodes = policy.metadata["episodes"]
    assert len(log_without_wall(out / "log.csv")) == episodes + 1
    # the resolved config reloads to the config of the run
    assert load(LearnConfig, out / "config.toml") == load(LearnConfig, cfg)
    printed = capsys.readouterr().out
    assert "policy stable" in printed
    resolved = int(policy.resolved(policy.metadata["config"]["alpha"]).sum())
    assert f"its choice rests on a significant Q difference in {resolved} of the" in printed
    text = (out / "policy.json").read_text()
    assert "wall" not in text and "time" not in text
    # the same command in a new folder writes the same bytes
    out2 = tmp_path / "again"
    main(["learn", "--config", str(cfg), "--out", str(out2), "--workers", "1", "--batch", "7", "--quiet"])
    assert (out2 / "policy.json").read_bytes() == (out / "policy.json").read_bytes()
    # an existing run is not overwritten, and a resume must not change the config
    assert main(["learn", "--config", str(cfg), "--out", str(out), "--quiet"]) == 2
    changed = ["learn", "--config", str(cfg), "--out", str(out), "--resume", "--set", "policy.tau=2.0"]
    assert main([*changed, "--quiet"]) == 2
    assert "tau" in capsys.readouterr().err
    # the plot subcommand draws the policy
    assert main(["policy", "plot", str(out / "policy.json"), "--out", str(tmp_path / "fig4.png")]) == 0
    assert (tmp_path / "fig4.png").stat().st_size > 1000
    # the show subcommand tells which of the states' choices rest on a significant Q difference
    capsys.readouterr()
    shown = tmp_path / "show.json"
    assert main(["policy", "show", str(out / "policy.json"), "--json", str(shown)]) == 0
    doc, text = json.loads(shown.read_text()), capsys.readouterr().out
    assert len(doc["states"]) == int(np.any(np.isfinite(policy.q), axis=1).sum()) > 0
    n_resolved = int(policy.resolved(doc["alpha"]).sum())
    assert sum(r["resolved"] for r in doc["states"]) == n_resolved == doc["history"][-1]["resolved"]
    decided = int((policy.greedy() >= 0).sum())
    assert f"in {n_resolved} of the {decided} states it decides" in text
    assert doc["history"][-1]["decided"] == decided
    assert main(["policy", "show", str(out / "policy.json"), "--alpha", "1.5"]) == 2


def test_learn_with_the_paired_critic_counts_its_twins(tmp_path, capsys):
    out = tmp_path / "paired"
    args = ["learn", "--config", str(write_config(tmp_path)), "--out", str(out), "--set", "critic=paired"]
    assert main([*args, "--workers", "1", "--quiet"]) == 0
    policy = SoftmaxPolicy.load(out / "policy.json")
    meta = policy.metadata
    assert meta["config"]["critic"] == "paired" and meta["converged"]
    assert f"{meta['episodes']} episodes and {meta['twin_episodes']} twins" in capsys.readouterr().out
    assert meta["twin_episodes"] > meta["episodes"]  # a twin per state an episode visits
    assert np.all(policy.q[np.isfinite(policy.q[:, 0]), 0] == 0)  # only drop - keep is estimated
    assert main(["policy", "show", str(out / "policy.json")]) == 0
    assert "Paired critic: the visits are samples of Q(drop) - Q(keep)" in capsys.readouterr().out


def test_sigkill_and_resume_give_the_policy_of_an_uninterrupted_run(tmp_path):
    cfg = write_config(tmp_path, delay=0.004)  # a few seconds of "episodes"
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    args = ["learn", "--config", str(cfg), "--workers", "1", "--batch", "16", "--quiet"]
    assert main([*args, "--out", str(whole)]) == 0
    total = SoftmaxPolicy.load(whole / "policy.json").metadata["episodes"]

    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.Popen([sys.executable, "-m", "lmslam", *args, "--out", str(killed)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)  # fmt: skip
    ckpt = killed / "checkpoint"
    deadline = time.monotonic() + 60
    done = 0
    while time.monotonic() < deadline and proc.poll() is None:
        if ckpt.is_file():
            done = json.loads(ckpt.read_text())["state"]["episode"]
            if done >= total // 3:
                break
        time.sleep(0.02)
    assert proc.poll() is None, f"the run ended before it could be killed: {proc.stderr.read().decode()}"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    proc.stderr.close()
    assert 0 < done < total and not (killed / "policy.json").exists()

    resume = ["learn", "--out", str(killed), "--resume", "--workers", "1", "--batch", "16", "--quiet"]
    assert main(resume) == 0
    assert (killed / "policy.json").read_bytes() == (whole / "policy.json").read_bytes()
    assert log_without_wall(killed / "log.csv") == log_without_wall(whole / "log.csv")


def test_a_run_its_budget_cuts_off_says_which_policy_it_returns(tmp_path, capsys):
    cfg = write_config(tmp_path)
    args = ["learn", "--config", str(cfg), "--workers", "1", "--batch", "16", "--quiet"]
    args += ["--set", "episodes=32"]
    assert main([*args, "--out", str(tmp_path / "actor")]) == 0
    assert "at_budget" not in capsys.readouterr().out
    assert main([*args, "--out", str(tmp_path / "promote"), "--set", "at_budget=promote"]) == 0
    printed = capsys.readouterr().out
    assert "episode budget used up" in printed and "rows make the policy (at_budget = promote)" in printed


def test_resume_with_a_larger_budget_extends_a_run_to_the_uninterrupted_one(tmp_path):
    cfg = write_config(tmp_path)
    whole, short = tmp_path / "whole", tmp_path / "short"
    args = ["learn", "--workers", "1", "--batch", "16", "--quiet"]
    assert main([*args, "--config", str(cfg), "--out", str(whole)]) == 0
    meta = SoftmaxPolicy.load(whole / "policy.json").metadata
    budget, used = meta["config"]["episodes"], meta["episodes"]
    assert main([*args, "--config", str(cfg), "--out", str(short), "--set", f"episodes={used // 2}"]) == 0
    assert SoftmaxPolicy.load(short / "policy.json").metadata["stop_reason"] == "episode budget used up"
    assert main([*args, "--out", str(short), "--resume", "--set", f"episodes={budget}"]) == 0
    assert (short / "policy.json").read_bytes() == (whole / "policy.json").read_bytes()
    assert log_without_wall(short / "log.csv") == log_without_wall(whole / "log.csv")


def test_resume_starts_from_the_checkpointed_config_and_says_where_it_picks_up(tmp_path, capsys):
    """--env or --config given again with --resume change only what they really change (they were laid over
    the defaults, so a run learned with a config file differed in every key the file set)."""
    cfg = write_config(tmp_path)
    out = tmp_path / "run"
    args = ["learn", "--out", str(out), "--workers", "1", "--batch", "16", "--quiet"]
    assert main([*args, "--config", str(cfg), "--set", "episodes=32"]) == 0
    capsys.readouterr()
    assert main([*args, "--resume", "--env", "synthetic", "--set", "episodes=48"]) == 0
    generation = json.loads((out / "checkpoint").read_text())["state"]["generation"]
    err = capsys.readouterr().err
    assert f"lmslam learn: resuming the run in {out} at episode 32 of 48, critic generation " in err
    assert main([*args, "--resume", "--config", str(cfg), "--set", "episodes=48"]) == 0
    assert f"the run in {out} had finished (episode budget used up) at episode 48 of 48, critic generation " \
           f"{generation};" in capsys.readouterr().err  # fmt: skip
    assert main([*args, "--resume", "--env", "manhattan", "--set", "tolerance=2.0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"lmslam: error: config key 'environments': differs from the checkpointed run in "
                   f"{out / 'checkpoint'}: environments ['synthetic'] -> ['manhattan']; tolerance 1.0 -> 2.0 "
                   "(learn anew in another --out)")  # fmt: skip


def test_resuming_a_damaged_checkpoint_is_one_line_naming_it(tmp_path, capsys):
    ckpt = tmp_path / "run" / "checkpoint"
    ckpt.parent.mkdir()
    ckpt.write_text('{"format": "lmslam.checkpoint", "version": 1, "state": {}}')
    assert main(["learn", "--out", str(ckpt.parent), "--resume", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert str(ckpt) in err and "no config table" in err and "\n" not in err


def test_resume_without_a_checkpoint_says_so(tmp_path, capsys):
    assert main(["learn", "--out", str(tmp_path / "nothere"), "--resume", "--quiet"]) == 2
    assert "nothing to resume" in capsys.readouterr().err


@pytest.mark.parametrize("batch", ["0", "-3"])
def test_a_batch_below_one_is_refused(tmp_path, capsys, batch):
    args = ["learn", "--env", "synthetic", "--out", str(tmp_path / "run"), "--batch", batch]
    assert main(args) == 2
    assert f"'--batch': must be >= 1, got {batch}" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_workers_and_scheduler_are_exclusive(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["learn", "--env", "synthetic", "--out", str(tmp_path), "--workers", "2", "--scheduler", "x"])
    assert "not allowed with" in capsys.readouterr().err


def test_learning_on_a_dask_scheduler_matches_one_worker_and_warns_of_threaded_workers(tmp_path):
    from dask.distributed import LocalCluster

    cfg = write_config(tmp_path)
    one, dask = tmp_path / "one", tmp_path / "dask"
    assert main(["learn", "--config", str(cfg), "--out", str(one), "--workers", "1", "--quiet"]) == 0
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0") as cluster:
        args = ["learn", "--config", str(cfg), "--out", str(dask), "--scheduler", cluster.scheduler_address]
        with pytest.warns(LmslamWarning, match=r"run 2 threads each.*--nthreads 1") as caught:
            assert main([*args, "--quiet"]) == 0
    w = caught[0]  # the command prints it as one line, like its errors
    line = warnings.formatwarning(w.message, w.category, w.filename, w.lineno)
    assert line == f"lmslam: warning: {w.message}\n"
    assert (dask / "policy.json").read_bytes() == (one / "policy.json").read_bytes()


def test_evaluate_runs_a_learned_policy_file_like_simulate(tmp_path, capsys):
    from lmslam.policy.config import PolicyConfig

    path = tmp_path / "policy.json"
    SoftmaxPolicy.uniform(PolicyConfig(prior_drop=1.0)).save(path)  # drops at the first decisions
    out = tmp_path / "eval.json"
    short = ["--runs", "2", "--seed", "3", "--set", "sim.battery.capacity_m=8.0", "--quiet"]
    assert main(["evaluate", "--env", "manhattan", "--policy", str(path), *short, "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["policy"] == str(path) and len(doc["runs"]) == 2
    assert all(r["markers_dropped"] == 5 for r in doc["runs"])
    assert "E" in capsys.readouterr().out
    # the same seeds through simulate give the same runs, with a registered baseline
    assert main(["evaluate", "--env", "manhattan", "--policy", "always", *short, "--json", str(out)]) == 0
    always = json.loads(out.read_text())
    assert [r["E"] for r in always["runs"]] == [r["E"] for r in doc["runs"]]
    path.write_text("{broken")
    assert main(["evaluate", "--env", "manhattan", "--policy", str(path), *short]) == 2
    assert str(path) in capsys.readouterr().err


def test_command_line_overrides_resolve_into_the_config(tmp_path):
    import argparse

    from lmslam.cli.learn import resolve_config

    args = argparse.Namespace(env="intel-a, fr079-b", config=write_config(tmp_path), sensor_range=0.5,
                              set=["tolerance=0.25", "policy.bins.distance_edges=[1.0, 2.0]"])  # fmt: skip
    config = resolve_config(args)
    assert config.environments == ("intel-a", "fr079-b")
    assert config.episode.sim.detector.radius == 0.5
    assert config.tolerance == 0.25 and config.policy.bins.distance_edges == (1.0, 2.0)
    assert config.min_count == 10  # from the file


def test_policy_show_says_which_episodes_the_history_leaves_out(tmp_path, capsys):
    out = tmp_path / "short"
    args = ["learn", "--config", str(write_config(tmp_path)), "--out", str(out), "--set", "episodes=300"]
    assert main([*args, "--workers", "1", "--quiet"]) == 0
    meta = SoftmaxPolicy.load(out / "policy.json").metadata
    ended = meta["history"][-1]["ended_at"]
    assert meta["stop_reason"] == "episode budget used up" and ended < meta["episodes"] == 300
    capsys.readouterr()
    assert main(["policy", "show", str(out / "policy.json")]) == 0
    text = capsys.readouterr().out
    assert f"Episodes {ended + 1} to 300 went to a critic that had not converged" in text
    assert text.rstrip().endswith("the policy is the actor before it.")
    for extra, made in ((["--set", "episodes=20"], "the prior (no critic converged)"),
                        (["--set", "episodes=20", "--set", "at_budget=promote"],
                         "what that critic's converged rows make (at_budget = promote)")):  # fmt: skip
        folder = tmp_path / made.split()[-1].strip(")")
        assert main(["learn", "--config", str(write_config(tmp_path)), "--out", str(folder), *extra,
                     "--workers", "1", "--quiet"]) == 0  # fmt: skip
        capsys.readouterr()
        assert main(["policy", "show", str(folder / "policy.json")]) == 0
        text = capsys.readouterr().out
        assert f"Episodes 1 to 20 went to a critic that had not converged when learning stopped (episode " \
            f"budget used up); the policy is {made}." in text  # fmt: skip


def test_resuming_after_the_map_changed_is_refused(tmp_path, capsys):
    yaml = hall(tmp_path)
    img = np.asarray(Image.open(tmp_path / "hall.pgm")).copy()
    out = tmp_path / "run"
    args = ["learn", "--out", str(out), "--workers", "1", "--batch", "2", "--quiet"]
    assert main([*args, "--env", str(yaml), "--set", "episodes=2",
                 "--set", "episode.sim.battery.capacity_m=10"]) == 0  # fmt: skip
    img[20:40, 50:60] = 0  # a pillar in the hall: other episodes, which the checkpoint's must not mix with
    Image.fromarray(img).save(tmp_path / "hall.pgm")
    reg._cached.cache_clear()
    capsys.readouterr()
    assert main([*args, "--resume", "--set", "episodes=4"]) == 2
    err = capsys.readouterr().err
    assert "hall.yaml (world seed 0, default features) changed since the runs in" in err
    assert "learn anew in another --out" in err and len(err.strip().splitlines()) == 1


def hall(folder: Path) -> Path:
    """A 12 x 6 m hall as a map_server YAML and PGM in ``folder``."""
    img = np.full((60, 120), 254, dtype=np.uint8)
    img[[0, -1], :] = img[:, [0, -1]] = 0
    Image.fromarray(img).save(folder / "hall.pgm")
    yaml = folder / "hall.yaml"
    yaml.write_text("image: hall.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                    "occupied_thresh: 0.65\nfree_thresh: 0.196\n")  # fmt: skip
    return yaml


def test_a_run_on_a_map_given_by_a_relative_path_resumes_from_another_folder(tmp_path, monkeypatch):
    hall(tmp_path)
    out = tmp_path / "run"
    args = ["learn", "--out", str(out), "--workers", "1", "--batch", "2", "--quiet"]
    monkeypatch.chdir(tmp_path)
    assert main([*args, "--env", "hall.yaml", "--set", "episodes=2",
                 "--set", "episode.sim.battery.capacity_m=10"]) == 0  # fmt: skip
    assert load(LearnConfig, out / "config.toml").environments == (str(tmp_path.resolve() / "hall.yaml"),)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert main([*args, "--resume", "--set", "episodes=4"]) == 0
    assert json.loads((out / "policy.json").read_text())["metadata"]["episodes"] == 4


def test_resume_with_a_sensor_range_checks_it_against_the_checkpointed_run(tmp_path, capsys):
    """As --env and --set do: another range differs from the run, its own resumes it. (In manhattan: the
    synthetic problem has no sensor, and refuses a range.)"""
    out = tmp_path / "run"
    args = ["learn", "--out", str(out), "--workers", "1", "--batch", "2", "--quiet"]
    assert main([*args, "--env", "manhattan", "--set", "episodes=2",
                 "--set", "episode.sim.battery.capacity_m=10"]) == 0  # fmt: skip
    capsys.readouterr()
    assert main([*args, "--resume", "--sensor-range", "3"]) == 2
    err = capsys.readouterr().err
    assert "'episode.sim.detector.radius': differs from the checkpointed run in" in err and str(out) in err
    assert "episode.sim.detector.radius 2.0 -> 3.0 (learn anew" in err
    assert main([*args, "--resume", "--sensor-range", "2", "--set", "episodes=4"]) == 0
    assert SoftmaxPolicy.load(out / "policy.json").metadata["episodes"] == 4


def test_a_sensor_range_for_the_synthetic_problem_is_refused(tmp_path, capsys):
    """It has no sensor: the range was ignored without a word."""
    out, config = tmp_path / "run", str(write_config(tmp_path))
    assert main(["learn", "--config", config, "--out", str(out), "--sensor-range", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("lmslam: error: option '--sensor-range': 'synthetic' has no sensor (its settings are "
                   "[synthetic])")  # fmt: skip
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(("name", "damage", "why"), [
    ("checkpoint", bytes(range(128, 256)) * 4, "checkpoint:1: damaged checkpoint, not UTF-8 text"),
    ("log.csv", b"\xff\xfe" * 50 + b"\n", "log.csv:1: damaged learning log, not UTF-8 text"),
])  # fmt: skip
def test_resuming_a_binary_checkpoint_or_log_is_one_line_naming_it(tmp_path, capsys, name, damage, why):
    out = tmp_path / "run"
    args = ["learn", "--out", str(out), "--workers", "1", "--batch", "16", "--quiet"]
    assert main([*args, "--config", str(write_config(tmp_path)), "--set", "episodes=16"]) == 0
    (out / name).write_bytes(damage)
    capsys.readouterr()
    assert main([*args, "--resume", "--set", "episodes=32"]) == 2
    err = capsys.readouterr().err.strip()
    assert why in err and str(out / name) in err and "\n" not in err


def test_a_bad_value_in_the_checkpointed_config_is_blamed_on_the_checkpoint(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["learn", "--out", str(out), "--workers", "1", "--batch", "16", "--quiet"]
    assert main([*args, "--config", str(write_config(tmp_path)), "--set", "episodes=16"]) == 0
    data = json.loads((out / "checkpoint").read_text())
    data["config"]["alpha"] = 7  # hand-edited: the command line sets no alpha
    (out / "checkpoint").write_text(json.dumps(data))
    capsys.readouterr()
    assert main([*args, "--resume", "--set", "episodes=32"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"lmslam: error: {out / 'checkpoint'}: the checkpointed config: config key 'alpha': "
                   "must be in (0, 1), got 7.0")  # fmt: skip


def test_resuming_with_a_damaged_record_of_the_environments_is_one_line_naming_it(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["learn", "--out", str(out), "--workers", "1", "--batch", "2", "--quiet"]
    assert main([*args, "--env", "manhattan", "--set", "episodes=2",
                 "--set", "episode.sim.battery.capacity_m=10"]) == 0  # fmt: skip
    (out / "environments.json").write_text('{"manhattan": ')
    capsys.readouterr()
    assert main([*args, "--resume", "--set", "episodes=4"]) == 2
    err = capsys.readouterr().err.strip()
    assert f"{out / 'environments.json'}:1: damaged record of the environments, not valid JSON" in err
    assert "learn anew in another --out" in err and "\n" not in err


def test_env_names_are_trimmed_and_empty_ones_dropped() -> None:
    import argparse

    from lmslam.cli.learn import _overrides

    args = argparse.Namespace(env=" manhattan,,fr101, ", sensor_range=None, set=[])
    assert _overrides(args) == {"environments": ["manhattan", "fr101"]}


@pytest.mark.parametrize("env", ["", " , "])
def test_an_env_naming_nothing_is_refused_not_left_to_the_config(tmp_path, capsys, env) -> None:
    config = tmp_path / "learn.toml"
    config.write_text(CONFIG)
    assert main(["learn", "--config", str(config), "--env", env, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"lmslam: error: option '--env': names no environment, got {env!r}"
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("setting", "key", "line"),
    [
        ("[episode.sim.navigation]\nrobot_radius = 3.0\n", "episode.sim.navigation.robot_radius", 4),
        ('environments = ["manhattan-2"]\nn_features = 5000\n', "n_features", 4),
    ],
)
def test_a_setting_the_world_or_a_route_refuses_names_its_file_and_line(tmp_path, capsys, setting, key,
                                                                         line) -> None:
    """Found when the world is built or the first episodes planned, after the config loaded: a route the map
    refuses failed every episode and was told as 'all of the first 4 episodes failed; the first:
    ConfigError: ...' naming neither the key in full nor the file; a feature count the world cannot hold was
    'features.count', no key of the learning config."""
    config = tmp_path / "learn.toml"
    config.write_text(f"# a tiny run\nepisodes = 8\n{setting}")
    assert main(["learn", "--config", str(config), "--out", str(tmp_path / "o"), "--workers", "1",
                 "--quiet"]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"lmslam: error: config key '{key}': ")
    assert err[0].endswith(f" ({config}:{line})")


def test_the_files_learn_writes_are_those_its_module_docstring_lists(tmp_path):
    """The docstring is what a reader of ``lmslam learn`` has for the layout of ``--out``."""
    import re

    import lmslam.cli.learn as cli

    out = tmp_path / "run"
    short = ["--env", "manhattan", "--set", "episodes=2", "--set", "episode.sim.battery.capacity_m=10"]
    assert main(["learn", "--out", str(out), "--workers", "1", "--batch", "2", "--quiet", *short]) == 0
    listed = set(re.findall(r"``([\w.]+)``", cli.__doc__ or "")) - {"--out", "--resume"}
    written = {p.name for p in out.iterdir() if not p.name.startswith(".")}  # .lock: a run's, not an output
    assert written == listed

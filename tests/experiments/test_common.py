import csv
import json
from pathlib import Path

import pytest

from experiments.common.cli import parse_args
from experiments.common.learning import finished_run, learn, learn_folder
from experiments.run_all import parse_args as run_all_args
from lmslam.errors import ConfigError
from lmslam.learn.executors import SerialExecutor
from tests.experiments.helpers import estimate_error
from tests.learn.helpers import small_config, small_runner


def test_quick_runs_default_to_their_own_results_folder() -> None:
    """A quick run must never add its runs to a full run's journal (the seeds overlap)."""
    assert parse_args("manhattan", "t", []).out == Path("results/manhattan")
    assert parse_args("manhattan", "t", ["--quick"]).out == Path("results/quick/manhattan")
    assert parse_args("manhattan", "t", ["--quick", "--out", "x"]).out == Path("x")
    assert run_all_args([]).out == Path("results")
    assert run_all_args(["--quick"]).out == Path("results/quick")


@pytest.mark.parametrize(
    ("module", "setting"),
    [("manhattan", "environment=nowhere"), ("marker_benefit", 'headroom.environments_real=["nowhere"]'),
     ("sensor_range", "environment_procedural=nowhere"), ("real_robot", "environment_real=nowhere"),
     ("crossval", 'environments_real=["fr101", "nowhere"]'),
     ("aliasing", 'environments=["nowhere"]')],  # fmt: skip
)
def test_an_unknown_environment_is_refused_by_the_estimate_naming_its_key(tmp_path, capsys, module, setting):
    """The estimate passed it and a run stopped only when it loaded the world, naming no key."""
    err = estimate_error(module, tmp_path, capsys, setting)
    key = setting.split("=")[0]
    assert err.startswith(f"python -m experiments.{module}: error: config key '{key}': ")
    assert "unknown environment 'nowhere'" in err and "\n" not in err


@pytest.mark.parametrize("module", ["manhattan", "place_recognition", "real_robot"])
def test_a_negative_feature_count_is_refused_by_the_estimate(tmp_path, capsys, module) -> None:
    """The sweeps' estimates passed it; the others' named it only when planning the learning run."""
    err = estimate_error(module, tmp_path, capsys, "n_features=-1")
    assert err == (f"python -m experiments.{module}: error: config key 'n_features': must be >= 0 (0: the "
                   "environment's default), got -1")  # fmt: skip


@pytest.mark.parametrize(
    "setting", ["timing.episode_s=-1", "timing.episode_s=nan", "timing.variant_factor=0",
                "timing.parallel_slowdown=0", "timing.twins_per_episode=-1"],  # fmt: skip
)
def test_a_timing_that_is_no_duration_names_its_key(tmp_path, setting) -> None:
    """A negative episode time estimated '0 s'."""
    from experiments.manhattan import Manhattan

    key = setting.split("=")[0]
    with pytest.raises(ConfigError, match=f"'{key}': must be a finite number >=? 0"):
        Manhattan(parse_args("manhattan", "t", ["--out", str(tmp_path), "--estimate", "--set", setting]))


@pytest.mark.parametrize(("setting", "said"), [
    ("evaluation.runs=99999999999999999999", "config key 'evaluation.runs': must be in 1..1000000, got "),
    ("replication.runs=99999999999999999999", ""),  # run_seeds' own limit
])  # fmt: skip
def test_more_runs_than_one_root_seed_gives_are_one_error(tmp_path, capsys, setting, said) -> None:
    err = estimate_error("manhattan", tmp_path, capsys, setting)  # was numpy's traceback
    assert err.startswith(f"python -m experiments.manhattan: error: {said}") and "\n" not in err
    assert "99999999999999999999" in err and "1000000" in err


def test_an_out_that_is_a_file_is_one_line_naming_the_option(tmp_path, capsys) -> None:
    from experiments.common.experiment import main
    from experiments.manhattan import Manhattan
    from experiments.run_all import main as run_all

    file = tmp_path / "manhattan"
    file.write_text("")
    assert main(Manhattan, ["--out", str(file), "--quick"]) == 2  # was [Errno 17] File exists
    err = capsys.readouterr().err.strip()
    assert err == f"python -m experiments.manhattan: error: option '--out': {file} is a file"
    assert run_all(["--out", str(tmp_path), "--quick", "--only", "manhattan"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"python -m experiments.run_all: error: option '--out': {file} is a file"
    assert main(Manhattan, ["--out", str(file), "--estimate"]) == 0  # writes nothing


@pytest.mark.parametrize(
    ("swap", "key"),
    [
        (("runs = 100              # per approach", "runs = -4 #"), "'evaluation.runs'"),
        (("[quick.evaluation]\nruns = 12", "[quick.evaluation]\nruns = -2"), "'quick.evaluation.runs'"),
    ],
)
def test_a_quick_run_checks_the_full_config_and_names_its_own_table(tmp_path: Path, swap, key) -> None:
    """A bad value that [quick] replaces is found by the quick run, not hours into the full one."""
    from experiments.common.cli import CONFIG_DIR, load_config
    from experiments.manhattan import ManhattanConfig

    text = (CONFIG_DIR / "manhattan.toml").read_text()
    assert text.count(swap[0]) == 1
    path = tmp_path / "m.toml"
    path.write_text(text.replace(*swap))
    with pytest.raises(ConfigError, match=key):
        load_config(ManhattanConfig, parse_args("manhattan", "t", ["--quick", "--config", str(path)]))
    argv = ["--quick", "--set", "evaluation.runs=20"]  # valid with the quick table's 12 robust runs only
    assert load_config(ManhattanConfig, parse_args("manhattan", "t", argv)).evaluation.runs == 20


def test_a_larger_budget_continues_the_learning_run_and_a_smaller_one_is_refused(tmp_path: Path) -> None:
    short, long = small_config(episodes=30), small_config(episodes=60)
    folder = learn_folder(tmp_path, "t", short)
    assert folder == learn_folder(tmp_path, "t", long)  # the budget does not name the run
    assert folder != learn_folder(tmp_path, "t", small_config(tolerance=2.0))
    first = learn(folder, short, SerialExecutor(), 1, small_runner(), quiet=True)
    assert first.episodes == 30 and finished_run(folder / "policy.json", short)
    assert first.summary()["folder"] == f"learn/{folder.name}"  # not where tmp_path happens to be
    assert not finished_run(folder / "policy.json", long)
    second = learn(folder, long, SerialExecutor(), 1, small_runner(), quiet=True)
    assert second.episodes == 60 and second.stop_reason == "episode budget used up"
    # what the critic the budget cut off had found is kept in the summary and said in the phrase
    from lmslam.learn.checkpoint import load_checkpoint
    from lmslam.learn.critic import Critic

    cut = second.summary()["open_critic"]
    stored = Critic.from_json(load_checkpoint(folder / "checkpoint")["state"]["critic"])
    assert stored.episodes_ > 0 and tuple(cut.values()) == stored.preferences(long.alpha)
    assert f"keeping in {cut['keep']} of the {cut['compared']} states it compared" in second.phrase()
    with pytest.raises(ConfigError, match="learn.episodes"):
        finished_run(folder / "policy.json", short)
    # what the cut-off run returns does not name it: switching resumes it and returns at once
    promote = small_config(episodes=60, at_budget="promote")
    assert learn_folder(tmp_path, "t", promote) == folder
    assert not finished_run(folder / "policy.json", promote)
    third = learn(folder, promote, SerialExecutor(), 1, small_runner(), quiet=True)
    assert third.episodes == 60 and third.summary()["promoted_at_budget"]
    assert "at_budget = promote" in third.phrase()
    assert finished_run(folder / "policy.json", promote) and not finished_run(folder / "policy.json", long)


def test_a_paired_critics_learning_counts_and_estimates_its_twins(tmp_path: Path) -> None:
    from experiments.manhattan import Manhattan
    from lmslam.learn import ActorCritic

    exp = Manhattan(parse_args("manhattan", "t", ["--out", str(tmp_path / "exp"), "--quiet"]))
    config = small_config(critic="paired", episodes=40)
    folder = learn_folder(tmp_path, "t", config)
    fresh = exp.estimate_learning(folder, config, 1.0)
    assert fresh.learn_episodes == 40 and "twins" in fresh.notes[0]
    counted = exp.estimate_learning(folder, config, 1.0, twins_per_episode=14.0)  # timing.twins_per_episode
    assert counted.learn_episodes == 40 * 15 and not counted.notes
    part = ActorCritic(config, small_runner())
    part.learn_batch(SerialExecutor(), 10)
    folder.mkdir(parents=True)
    part.save(folder / "checkpoint", folder / "log.csv")
    rate = part.state.twins / part.state.episode
    assert rate > 1 and exp.estimate_learning(folder, config, 1.0).learn_episodes == round(30 * (1 + rate))
    assert exp.estimate_learning(folder, config, 1.0, 99.0).learn_episodes == round(30 * (1 + rate))  # own
    learned = learn(folder, config, SerialExecutor(), 1, small_runner(), quiet=True)
    assert learned.twin_episodes == learned.summary()["twin_episodes"] > learned.episodes == 40
    assert f"40 episodes and {learned.twin_episodes} twins" in learned.phrase()
    assert "twin_episodes" not in learn(tmp_path / "mc", small_config(episodes=20), SerialExecutor(), 1,
                                        small_runner(), quiet=True).summary()  # fmt: skip


def test_the_estimate_uses_the_mean_episode_time_of_the_finished_runs(tmp_path: Path) -> None:
    """The estimate is a sum over runs, so it needs their mean time; the config's default stands in until
    three runs of the environment have finished."""
    from experiments.common.settings import Timing
    from experiments.manhattan import Manhattan

    exp = Manhattan(parse_args("manhattan", "t", ["--out", str(tmp_path), "--quiet", "--workers", "1"]))
    timing = Timing(episode_s=0.3)
    assert exp.episode_seconds(timing, "manhattan") == 0.3
    key = {"approach": "never", "environment": "manhattan", "association": "nn", "fingerprint": "f"}
    for seed, wall in enumerate([1.0, 1.0, 4.0]):
        exp.journal.append({**key, "seed": seed, "wall_s": wall})
    assert exp.episode_seconds(timing, "manhattan") == pytest.approx(2.0)  # the median would say 1.0
    assert exp.episode_seconds(timing, "fr101") == 0.3


def test_the_default_episode_time_is_slowed_by_the_pool_the_journals_mean_is_not(tmp_path: Path) -> None:
    """timing.episode_s is one worker's alone; runs in the journal were timed in their pool's workers."""
    from experiments.common.settings import Timing
    from experiments.manhattan import Manhattan

    exp = Manhattan(parse_args("manhattan", "t", ["--out", str(tmp_path), "--quiet", "--workers", "2"]))
    exp.cores = 2
    timing = Timing(episode_s=0.3, parallel_slowdown=1.5)
    assert exp.episode_seconds(timing) == pytest.approx(0.45)
    assert exp.episode_seconds(timing, share=0.5) == pytest.approx(0.225)
    exp.workers = 1
    assert exp.episode_seconds(timing) == pytest.approx(0.3)
    key = {"approach": "never", "environment": "manhattan", "association": "nn", "fingerprint": "f"}
    for seed in range(3):
        exp.journal.append({**key, "seed": seed, "wall_s": 0.6})
    exp.workers = 2
    assert exp.episode_seconds(timing) == pytest.approx(0.6)


@pytest.mark.parametrize(
    ("workers", "cores", "slowdown"),
    [(1, 2, 1.0), (2, 2, 1.3), (4, 2, 2.6), (2, 16, 1.02), (16, 16, 1.3), (1, 1, 1.0), (3, 1, 3.0)],
)
def test_the_pool_slowdown_grows_with_the_busy_cores_and_workers_beyond_them_take_turns(
    workers: int, cores: int, slowdown: float
) -> None:
    """Every core busy: the measured 1.3 here; one worker: none; twice the cores: each episode waits half the
    time, and the estimate, which divides by the workers, then says what the cores can do."""
    from experiments.common.experiment import pool_slowdown

    assert pool_slowdown(workers, cores, 1.3) == pytest.approx(slowdown)


def test_a_paired_critics_episodes_count_their_twins_at_the_best_rate_known() -> None:
    from experiments.common.experiment import simulated_episodes

    assert simulated_episodes(10, 0, 0, 13.5) == 145  # before its first checkpoint: the config's rate
    assert simulated_episodes(10, 5, 20, 13.5) == 50  # then its own: 4 twins per episode so far
    assert simulated_episodes(0, 5, 20, 13.5) == 0
    assert simulated_episodes(10, 0, 0, 0.0) is None  # neither known: the estimate says it leaves them out


def test_the_quick_fig3_estimate_counts_the_paired_critics_twins_from_its_config(tmp_path: Path) -> None:
    """They were a note only until its first checkpoint: 8 budget episodes of some 14 simulated each."""
    from experiments.manhattan import Manhattan

    exp = Manhattan(parse_args("manhattan", "t", ["--quick", "--estimate", "--out", str(tmp_path / "m")]))
    c = exp.config
    assert c.timing.twins_per_episode > 1
    plan = exp.plan()
    paired = round(c.paired_critic.episodes * (1 + c.timing.twins_per_episode))
    assert plan.learn_episodes == c.learn.episodes + paired and not plan.notes


def test_estimate_prints_the_plan_and_runs_nothing(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from experiments.common.experiment import main
    from experiments.manhattan import Manhattan

    assert main(Manhattan, ["--estimate", "--out", str(tmp_path / "m"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "[manhattan] full run" in out and "with the learning budgets used up" in out
    # 7 x (100 + 100 replicated + 100 robust back end) NN + 7 x 50 JCBB, and the rule search: 12 rules and
    # Equidistant on 60 training seeds, the best rule on the 100 evaluation and 100 replication seeds, and
    # the paired critic's policy on those 200 too; learning: 4000 episodes, and the paired critic's 300 with
    # their twins (timing.twins_per_episode = 14)
    assert "3630 of 3630 evaluation runs to do" in out and "(8500 episodes;" in out
    assert not (tmp_path / "m" / "runs.csv").exists() and not (tmp_path / "m" / "learn").exists()


def test_bad_input_found_while_planning_skips_that_experiment_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from experiments.common.experiment import run_experiments
    from experiments.manhattan import Manhattan

    args = ["--out", str(tmp_path / "m"), "--set", "n_features=100000"]  # more than the world holds
    bad = Manhattan(parse_args("manhattan", "", args))
    good = Manhattan(parse_args("manhattan", "", ["--out", str(tmp_path / "g")]))
    assert run_experiments([bad, good], 1, estimate_only=True) == 2
    out, err = capsys.readouterr()
    assert "[manhattan] failed: config key 'n_features': cannot place 100000 features" in err
    assert "Traceback" not in err and out.count("[manhattan] full run") == 1 and "[all] estimate" in out


def test_the_estimate_counts_the_chosen_rules_runs_once_it_is_known() -> None:
    from types import SimpleNamespace

    from experiments.common.evaluation import chosen_rule_tasks

    a = [SimpleNamespace(key={"r": "a", "s": s}) for s in (1, 2)]
    b = [SimpleNamespace(key={"r": "b", "s": 1})]
    journal = [{"r": "b", "s": 1}]  # b's runs are done: b was chosen
    assert chosen_rule_tasks([a, b], journal) == b  # type: ignore[arg-type]
    assert chosen_rule_tasks([a, b], []) == a  # type: ignore[arg-type]  # not chosen yet: any rule's
    assert chosen_rule_tasks([], []) == []  # type: ignore[arg-type]


def test_a_driver_of_ones_own_runs_resumes_and_writes_its_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The recipe for a new experiment in docs/usage.md: an Experiment subclass with a config dataclass,
    plan() and run() on the shared tasks, journal and tables, run through main() with its own TOML."""
    import dataclasses
    from typing import Any

    from experiments.common.evaluation import episode_tasks, make_approach
    from experiments.common.experiment import Experiment, Plan, main
    from experiments.common.runs import METRICS, evaluate
    from experiments.common.settings import Evaluation
    from experiments.common.tables import results_sections
    from lmslam.results import summarize_runs
    from lmslam.sim.episode import EpisodeConfig

    @dataclasses.dataclass(frozen=True)
    class MineConfig:
        environment: str = "manhattan"
        episode: EpisodeConfig = dataclasses.field(default_factory=EpisodeConfig)
        evaluation: Evaluation = dataclasses.field(default_factory=Evaluation)

    class Mine(Experiment):
        name, title, config_cls = "mine", "Mine", MineConfig

        def _tasks(self) -> list[Any]:
            c = self.config
            policies = {a: make_approach(a, c.environment, None) for a in c.evaluation.approaches}
            return episode_tasks({}, c.environment, 0, 0, policies, c.episode, c.evaluation)

        def plan(self) -> Plan:
            return self.estimate_tasks(self._tasks(), 0.1)

        def run(self, executor: Any) -> None:
            rows = evaluate(self._tasks(), self.journal, executor, "mine", quiet=True)
            summary = summarize_runs(rows, ["association"], METRICS)
            text = "\n".join(results_sections(summary, self.config.evaluation, rows))
            self.write_outputs(rows, ["association"], text, {})

    config = tmp_path / "mine.toml"
    config.write_text(
        '[episode.sim.battery]\ncapacity_m = 12.0\n[evaluation]\nruns = 2\napproaches = ["always", "never"]\n'
        'associations = ["nn"]\n'
    )
    out = tmp_path / "out"
    argv = ["--config", str(config), "--out", str(out), "--workers", "1", "--quiet"]
    assert main(Mine, argv) == 0
    table = (out / "table.md").read_text()
    assert "| Always |" in table and "| Never |" in table and "runs (failed)" in table
    journal = (out / "runs.csv").read_text()
    assert journal.count("\n") == 1 + 4  # header, 2 approaches x 2 seeds
    assert main(Mine, argv) == 0  # resumed: every run is in the journal, nothing runs again
    assert (out / "runs.csv").read_text() == journal
    config.write_text(config.read_text().replace("capacity_m = 12.0", "capacity_m = 10.0"))
    assert main(Mine, argv) == 0  # a changed config: new runs beside the superseded ones
    with (out / "runs.csv").open() as fh:
        runs = list(csv.DictReader(fh))
    used = json.loads((out / "meta.json").read_text())["runs_used"]
    assert len(runs) == 8 and used["rows"] == 4
    assert used["fingerprints"] == sorted({r["fingerprint"] for r in runs[4:]})
    assert not {r["fingerprint"] for r in runs[:4]} & set(used["fingerprints"])
    bad = tmp_path / "bad.toml"
    bad.write_text("[evaluation]\nrunz = 2\n")
    capsys.readouterr()
    assert main(Mine, ["--config", str(bad), "--out", str(out), "--estimate"]) == 2
    err = capsys.readouterr().err
    assert "runz" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert err.startswith(f"python -m experiments.{Mine.name}: error: ")  # as argparse names the driver
    monkeypatch.setenv("LMSLAM_TRACEBACK", "1")
    assert main(Mine, ["--config", str(bad), "--out", str(out), "--estimate"]) == 2
    *trace, last = capsys.readouterr().err.strip().splitlines()
    assert last == err.strip() and trace[0] == "Traceback (most recent call last):"


def test_a_run_killed_with_one_worker_keeps_the_runs_it_finished(tmp_path: Path, monkeypatch) -> None:
    """With --workers 1 each run is journalled before the next starts, so a kill loses only the one."""
    import dataclasses

    from experiments.common import runs
    from experiments.common.evaluation import episode_tasks, make_approach
    from experiments.common.settings import Evaluation
    from lmslam.results import ResultsFolder
    from lmslam.sim.episode import EpisodeConfig

    episode = EpisodeConfig()
    episode = dataclasses.replace(episode, sim=dataclasses.replace(
        episode.sim, battery=dataclasses.replace(episode.sim.battery, capacity_m=8.0)))  # fmt: skip
    ev = Evaluation(runs=2, approaches=("never", "always"), associations=("nn",))
    policies = {a: make_approach(a, "manhattan", None) for a in ev.approaches}
    tasks = episode_tasks({}, "manhattan", 0, 0, policies, episode, ev)
    journal = ResultsFolder(tmp_path).journal(runs.journal_columns({}), runs.journal_key({}))
    calls = []

    def killed_at_the_third(task, keep):
        calls.append(task)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return execute(task, keep)

    execute = runs.execute
    monkeypatch.setattr(runs, "execute", killed_at_the_third)
    with pytest.raises(KeyboardInterrupt):
        runs.evaluate(tasks, journal, SerialExecutor(), "t", quiet=True)
    assert len(calls) == 3 and len(journal.rows()) == 2


def test_the_association_columns_compare_the_same_seeds() -> None:
    """The other front ends run only the first variant_runs seeds: NN's column must use those too."""
    from experiments.common.evaluation import association_summary

    def row(association: str, approach: str, seed: int, e: float) -> dict:
        return {"association": association, "approach": approach, "seed": seed, "E": e, "failed": False}

    pairs = (("ours", 1.0), ("never", 2.0))
    rows = [row("nn", a, s, e + 10 * (s > 2)) for s in (1, 2, 3, 4) for a, e in pairs]  # seeds 3, 4 differ
    rows += [row("jcbb", a, s, e) for s in (1, 2) for a, e in (("ours", 0.5), ("never", 1.5))]
    same = association_summary(rows, ["nn", "jcbb"])
    means = {(r["association"], r["approach"]): r["mean"] for r in same["summary"] if r["metric"] == "E"}
    assert same["runs"] == 2 and means == {("nn", "ours"): 1.0, ("nn", "never"): 2.0,
                                           ("jcbb", "ours"): 0.5, ("jcbb", "never"): 1.5}  # fmt: skip


def test_runs_resumed_in_a_changed_environment_stop_instead_of_being_reused(tmp_path: Path) -> None:
    """The journal's keys name an environment, not its contents: a changed registry table or map file
    must not have old runs reused (the record is environments.json)."""
    import json

    from experiments.common import runs
    from experiments.common.evaluation import episode_tasks, make_approach
    from experiments.common.settings import Evaluation
    from lmslam.results import ResultsFolder
    from lmslam.sim.episode import EpisodeConfig
    from lmslam.world import load_environment

    ev = Evaluation(runs=1, approaches=("never",), associations=("nn",))
    tasks = episode_tasks({}, "manhattan-2", 0, 0, {"never": make_approach("never", "manhattan-2", None)},
                          EpisodeConfig(), ev)  # fmt: skip
    folder = ResultsFolder(tmp_path)
    journal = folder.journal(runs.journal_columns({}), runs.journal_key({}))
    record = tmp_path / "environments.json"
    name = "manhattan-2 (world seed 0, default features)"
    record.write_text(json.dumps({name: load_environment("manhattan-2").digest()}))
    runs.evaluate(tasks, journal, SerialExecutor(), "t", quiet=True)  # the same environment: it runs
    assert len(journal.rows()) == 1
    record.write_text(json.dumps({name: "0123456789ab"}))  # as if its map had changed since
    with pytest.raises(ConfigError, match=r"manhattan-2 \(world seed 0, default features\) changed since"):
        runs.evaluate(tasks, journal, SerialExecutor(), "t", quiet=True)
    ResultsFolder(tmp_path, force=True)  # --force starts anew, record included
    assert not record.exists()
    other = load_environment("manhattan-2", seed=1)
    assert other.digest() != load_environment("manhattan-2").digest()  # other features, other digest
    assert load_environment("manhattan-2").digest() == load_environment("manhattan-2").digest()


def test_a_results_folder_another_run_writes_in_is_refused_in_one_line(tmp_path: Path, capsys) -> None:
    import subprocess
    import sys

    from experiments.common.experiment import main
    from experiments.manhattan import Manhattan
    from lmslam.results import ResultsFolder
    from tests.test_files import HOLDER

    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
        assert main(Manhattan, ["--out", str(tmp_path), "--estimate"]) == 0  # reads only: how far is it?
        assert "estimate" in capsys.readouterr().out
        assert main(Manhattan, ["--out", str(tmp_path), "--quick"]) == 2  # refused before it runs anything
    finally:
        proc.kill()
        proc.wait()
    err = capsys.readouterr().err.strip()
    assert f"is being written by another lmslam run (pid {proc.pid})" in err and len(err.splitlines()) == 1
    ResultsFolder(tmp_path).close()  # the killed run holds nothing


def test_an_estimate_changes_nothing_on_disk_not_even_with_force(tmp_path: Path, capsys) -> None:
    """`--force --estimate` cleared the journal and the learned policies it was only to count."""
    from experiments.common.experiment import main
    from experiments.manhattan import Manhattan

    assert main(Manhattan, ["--out", str(tmp_path / "none"), "--estimate"]) == 0
    assert not (tmp_path / "none").exists()
    folder = tmp_path / "run"
    (folder / "learn" / "manhattan-x").mkdir(parents=True)
    journal, record = folder / "runs.csv", folder / "environments.json"
    journal.write_text("approach,seed\nours,1\nours,2")  # a torn last line, which only a run may cut off
    record.write_text("{}\n")
    assert main(Manhattan, ["--out", str(folder), "--force", "--estimate"]) == 0
    assert journal.read_text() == "approach,seed\nours,1\nours,2" and record.is_file()
    assert (folder / "learn" / "manhattan-x").is_dir() and not (folder / ".lock").exists()
    import re

    assert re.search(r" (\d+) of \1 evaluation runs to do", capsys.readouterr().out)  # --force: all to do


def test_a_driver_without_its_name_title_or_config_fails_where_it_is_defined() -> None:
    from experiments.common.experiment import Experiment

    with pytest.raises(TypeError, match="Nameless must set name, config_cls"):

        class Nameless(Experiment):
            title = "Nameless"


def test_a_driver_keeping_an_unknown_journal_column_fails_where_it_is_defined() -> None:
    from experiments.common.experiment import Experiment

    with pytest.raises(TypeError, match=r"Typo.columns names \['loop_closure'\], not optional journal"):

        class Typo(Experiment):
            name, title, config_cls = "typo", "Typo", object
            columns = ("loop_closure",)


def test_workers_below_one_are_refused() -> None:
    with pytest.raises(ConfigError, match="--workers"):
        parse_args("manhattan", "t", ["--workers", "0"])
    assert parse_args("manhattan", "t", ["--workers", "1"]).workers == 1


def test_the_quick_table_merges_into_the_tables_it_names_instead_of_replacing_them() -> None:
    from lmslam.config import deep_merge

    base = {"evaluation": {"runs": 100, "seed": 2013}, "episode": {"sim": {"markers": 5, "range": 2.0}}}
    over = {"evaluation": {"runs": 12}, "episode": {"sim": {"range": 1.0}}, "new": 1}
    assert deep_merge(base, over) == {
        "evaluation": {"runs": 12, "seed": 2013}, "episode": {"sim": {"markers": 5, "range": 1.0}}, "new": 1
    }
    assert base["evaluation"] == {"runs": 100, "seed": 2013}  # the base is not changed


def test_a_bad_set_value_over_the_quick_table_is_named_by_its_own_key(tmp_path: Path) -> None:
    """The --set value is at fault, not the quick table it replaced: the error names the key as given."""
    from experiments.common.cli import CONFIG_DIR, load_config
    from experiments.manhattan import ManhattanConfig

    text = (CONFIG_DIR / "manhattan.toml").read_text()
    swap = ("[quick.evaluation]\nruns = 12", "[quick.evaluation]\nruns = -2")
    assert text.count(swap[0]) == 1
    path = tmp_path / "m.toml"
    path.write_text(text.replace(*swap))
    argv = ["--quick", "--config", str(path), "--set", "evaluation.runs=-3"]
    with pytest.raises(ConfigError) as err:
        load_config(ManhattanConfig, parse_args("manhattan", "t", argv))
    assert err.value.key == "evaluation.runs"


def test_the_estimate_charges_the_variant_factor_to_the_other_associations_only(tmp_path: Path) -> None:
    from types import SimpleNamespace

    from experiments.manhattan import Manhattan

    exp = Manhattan(parse_args("manhattan", "t", ["--out", str(tmp_path), "--quiet", "--workers", "2"]))
    key = {"approach": "never", "environment": "manhattan", "seed": 1, "fingerprint": "f"}
    nn, jcbb = ({**key, "association": a} for a in ("nn", "jcbb"))
    tasks = [SimpleNamespace(key=nn), SimpleNamespace(key=jcbb)]
    plan = exp.estimate_tasks(tasks, 2.0, variant_factor=3.0)  # type: ignore[arg-type]
    assert plan.runs == 2 and plan.done == 0 and plan.seconds == pytest.approx((2.0 + 6.0) / 2)
    exp.journal.append({**nn, "wall_s": 1.0})
    plan = exp.estimate_tasks(tasks, 2.0, variant_factor=3.0)  # type: ignore[arg-type]
    assert plan.done == 1 and plan.seconds == pytest.approx(6.0 / 2)


def test_a_runs_fingerprint_names_its_world_seed_and_feature_layout() -> None:
    """Runs of another feature layout or world seed are other runs, never resumed from the journal."""
    from experiments.common.evaluation import seed_tasks
    from lmslam.policy import make_policy
    from lmslam.sim.episode import EpisodeConfig

    def fp(world_seed: int, n_features: int) -> str:
        task = seed_tasks({}, "manhattan", world_seed, n_features, "never", make_policy("never"),
                          EpisodeConfig(), [1])[0]  # fmt: skip
        return task.key["fingerprint"]

    assert fp(0, 0) == fp(0, 0)
    assert len({fp(0, 0), fp(0, 12), fp(1, 0)}) == 3


def test_the_place_shares_count_the_runs_that_did_not_fail() -> None:
    from experiments.common.runs import PLACE_KEYS, place_shares

    def row(failed: bool, place: str, drops: int, decisions: int) -> dict:
        r = {f"drops_{p}": 0 for p in PLACE_KEYS} | {f"decisions_{p}": 0 for p in PLACE_KEYS}
        return r | {f"drops_{place}": drops, f"decisions_{place}": decisions, "failed": failed}

    a, b = PLACE_KEYS[0], PLACE_KEYS[1]
    drops, decisions, n = place_shares([row(False, a, 1, 4), row(True, b, 5, 4)])
    assert n == 1 and drops[a] == 1.0 and drops[b] == 0.0 and decisions[a] == 1.0
    drops, decisions, n = place_shares([row(True, a, 1, 1)])
    assert n == 0 and all(v != v for v in (*drops.values(), *decisions.values()))  # nan: nothing to share


def test_the_estimate_of_a_checkpoint_past_a_smaller_budget_counts_no_episodes(tmp_path: Path) -> None:
    from experiments.manhattan import Manhattan
    from lmslam.learn import ActorCritic

    exp = Manhattan(parse_args("manhattan", "t", ["--out", str(tmp_path / "exp"), "--quiet"]))
    part = ActorCritic(small_config(episodes=40), small_runner())
    part.learn_batch(SerialExecutor(), 10)
    folder = tmp_path / "run"
    folder.mkdir()
    part.save(folder / "checkpoint", folder / "log.csv")
    assert exp.estimate_learning(folder, small_config(episodes=40), 1.0).learn_episodes == 30
    smaller = exp.estimate_learning(folder, small_config(episodes=5), 1.0)
    assert smaller.learn_episodes == 0 and smaller.seconds == 0


def test_a_quick_value_a_set_value_breaks_is_named_with_the_key_that_replaces_it() -> None:
    """--quick --set evaluation.runs=4 leaves the quick table's robust_backend.runs (12) above it: the error
    names the quick value and the key that fixes it, which --set takes."""
    from experiments.common.cli import CONFIG_DIR, load_config
    from experiments.manhattan import ManhattanConfig

    argv = ["--quick", "--set", "evaluation.runs=4"]
    with pytest.raises(ConfigError) as err:
        load_config(ManhattanConfig, parse_args("manhattan", "t", argv))
    assert err.value.key == "quick.robust_backend.runs"
    assert "(the [quick] table's value; --set robust_backend.runs=... replaces it) (" in str(err.value)
    lines = (CONFIG_DIR / "manhattan.toml").read_text().splitlines()
    line = lines.index("runs = 12", lines.index("[quick.robust_backend]")) + 1  # the quick value's line
    assert str(err.value).endswith(f"manhattan.toml:{line})")
    argv += ["--set", "robust_backend.runs=4"]
    fixed = load_config(ManhattanConfig, parse_args("manhattan", "t", argv))
    assert fixed.evaluation.runs == fixed.robust_backend.runs == 4


def test_the_reference_is_ours_where_it_is_evaluated_else_the_first_approach_listed() -> None:
    from experiments.common.settings import Evaluation

    learning = Evaluation(approaches=("never", "ours", "always"))
    assert learning.learns and learning.reference == "ours" and learning.unlearned_meta() == {}
    own = Evaluation(approaches=("always", "never"))
    assert not own.learns and own.reference == "always"
    assert own.unlearned_meta() == {"not_learned": "'ours' is not among evaluation.approaches",
                                    "reference": "always"}  # fmt: skip
    with pytest.raises(ConfigError, match="'evaluation.approaches': name at least one approach"):
        Evaluation(approaches=())


@pytest.mark.parametrize(
    ("key", "names", "why"),
    [
        ("approaches", ["never", "always", "never"], "names 'never' twice"),
        ("associations", ["jcbb", "jcbb"], "names 'jcbb' twice"),
        ("approaches", ["tests.plugin_examples:DropAtStart", "mine:DropAtStart"],
         "'tests.plugin_examples:DropAtStart' and 'mine:DropAtStart' would both be 'DropAtStart' in the "
         "tables: rename one of them$"),
        ("approaches", ["density", "mine:Density"], "'density' and 'mine:Density' would both be 'Density'"),
        ("associations", ["nn", "mine:NN"], "'nn' and 'mine:NN' would both be 'NN'"),
    ],
)
def test_an_evaluation_names_each_approach_and_association_once_under_a_label_of_its_own(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, key, names, why
) -> None:
    """A repeat would run its seeds twice; two names under one label would be one row of the tables."""
    from experiments.common.settings import Evaluation

    (tmp_path / "mine.py").write_text(
        "from tests.plugin_examples import DropAtStart, counting_nn as NN\nDensity = DropAtStart\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ConfigError, match=f"^config key 'evaluation.{key}': {why}"):
        Evaluation(**{key: tuple(names)})
    assert Evaluation(**{key: tuple(names[:1])})


@pytest.mark.parametrize(
    ("swap", "line", "quick"),
    [
        (("runs = 100              # per approach", "runs = 'many' #"), 10, False),  # a bad value
        (("runs = 100              # per approach", "runs = -4 #"), 10, True),  # the quick run's full check
        (("seed = 2014 ", "sed = 2014 "), 18, False),  # an unknown key
        (("seed = 2014 ", "sed = 2014 "), 18, True),
        (('approaches = ["ours"', 'approaches = [1, "ours"'), 12, False),  # approaches[0]: its list
    ],
)
def test_a_bad_key_of_the_config_file_names_the_file_and_line(tmp_path: Path, swap, line, quick) -> None:
    """As lmslam's own commands do (lmslam.config.load): the error ends with (FILE:LINE)."""
    from experiments.common.cli import CONFIG_DIR, load_config
    from experiments.manhattan import ManhattanConfig

    text = (CONFIG_DIR / "manhattan.toml").read_text()
    assert text.count(swap[0]) == 1 and text.splitlines()[line - 1].startswith(swap[0])
    path = tmp_path / "m.toml"
    path.write_text(text.replace(*swap))
    argv = ["--config", str(path), *(["--quick"] if quick else [])]
    with pytest.raises(ConfigError) as err:
        load_config(ManhattanConfig, parse_args("manhattan", "t", argv))
    assert str(err.value).endswith(f"({path}:{line})")


def test_a_bad_key_of_the_shipped_config_names_that_file(tmp_path: Path, monkeypatch) -> None:
    """Without --config the driver reads experiments/configs/NAME.toml: its errors name it."""
    import experiments.common.cli as cli
    from experiments.manhattan import ManhattanConfig

    text = (cli.CONFIG_DIR / "manhattan.toml").read_text()
    shipped = tmp_path / "manhattan.toml"
    shipped.write_text(text.replace("runs = 100              # per approach", "runs = 0 #"))
    monkeypatch.setattr(cli, "CONFIG_DIR", tmp_path)
    with pytest.raises(ConfigError) as err:
        cli.load_config(ManhattanConfig, parse_args("manhattan", "t", []))
    assert err.value.key == "evaluation.runs" and str(err.value).endswith(f"({shipped}:10)")


@pytest.mark.parametrize(
    "argv",
    [
        ["--set", "evaluation.runs=-3"],  # the --set value is at fault
        ["--set", "evaluation.approaches=[1]"],  # ... or one element of it: evaluation.approaches[0]
        ["--quick", "--set", "evaluation.runs=-3"],
    ],
)
def test_a_key_set_gives_is_not_blamed_on_the_file(argv) -> None:
    from experiments.common.cli import CONFIG_DIR, load_config
    from experiments.manhattan import ManhattanConfig

    with pytest.raises(ConfigError) as err:
        load_config(ManhattanConfig, parse_args("manhattan", "t", argv))
    assert str(CONFIG_DIR) not in str(err.value) and ".toml" not in str(err.value)


def test_a_bad_element_of_the_quick_table_is_named_as_the_quick_tables(tmp_path: Path) -> None:
    from experiments.common.cli import CONFIG_DIR, load_config
    from experiments.manhattan import ManhattanConfig

    text = (CONFIG_DIR / "manhattan.toml").read_text()
    swap = ("[quick.evaluation]\nruns = 12", "[quick.evaluation]\nruns = 12\napproaches = [1]")
    assert text.count(swap[0]) == 1
    path = tmp_path / "m.toml"
    path.write_text(text.replace(*swap))
    with pytest.raises(ConfigError) as err:
        load_config(ManhattanConfig, parse_args("manhattan", "t", ["--quick", "--config", str(path)]))
    assert err.value.key == "quick.evaluation.approaches[0]"
    line = text.replace(*swap).splitlines().index("approaches = [1]") + 1
    fix = "--set evaluation.approaches=... replaces it"
    assert str(err.value).endswith(f"(the [quick] table's value; {fix}) ({path}:{line})")


def test_a_finished_learning_run_redraws_its_curve_titled_by_the_run_and_its_stop_reason(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A resume draws the curve as the code draws it now (an old results folder gets the new figure)."""
    import lmslam.plots.learning

    config = small_config(episodes=20)
    folder = learn_folder(tmp_path, "t", config)
    learn(folder, config, SerialExecutor(), 1, small_runner(), quiet=True)
    (folder / "learning_curve.png").unlink()
    calls: list[tuple] = []
    draw = lmslam.plots.learning.plot_learning_curve
    monkeypatch.setattr(lmslam.plots.learning, "plot_learning_curve", lambda *a: calls.append(a) or draw(*a))
    learned = learn(folder, config, SerialExecutor(), 1, small_runner(), quiet=True)
    ((_, out, run, reason),) = calls
    assert out == folder / "learning_curve.png" and out.is_file()
    assert run == folder.name and reason == learned.stop_reason != ""


def test_an_interrupted_driver_ignores_further_ctrl_c_only_as_its_own_command(monkeypatch, capsys) -> None:
    """As lmslam's commands (`lmslam.errors.ignore_further_interrupts`); called from Python, never."""
    from experiments.common import experiment

    ignored = []
    monkeypatch.setattr(experiment, "ignore_further_interrupts", lambda: ignored.append(True))

    def interrupted() -> int:
        raise KeyboardInterrupt

    assert experiment.interruptible(interrupted) == 130 and ignored == []
    assert experiment.interruptible(interrupted, own_command_line=True) == 130 and ignored == [True]
    assert capsys.readouterr().err.count("interrupted: the finished runs are kept") == 2


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ("[episode.sim.navigation]", "episode.sim.navigation.robot_radius"),
        ("[quick.episode.sim.navigation]", "quick.episode.sim.navigation.robot_radius"),
    ],
)
def test_a_setting_the_world_or_a_route_refuses_names_its_file_and_line(tmp_path: Path, capsys, table: str,
                                                                         key: str) -> None:
    """Found once the world is built or an episode planned, after the config loaded: it named the key
    alone ('navigation.robot_radius', not even in full), and the file was left to guess."""
    from experiments.common.cli import CONFIG_DIR
    from experiments.common.experiment import main
    from experiments.manhattan import Manhattan

    text = (CONFIG_DIR / "manhattan.toml").read_text()
    path = tmp_path / "m.toml"
    path.write_text(f"{text}\n{table}\nrobot_radius = 3.0\n")
    line = len(text.splitlines()) + 3
    sets = ['evaluation.approaches=["never"]', "evaluation.runs=1", 'evaluation.associations=["nn"]',
            "replication.runs=0", "robust_backend.runs=0"]  # one run, to the first route
    argv = ["--quick", "--config", str(path), "--out", str(tmp_path / "o"), "--workers", "1", "--quiet"]
    assert main(Manhattan, [*argv, *(a for s in sets for a in ("--set", s))]) == 2
    err = capsys.readouterr().err
    assert f"[manhattan] failed: config key '{key}': " in err and f" ({path}:{line})\n" in err


def test_a_feature_count_the_world_cannot_hold_names_the_drivers_key_and_line(tmp_path: Path, capsys) -> None:
    """It was 'features.count', the registry's key, which the driver's config does not have."""
    from experiments.common.cli import CONFIG_DIR
    from experiments.common.experiment import main
    from experiments.manhattan import Manhattan

    text = (CONFIG_DIR / "manhattan.toml").read_text()
    assert text.count("\nn_features = 0 ") == 1
    path = tmp_path / "m.toml"
    path.write_text(text.replace("\nn_features = 0 ", "\nn_features = 5000 "))
    line = text.splitlines().index(next(t for t in text.splitlines() if t.startswith("n_features"))) + 1
    assert main(Manhattan, ["--config", str(path), "--out", str(tmp_path / "o"), "--estimate"]) == 2
    err = capsys.readouterr().err
    assert "[manhattan] failed: config key 'n_features': cannot place 5000 features" in err
    assert err.strip().endswith(f" ({path}:{line})")


@pytest.mark.parametrize("name", ["robust_backend", "place_recognition", "aliasing", "marker_benefit"])
def test_a_config_of_ones_own_that_sets_part_of_a_table_keeps_the_drivers_defaults_for_the_rest(
    tmp_path: Path, name: str
) -> None:
    """The sweeps' default evaluation has one front end; a table of [evaluation] setting runs and
    approaches alone had Evaluation's two, which they refuse."""
    from experiments.common.cli import load_config
    from experiments.run_all import EXPERIMENTS

    path = tmp_path / "mine.toml"
    path.write_text('[evaluation]\nruns = 2\napproaches = ["never", "always"]\n')
    driver = next(d for d in EXPERIMENTS if d.name == name)
    ev = load_config(driver.config_cls, parse_args(name, "t", ["--config", str(path)])).evaluation
    assert (ev.runs, ev.approaches, ev.associations) == (2, ("never", "always"), ("nn",))


def test_a_config_of_ones_own_is_told_which_of_the_shipped_values_it_leaves_to_the_defaults(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """It takes the shipped file's place: Table I's RFID detector would be lost unawares."""
    from experiments.common.cli import CONFIG_DIR, left_to_defaults
    from experiments.common.experiment import main
    from experiments.real_robot import RealRobot, RealRobotConfig

    mine = tmp_path / "mine.toml"
    mine.write_text("[episode.sim.detector]\nradius = 0.9\n[evaluation]\nruns = 2\n")
    note = left_to_defaults(RealRobotConfig, parse_args("real_robot", "t", ["--config", str(mine)]))
    assert note is not None
    assert note.startswith(f"note: {mine} takes the place of real_robot.toml and leaves ")
    assert "episode.sim.detector.range_sigma 0.3 -> 0.05" in note and "detector.radius" not in note
    assert "evaluation.runs" not in note and note.endswith(" more")  # its own values are not listed
    given = ["--config", str(mine), "--set", "episode.sim.detector.range_sigma=0.3"]
    set_here = left_to_defaults(RealRobotConfig, parse_args("real_robot", "t", given))
    assert set_here is not None and "range_sigma" not in set_here
    copy = tmp_path / "copy.toml"
    copy.write_text((CONFIG_DIR / "real_robot.toml").read_text())
    for argv in (["--config", str(copy)], []):
        assert left_to_defaults(RealRobotConfig, parse_args("real_robot", "t", argv)) is None
    assert main(RealRobot, ["--config", str(mine), "--out", str(tmp_path / "out"), "--estimate"]) == 0
    assert "[real_robot]   note: " in capsys.readouterr().out


def test_an_unknown_table_that_set_gives_blames_no_file() -> None:
    """--set policy.min_gap_m=5 (as lmslam simulate takes it) named the driver's file, which has no policy."""
    from experiments.common.cli import load_config
    from experiments.robust_backend import RobustBackendConfig

    with pytest.raises(ConfigError) as err:
        load_config(RobustBackendConfig, parse_args("robust_backend", "t", ["--set", "policy.min_gap_m=5"]))
    assert err.value.key == "policy" and str(err.value).endswith("world_seed)")  # no (FILE) after it

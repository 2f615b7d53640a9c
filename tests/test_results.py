"""lmslam.results: the crash-safe runs journal, summaries and the results folder."""

import json
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from lmslam import stats
from lmslam.errors import ConfigError, DataFormatError
from lmslam.results import (
    ENVIRONMENTS_FILE,
    ResultsFolder,
    RunsJournal,
    check_recorded_environments,
    code_sessions,
    fingerprint,
    markdown_table,
    plural,
    read_summary,
    summarize_runs,
)

COLUMNS = {"approach": str, "seed": int, "E": float, "failed": bool, "reason": str}
KEY = ("approach", "seed")


def row(approach: str, seed: int, e: float, failed: bool = False, reason: str = "") -> dict:
    return {"approach": approach, "seed": seed, "E": e, "failed": failed, "reason": reason}


def test_journal_round_trip_is_exact(tmp_path: Path) -> None:
    path = tmp_path / "runs.csv"
    j = RunsJournal(path, COLUMNS, KEY)
    rows = [
        row("ours", 1, 0.1 + 0.2),
        row("never", 1, math.nan, True, 'SlamFailure: "x", y\nz'),
        row("ours", 2, 1e-17),
    ]
    for r in rows:
        j.append(r)
    back = RunsJournal(path, COLUMNS, KEY).rows()
    assert len(back) == 3
    assert back[0]["E"] == 0.1 + 0.2  # full float precision
    assert math.isnan(back[1]["E"]) and back[1]["failed"] is True
    assert back[1]["reason"] == 'SlamFailure: "x", y z'  # one physical line per run
    assert back[2]["seed"] == 2 and isinstance(back[2]["seed"], int)
    # what append keeps in memory is what reading the file gives back (NaN aside, which is never equal)
    assert j.rows()[0] == back[0] and j.rows()[2] == back[2]
    assert j.rows()[1]["reason"] == back[1]["reason"] and math.isnan(j.rows()[1]["E"])


def test_journal_membership_by_key_and_first_row_wins(tmp_path: Path) -> None:
    j = RunsJournal(tmp_path / "runs.csv", COLUMNS, KEY)
    j.append(row("ours", 5, 3.0))
    assert {"approach": "ours", "seed": 5} in j
    assert {"approach": "ours", "seed": np.int64(5)} in j  # types are normalised
    assert {"approach": "ours", "seed": 6} not in j
    j.append(row("ours", 5, 4.0))
    assert len(RunsJournal(tmp_path / "runs.csv", COLUMNS, KEY)) == 1
    assert j.get({"approach": "ours", "seed": 5})["E"] == 3.0


def test_torn_last_line_is_cut_off(tmp_path: Path) -> None:
    path = tmp_path / "runs.csv"
    j = RunsJournal(path, COLUMNS, KEY)
    j.append(row("ours", 1, 2.0))
    j.append(row("ours", 2, 3.0))
    with path.open("ab") as fh:
        fh.write(b"never,3,4.")  # killed while writing
    j2 = RunsJournal(path, COLUMNS, KEY)
    assert [r["seed"] for r in j2.rows()] == [1, 2]
    j2.append(row("never", 3, 4.0))
    assert [r["seed"] for r in RunsJournal(path, COLUMNS, KEY).rows()] == [1, 2, 3]
    path.write_bytes(b"approach,se")  # torn header: nothing recorded
    assert len(RunsJournal(path, COLUMNS, KEY)) == 0


@pytest.mark.parametrize(("damage", "where"), [
    (b"approach,seed,E,failed,reason\nours,1,2.0,0,\n\xff\xfe\x00\x81\n", ":3: damaged journal, not UTF-8"),
    (b"\x8f\x02\xc3(\xa0\xa1\x9e", ":1: damaged journal, its last line is no run's"),  # no newline at all
    (b"\x00\x01binary, no newline", ":1: damaged journal, its last line is no run's"),
    (b"approach,seed,E,failed,reason\nours,1,2.0,0,\n\xff\xfe", ":3: damaged journal, its last line is no"),
])  # fmt: skip
def test_a_damaged_journal_is_one_error_naming_it_and_is_left_as_it_is(tmp_path: Path, damage, where) -> None:
    """Not cut back to nothing and recomputed without a word, as a torn line would be."""
    path = tmp_path / "runs.csv"
    path.write_bytes(damage)
    with pytest.raises(DataFormatError, match="rerun with --force to start it anew") as err:
        RunsJournal(path, COLUMNS, KEY)
    assert f"{path}{where}" in str(err.value)
    assert path.read_bytes() == damage
    assert len(RunsJournal(path, COLUMNS, KEY, force=True)) == 0


def test_a_torn_line_may_end_inside_a_character(tmp_path: Path) -> None:
    path = tmp_path / "runs.csv"
    RunsJournal(path, COLUMNS, KEY).append(row("ours", 1, 2.0, reason="\u00e9t\u00e9"))
    with path.open("ab") as fh:
        fh.write("never,2,1.0,1,\u00e9".encode()[:-1])  # killed inside the two bytes of "\u00e9"
    assert [r["reason"] for r in RunsJournal(path, COLUMNS, KEY).rows()] == ["\u00e9t\u00e9"]


def test_damaged_records_of_a_results_folder_name_the_file(tmp_path: Path) -> None:
    from lmslam.results import check_recorded_environments, journal_length

    record = tmp_path / "environments.json"
    damages = ((b'{"x":', "not valid JSON"), (b"\xff\xfe\xfa", "not UTF-8 text"), (b"[1]", "not a JSON obj"))
    for damage, why in damages:
        record.write_bytes(damage)
        with pytest.raises(DataFormatError, match=f"the environments, {why}.*; remedy") as err:
            check_recorded_environments(record, {"x": "abc"}, "remedy")
        assert str(record) in str(err.value)
    (tmp_path / "runs.csv").write_bytes(b"a\n\xff\xfe\n")
    assert journal_length(tmp_path / "runs.csv") == 1  # the journal itself says it is damaged, when opened
    (tmp_path / "versions.json").write_text('{"sessions": [')
    with pytest.raises(DataFormatError, match="versions.json:1: damaged record of the sessions, not valid"):
        code_sessions(tmp_path)


def test_force_starts_anew_and_bad_files_name_the_line(tmp_path: Path) -> None:
    path = tmp_path / "runs.csv"
    RunsJournal(path, COLUMNS, KEY).append(row("ours", 1, 2.0))
    assert len(RunsJournal(path, COLUMNS, KEY, force=True)) == 0
    path.write_text("approach,seed,E\nours,1,2.0\n")
    with pytest.raises(DataFormatError, match="--force"):
        RunsJournal(path, COLUMNS, KEY)
    path.write_text("approach,seed,E,failed,reason\nours,x,2.0,0,\n")
    with pytest.raises(DataFormatError, match=r"runs.csv:2: column 'seed'"):
        RunsJournal(path, COLUMNS, KEY)
    with pytest.raises(ValueError):
        RunsJournal(tmp_path / "other.csv", COLUMNS, ("approach", "nope"))
    with pytest.raises(ValueError):
        RunsJournal(tmp_path / "other.csv", COLUMNS, KEY).append({"approach": "x", "seed": 1, "bogus": 1})


WRITER = """
import sys
from lmslam.results import RunsJournal
j = RunsJournal(sys.argv[1], {"approach": str, "seed": int, "E": float, "failed": bool, "reason": str},
                ("approach", "seed"))
i = len(j)
print("ready", flush=True)
while True:
    j.append({"approach": "ours", "seed": i, "E": i * 0.5, "failed": False, "reason": "x" * 200})
    i += 1
"""


def test_sigkill_loses_at_most_the_run_in_progress(tmp_path: Path) -> None:
    path = tmp_path / "runs.csv"
    for _ in range(2):  # kill, resume, kill again
        proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
        time.sleep(0.3)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    rows = RunsJournal(path, COLUMNS, KEY).rows()
    assert len(rows) > 2
    assert [r["seed"] for r in rows] == list(range(len(rows)))  # contiguous: nothing lost but the torn tail
    assert all(r["E"] == r["seed"] * 0.5 for r in rows)


def test_summarize_runs_against_stats() -> None:
    rng = np.random.default_rng(0)
    rows = []
    e_ours, e_never = rng.normal(3, 1, 12), rng.normal(16, 4, 12)
    for seed in range(12):
        rows.append({"env": "a", "approach": "ours", "seed": seed, "E": e_ours[seed], "failed": False})
        rows.append({"env": "a", "approach": "never", "seed": seed, "E": e_never[seed], "failed": seed == 3})
    summary = summarize_runs(rows, ["env"], ["E"])
    by = {r["approach"]: r for r in summary}
    assert by["ours"]["n"] == 12 and by["never"]["n"] == 11 and by["never"]["failed"] == 1
    never_ok = np.delete(e_never, 3)
    ci = stats.mean_ci(never_ok)
    assert by["never"]["mean"] == pytest.approx(ci.mean) and by["never"]["half"] == pytest.approx(ci.half)
    assert by["ours"]["ratio_to_reference"] == pytest.approx(e_ours.mean() / never_ok.mean())
    assert by["never"]["ratio_to_reference"] == pytest.approx(1.0)
    assert by["never"]["p_welch"] == pytest.approx(stats.welch_ttest(e_ours, never_ok).p_value)
    assert by["never"]["p_paired"] == pytest.approx(
        stats.paired_ttest(np.delete(e_ours, 3), never_ok).p_value
    )
    assert math.isnan(by["ours"]["p_welch"])  # ours is not tested against itself


def test_summary_keeps_the_paired_differences() -> None:
    ours = [1.0, 4.0, 2.0, 6.0, 3.0]
    other = {0: 2.0, 1: 3.0, 2: 5.0, 3: 6.0, 4: 9.0, 7: 1.0}  # seed 7: ours did not run it
    rows = [row("ours", s, e, failed=s == 4) for s, e in enumerate(ours)]
    rows += [row("never", s, e) for s, e in other.items()]
    by = {r["approach"]: r for r in summarize_runs(rows, [], ["E"])}
    d = np.array([1 - 2, 4 - 3, 2 - 5, 6 - 6])  # seed 4 failed for ours, seed 7 is not a pair
    assert by["never"]["n_paired"] == 4 and by["never"]["diff_paired"] == pytest.approx(d.mean())
    assert by["never"]["sd_paired"] == pytest.approx(d.std(ddof=1))
    assert by["ours"]["n_paired"] == 0 and math.isnan(by["ours"]["sd_paired"])  # not paired with itself


def test_summary_tests_against_versus_and_divides_by_ratio_to_independently() -> None:
    e = {"ours": [3.0, 4.0, 5.0], "always": [2.0, 2.5, 4.5], "never": [6.0, 8.0, 10.0]}
    rows = [row(a, s, v) for a, values in e.items() for s, v in enumerate(values)]
    by = {r["approach"]: r for r in summarize_runs(rows, [], ["E"], versus="always", ratio_to="ours")}
    assert math.isnan(by["always"]["p_welch"]) and math.isnan(by["always"]["p_paired"])  # the blank row
    assert by["ours"]["p_welch"] == pytest.approx(stats.welch_ttest(e["always"], e["ours"]).p_value)
    assert by["never"]["diff_paired"] == pytest.approx(np.mean(np.subtract(e["always"], e["never"])))
    assert by["ours"]["ratio_to_reference"] == pytest.approx(1.0)  # divided by ratio_to, not by versus
    assert by["never"]["ratio_to_reference"] == pytest.approx(2.0)


def test_results_folder_writes_manifest_summary_and_table(tmp_path: Path) -> None:
    folder = ResultsFolder(tmp_path / "exp")
    (folder.path / "learn" / "x").mkdir(parents=True)
    folder.write_manifest({"runs": 3, "episode": {"sim": {"radius": 2.0}}, "names": ("a", "b")}, {"root": 7})
    config = tomllib.loads((folder.path / "config.toml").read_text())
    assert config == {"runs": 3, "episode": {"sim": {"radius": 2.0}}, "names": ["a", "b"]}
    assert json.loads((folder.path / "seeds.json").read_text()) == {"root": 7}
    (session,) = json.loads((folder.path / "versions.json").read_text())["sessions"]
    assert {"python", "gtsam", "numpy", "lmslam", "git_commit"} <= set(session)
    assert session["runs_at_start"] == 0
    rows = summarize_runs(
        [{"approach": "ours", "seed": s, "E": float(s), "failed": False} for s in range(4)], [], ["E"]
    )
    back = read_summary(folder.write_summary(rows))
    assert back[0]["mean"] == 1.5 and back[0]["n"] == 4 and math.isnan(back[0]["p_welch"])
    folder.write_table("| a |\n")
    assert (folder.path / "table.md").read_text() == "| a |\n"
    ResultsFolder(tmp_path / "exp", force=True)
    assert not (folder.path / "learn").exists()  # --force clears the learned policies


def test_code_sessions_count_each_sessions_runs_and_forget_a_cleared_journals(tmp_path: Path) -> None:
    def state(starts: list[int], rows: int) -> list[tuple[str, int | None]]:
        doc = {"sessions": [{"git_commit": f"c{k}", "runs_at_start": n} for k, n in enumerate(starts)]}
        (tmp_path / "versions.json").write_text(json.dumps(doc))
        (tmp_path / "runs.csv").write_text("seed\n" + "1\n" * rows)
        return [(s["git_commit"], n) for s, n in code_sessions(tmp_path)]

    assert state([0, 10], 16) == [("c0", 10), ("c1", 6)]
    assert state([0, 10, 10], 12) == [("c0", 10), ("c1", 0), ("c2", 2)]  # c1 added none: not a clearing
    assert state([0, 450, 0], 4) == [("c2", 4)]  # the journal was deleted before c2: c0's, c1's runs gone
    assert state([0, 450], 4) == []  # cleared (--force) and killed before the session's manifest: unknown


def test_fingerprint_is_stable_and_sensitive() -> None:
    assert fingerprint({"a": 1, "b": [1, 2]}) == fingerprint({"b": (1, 2), "a": 1})
    assert fingerprint({"a": 1}) != fingerprint({"a": 2})
    assert fingerprint(math.inf) == fingerprint(float("inf"))
    assert len(fingerprint("x")) == 12


def test_a_new_numbers_revision_changes_every_fingerprint_and_revision_1_keeps_the_old(monkeypatch) -> None:
    """The journals written before the revision existed keep their keys; a model fix that bumps it has
    every run computed anew instead of reused."""
    import lmslam.results as results

    monkeypatch.setattr(results, "NUMBERS_REVISION", 1)
    assert fingerprint({"a": 1}, [2, 3]) == "63aaa0ed1edb"  # as journals before the revision hold it
    for revision in (2, 3):
        monkeypatch.setattr(results, "NUMBERS_REVISION", revision)
        assert fingerprint({"a": 1}, [2, 3]) != "63aaa0ed1edb"
    assert fingerprint({"a": 1}, [2, 3]) != fingerprint({"a": 1}, [2, 3], {"numbers_revision": 2})


def test_markdown_table() -> None:
    text = markdown_table(["A", "B"], [["x", 1], ["y", 2]])
    assert text.splitlines() == ["| A | B |", "| :-- | --: |", "| x | 1 |", "| y | 2 |"]


def test_meta_is_strict_json_and_config_keeps_infinities(tmp_path: Path) -> None:
    folder = ResultsFolder(tmp_path / "exp")
    text = folder.write_meta({"spread": {"distance": math.nan}, "n": np.int64(3)}).read_text()
    assert json.loads(text) == {"spread": {"distance": None}, "n": 3}
    folder.write_manifest({"goal_radius_m": math.inf}, {})
    assert tomllib.loads((folder.path / "config.toml").read_text()) == {"goal_radius_m": math.inf}


def test_the_wall_clock_adds_up_sessions_and_counts_a_killed_one(tmp_path: Path) -> None:
    from lmslam.results import WallClock

    path = tmp_path / "timing.json"
    with WallClock(path) as clock:
        time.sleep(0.05)
    first = WallClock.read(path)
    assert first == pytest.approx(clock.seconds, abs=1e-3) and first >= 0.05
    # a session killed with SIGKILL: no __exit__, only the ticks of its thread reach the file
    code = (
        "import time, sys\n"
        "from lmslam.results import WallClock\n"
        "with WallClock(sys.argv[1], every_s=0.05):\n"
        "    time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code, str(path)])
    deadline = time.monotonic() + 30.0
    while WallClock.read(path) < first + 0.3 and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    killed = WallClock.read(path)
    assert killed >= first + 0.3  # the killed session's time was added to the first one's
    # a new session adds its own time to the total, however long a loaded machine makes it
    t0 = time.perf_counter()
    with WallClock(path):
        pass
    assert killed <= WallClock.read(path) <= killed + time.perf_counter() - t0 + 1e-3
    t0 = time.perf_counter()
    with WallClock(path, reset=True):
        pass
    assert WallClock.read(path) <= time.perf_counter() - t0 + 1e-3
    path.write_text("{}")
    with pytest.raises(DataFormatError, match="timing.json:1: expected"):
        WallClock(path)


def test_a_journal_reread_keeps_the_first_row_of_a_key(tmp_path: Path) -> None:
    path = tmp_path / "runs.csv"
    j = RunsJournal(path, COLUMNS, KEY)
    j.append(row("ours", 5, 3.0))
    j.append(row("ours", 5, 4.0))
    assert [r["E"] for r in RunsJournal(path, COLUMNS, KEY).rows()] == [3.0]


def test_a_journal_column_is_read_strictly_and_an_empty_number_is_nan(tmp_path: Path) -> None:
    path = tmp_path / "runs.csv"
    path.write_text("approach,seed,E,failed,reason\nours,1,,0,\n")
    assert math.isnan(RunsJournal(path, COLUMNS, KEY).rows()[0]["E"])
    path.write_text("approach,seed,E,failed,reason\nours,1,2.0,0,\nours,2,2.0,2,\n")
    with pytest.raises(DataFormatError, match=r"runs.csv:3: column 'failed': '2' is not a bool"):
        RunsJournal(path, COLUMNS, KEY)


def test_a_read_only_journal_changes_nothing_on_disk(tmp_path: Path) -> None:
    path = tmp_path / "runs.csv"
    RunsJournal(path, COLUMNS, KEY).append(row("ours", 1, 2.0))
    with path.open("ab") as fh:
        fh.write(b"never,2,1.")  # torn
    before = path.read_bytes()
    assert len(RunsJournal(path, COLUMNS, KEY, read_only=True)) == 1
    assert len(RunsJournal(path, COLUMNS, KEY, force=True, read_only=True)) == 0
    assert path.read_bytes() == before


def test_a_journal_emptied_by_a_torn_header_gets_its_header_again(tmp_path: Path) -> None:
    path = tmp_path / "runs.csv"
    path.write_bytes(b"approach,se")
    j = RunsJournal(path, COLUMNS, KEY)
    assert path.read_bytes() == b""
    j.append(row("ours", 1, 2.0))
    assert [r["seed"] for r in RunsJournal(path, COLUMNS, KEY).rows()] == [1]


def test_recorded_environments_add_new_ones_and_refuse_a_changed_one(tmp_path: Path) -> None:
    path = tmp_path / "environments.json"
    check_recorded_environments(path, {"a": "1"})
    check_recorded_environments(path, {"a": "1", "b": "2"})  # a new environment is recorded, not refused
    assert json.loads(path.read_text()) == {"a": "1", "b": "2"}
    with pytest.raises(ConfigError, match=r"'environment': b changed since the runs in .*; remedy"):
        check_recorded_environments(path, {"b": "3"}, "remedy")


def test_force_clears_the_environments_record_and_the_sessions(tmp_path: Path) -> None:
    folder = ResultsFolder(tmp_path / "exp")
    folder.write_manifest({}, {})
    folder.write_manifest({}, {})
    assert len(json.loads((folder.path / "versions.json").read_text())["sessions"]) == 2
    (folder.path / ENVIRONMENTS_FILE).write_text("{}")
    folder.close()
    forced = ResultsFolder(tmp_path / "exp", force=True)
    assert not (forced.path / ENVIRONMENTS_FILE).exists()
    forced.write_manifest({}, {})
    assert len(json.loads((forced.path / "versions.json").read_text())["sessions"]) == 1
    forced.close()


def test_summary_counts_read_back_as_integers(tmp_path: Path) -> None:
    rows = summarize_runs([row("ours", s, float(s)) for s in range(3)], [], ["E"])
    folder = ResultsFolder(tmp_path / "exp")
    (back,) = read_summary(folder.write_summary(rows))
    assert [type(back[k]) for k in ("n", "failed", "n_paired")] == [int, int, int]
    folder.close()


def test_plural() -> None:
    assert (plural(1, "run"), plural(0, "run"), plural(3, "run")) == ("1 run", "0 runs", "3 runs")
    assert [plural(n, "process", "processes") for n in (1, 2)] == ["1 process", "2 processes"]

import json
import os

import pytest

from lmslam.errors import DataFormatError
from lmslam.learn.checkpoint import append_rows, load_checkpoint, save_checkpoint, truncate_rows

COLUMNS = ("episode", "E", "reason")


def test_checkpoint_round_trip_keeps_floats_exact(tmp_path):
    path = tmp_path / "checkpoint"
    x = [0.1 + 0.2, 1e-300, float("nan")]
    save_checkpoint(path, {"config": {"seed": 3}, "state": {"x": x}})
    back = load_checkpoint(path)
    assert back["state"]["x"][:2] == x[:2] and back["state"]["x"][2] != back["state"]["x"][2]
    assert back["config"] == {"seed": 3}


@pytest.mark.parametrize(("text", "why"), [("{", "not valid JSON"), ('{"format": "x"}', "not an lmslam"),
                                            ('{"format": "lmslam.checkpoint", "version": 7}', "version"),
                                            ('{"format": "lmslam.checkpoint", "version": 1, "state": {}}',
                                             "no config table"),
                                            ('{"format": "lmslam.checkpoint", "version": 1, "config": {}, '
                                             '"state": 5}', "no state table")])
def test_damaged_checkpoints_name_the_file(tmp_path, text, why):
    path = tmp_path / "checkpoint"
    path.write_text(text)
    with pytest.raises(DataFormatError, match=why) as err:
        load_checkpoint(path)
    assert str(path) in str(err.value)
    with pytest.raises(DataFormatError, match="nothing to resume"):
        load_checkpoint(tmp_path / "missing")


def test_a_binary_checkpoint_or_log_names_the_file_and_line(tmp_path):
    path = tmp_path / "checkpoint"
    path.write_bytes(b"{\n\x8f\xff")
    with pytest.raises(DataFormatError, match="checkpoint:2: damaged checkpoint, not UTF-8 text"):
        load_checkpoint(path)
    log = tmp_path / "log.csv"
    append_rows(log, COLUMNS, [[0, 1.5, "\u00e9"]])
    with log.open("ab") as fh:
        fh.write("1,2.0,\u00e9".encode()[:-1])  # a row torn by a kill inside a character
    assert truncate_rows(log, COLUMNS, 1) == [["0", "1.5", "\u00e9"]]
    log.write_bytes(b"episode,E,reason\n\xff,1,x\n")
    with pytest.raises(DataFormatError, match="log.csv:2: damaged learning log, not UTF-8 text"):
        truncate_rows(log, COLUMNS, 1)


def test_log_is_cut_back_to_the_checkpointed_rows(tmp_path):
    log = tmp_path / "log.csv"
    append_rows(log, COLUMNS, [[0, 1.5, ""], [1, 2.0, "x, y"]])
    append_rows(log, COLUMNS, [[2, 0.1 + 0.2, ""]])
    with log.open("a") as fh:
        fh.write("3,4.0")  # a row torn by a kill
    rows = truncate_rows(log, COLUMNS, 3)
    assert rows == [["0", "1.5", ""], ["1", "2.0", "x, y"], ["2", repr(0.1 + 0.2), ""]]
    assert log.read_text().count("\n") == 4
    assert truncate_rows(tmp_path / "none.csv", COLUMNS, 0) == []
    with pytest.raises(DataFormatError, match="fewer than"):
        truncate_rows(log, COLUMNS, 5)
    with pytest.raises(DataFormatError, match="missing"):
        truncate_rows(tmp_path / "none.csv", COLUMNS, 2)
    log.write_text("a,b\n")
    with pytest.raises(DataFormatError, match="header"):
        truncate_rows(log, COLUMNS, 0)


def test_a_checkpoint_is_replaced_whole_so_a_reader_of_the_old_one_reads_it_whole(tmp_path):
    """Written to a temporary file and renamed over the old one: never rewritten in place."""
    path = tmp_path / "checkpoint"
    save_checkpoint(path, {"config": {"seed": 1}, "state": {"x": list(range(100))}})
    with path.open() as old:
        save_checkpoint(path, {"config": {"seed": 2}, "state": {}})
        assert json.loads(old.read())["state"]["x"] == list(range(100))
    assert load_checkpoint(path)["config"] == {"seed": 2}
    assert [p.name for p in tmp_path.iterdir()] == ["checkpoint"]  # no temporary file left behind


def test_cutting_the_log_back_replaces_it_whole(tmp_path):
    log = tmp_path / "log.csv"
    append_rows(log, COLUMNS, [[0, 1.5, ""], [1, 2.0, ""]])
    with log.open() as old:
        assert truncate_rows(log, COLUMNS, 1) == [["0", "1.5", ""]]
        assert old.read().count("\n") == 3
    assert log.read_text().count("\n") == 2


def test_an_empty_log_file_gets_the_header(tmp_path):
    log = tmp_path / "log.csv"
    log.touch()  # made, then killed before the first rows were written
    append_rows(log, COLUMNS, [[0, 1.5, ""]])
    assert truncate_rows(log, COLUMNS, 1) == [["0", "1.5", ""]]


def test_appended_rows_are_synced_before_append_rows_returns(tmp_path, monkeypatch):
    synced = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(os.readlink(f"/proc/self/fd/{fd}")), real(fd)))
    log = tmp_path / "log.csv"
    append_rows(log, COLUMNS, [[0, 1.5, ""]])
    assert synced == [os.path.realpath(log)]


def test_the_log_is_cut_back_to_fewer_rows_than_it_holds_and_a_short_row_is_damage(tmp_path):
    log = tmp_path / "log.csv"
    append_rows(log, COLUMNS, [[0, 1.5, ""], [1, 2.0, ""], [2, 3.0, ""]])
    assert truncate_rows(log, COLUMNS, 2) == [["0", "1.5", ""], ["1", "2.0", ""]]
    assert log.read_text() == "episode,E,reason\n0,1.5,\n1,2.0,\n"
    log.write_text("episode,E,reason\n0,1.5,\n1,2.0\n2,3.0,\n")  # a row lost a field
    with pytest.raises(DataFormatError, match="fewer than the 3"):
        truncate_rows(log, COLUMNS, 3)

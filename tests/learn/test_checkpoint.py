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

import argparse
import json
import subprocess
import sys

import pytest

from lmslam.cli import main
from lmslam.cli.outputs import figure_file, json_file, output_file, output_folder


def test_output_paths_are_checked_before_anything_runs(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("")
    assert output_file(str(tmp_path / "new" / "deeper" / "x.json")) == tmp_path / "new" / "deeper" / "x.json"
    assert json_file("-") == "-" and output_folder(str(tmp_path / "run")) == tmp_path / "run"
    for check, text, why in [
        (output_file, tmp_path, "is a folder"),
        (output_file, afile / "x.json", "is a file, not a folder"),
        (figure_file, tmp_path / "fig.xyz", "a figure is one of"),
        (output_folder, afile, "is a file"),
        (output_file, "-", "not taken here: name a file"),
    ]:
        with pytest.raises(argparse.ArgumentTypeError, match=why):
            check(str(text))
    with pytest.raises(SystemExit) as stop:  # a usage error, before the episodes
        main(["simulate", "manhattan", "--runs", "1", "--plot", str(tmp_path / "p.xyz")])
    assert stop.value.code == 2


def test_a_file_that_cannot_be_written_is_one_line(tmp_path, monkeypatch, capsys):
    from lmslam.cli import world

    def fails(args):
        raise PermissionError(13, "Permission denied", str(tmp_path / "x.json"))

    monkeypatch.setattr(world, "_describe", fails)
    assert main(["world", "describe", "manhattan"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lmslam: error: [Errno 13] Permission denied") and err.count("\n") == 1


@pytest.mark.parametrize("metadata", [{"history": "x"}, {"config": "x"}])
@pytest.mark.parametrize(
    "command",
    [["policy", "show", "POLICY"], ["evaluate", "--env", "manhattan", "--policy", "POLICY", "--quiet"]],
)
def test_damaged_metadata_in_a_policy_names_the_file(tmp_path, capsys, metadata, command):
    """evaluate met a string config (its note on where the policy learned) with a traceback."""
    from lmslam.policy.config import PolicyConfig
    from lmslam.policy.tabular import SoftmaxPolicy

    path = tmp_path / "policy.json"
    SoftmaxPolicy.uniform(PolicyConfig()).save(path)
    doc = json.loads(path.read_text())
    doc["metadata"] = metadata
    path.write_text(json.dumps(doc))
    assert main([str(path) if arg == "POLICY" else arg for arg in command]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"lmslam: error: {path}: metadata: 'config' must be a table, 'history' a list of tables"


def test_a_closed_pipe_ends_the_command_quietly():
    proc = subprocess.Popen([sys.executable, "-m", "lmslam", "world", "list"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)  # fmt: skip
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # like `| head -0`
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 1 and "Traceback" not in err


def test_a_figure_suffix_is_taken_in_any_case(tmp_path):
    assert figure_file(str(tmp_path / "fig.PNG")) == str(tmp_path / "fig.PNG")
    assert figure_file(str(tmp_path / "fig.Pdf")) == str(tmp_path / "fig.Pdf")

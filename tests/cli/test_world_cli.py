"""``lmslam world describe`` and ``lmslam world list``: the summary, its JSON, its picture, its errors."""

import json
from pathlib import Path

import pytest

import lmslam.cli as cli


@pytest.fixture(autouse=True)
def only_world(monkeypatch: pytest.MonkeyPatch) -> None:
    """Run the dispatcher with just this subcommand, whatever the state of the others."""
    monkeypatch.setattr(cli, "COMMANDS", ("world",))


def test_describe_writes_json_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, png = tmp_path / "m.json", tmp_path / "m.png"
    assert cli.main(["world", "describe", "manhattan", "--json", str(out), "--plot", str(png)]) == 0
    doc = json.loads(out.read_text())
    assert doc["size_m"] == pytest.approx([38.4, 38.4]) and doc["resolution"] == 0.1
    assert doc["free_area_m2"] == pytest.approx(38.0**2 - 36 * 16.0)
    assert doc["features"] == 96
    assert set(doc["place_fractions"]) == {"room", "doorway", "corridor", "junction"}
    assert doc["place_fractions"]["junction"] == pytest.approx(45 * 4.0 / doc["free_area_m2"], abs=1e-3)
    assert sum(doc["place_fractions"].values()) == pytest.approx(1.0)
    assert png.stat().st_size > 10_000
    text = capsys.readouterr().out
    assert "manhattan" in text and "junction" in text


def test_describe_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["world", "describe", "office-2", "--features", "12", "--seed", "3", "--json", "-"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)  # stdout holds the JSON alone, the summary goes to stderr
    assert "features    12 (seed 3)" in captured.err
    assert doc["features"] == 12 and doc["seed"] == 3 and doc["doors"] > 0


def test_list(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["world", "list"]) == 0
    text = capsys.readouterr().out
    assert "fr101" in text and "FR106" in text


def test_errors_exit_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["world", "describe", "atlantis"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown environment 'atlantis'" in err[0] and "manhattan" in err[0]
    bad = tmp_path / "bad.yaml"
    bad.write_text("image: m.png\nmode: fancy\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
                   "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    assert cli.main(["world", "describe", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{bad}:2" in err[0] and "unknown mode" in err[0]
    assert cli.main(["world", "describe", "intel-a", "--data-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "maps/intel/intel.yaml" in err and "Traceback" not in err


@pytest.mark.parametrize("count", ["-1", "5000"])
def test_a_feature_count_refused_is_named_by_its_option(count: str, capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    """It was 'n_features' (load_environment's argument), or 'features.count' (the registry's) for more
    features than the map holds, neither of which the command line has."""
    assert cli.main(["world", "describe", "manhattan-2", "--features", count]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lmslam: error: option '--features': ")


def test_describe_heads_a_table_without_a_description_with_its_name_alone(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from tests.world.test_registry import two_rooms

    two_rooms(tmp_path)
    own = tmp_path / "envs.toml"
    own.write_text('[two-rooms]\nkind = "map"\nmap = "two.yaml"\n')
    monkeypatch.setenv("LMSLAM_ENVIRONMENTS", str(own))
    assert cli.main(["world", "describe", "two-rooms"]) == 0
    assert capsys.readouterr().out.splitlines()[0] == "two-rooms"


INTERRUPTED_LIST = """
import signal, sys
import lmslam.cli.world as world

def interrupted(args):
    raise KeyboardInterrupt

world._list = interrupted
from lmslam.cli import main

sys.argv = ["lmslam", "world", "list"]
print(main(), signal.getsignal(signal.SIGINT) is signal.SIG_IGN)
"""


def test_an_interrupted_command_ignores_further_ctrl_c(monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C pressed again while the pool's threads were joined at exit printed a traceback ('Exception
    ignored in: <module 'threading'>'); main() called with an argv leaves the caller's handler."""
    import signal
    import subprocess
    import sys

    import lmslam.cli.world as world

    run = subprocess.run([sys.executable, "-c", INTERRUPTED_LIST], capture_output=True, text=True, timeout=60)
    assert run.stdout.split() == ["130", "True"] and run.stderr.strip() == "lmslam: interrupted"

    def interrupted(args: object) -> int:
        raise KeyboardInterrupt

    monkeypatch.setattr(world, "_list", interrupted)
    handler = signal.getsignal(signal.SIGINT)
    assert cli.main(["world", "list"]) == 130 and signal.getsignal(signal.SIGINT) is handler

"""``lmslam replay``: JSON summary keys, the plot, and one-line errors with exit code 2."""

import json
from pathlib import Path

import pytest

from lmslam.cli import main

KEYS = {
    "E",
    "poses",
    "observations",
    "landmarks_true",
    "landmarks_created",
    "wrong_associations",
    "wall_s",
    "association",
}


def test_json_keys_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, png = tmp_path / "r.json", tmp_path / "r.png"
    rc = main(
        [
            "replay",
            "victoria-park",
            "--association",
            "gt",
            "--poses",
            "400",
            "--json",
            str(out),
            "--plot",
            str(png),
        ]
    )
    assert rc == 0
    strict = {"parse_constant": pytest.fail}  # NaN or Infinity: not JSON that jq or a browser reads
    printed = json.loads(capsys.readouterr().out, **strict)
    written = json.loads(out.read_text(), **strict)
    assert KEYS <= set(printed) and printed["E"] == written["E"] == 0
    assert written["config"]["local_map_drift"] is None  # inf by default
    assert printed["poses"] == 400 and printed["association"] == "gt"
    assert png.stat().st_size > 10_000


def test_overrides_reach_the_config(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["replay", "victoria-park", "--poses", "300", "--set", "odometry_noise_scale=[1, 1, 4]",
               "--set", "slam.robust_kernel=huber"])  # simulate's spelling of a SLAM key works here too
    assert rc == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["association"] == "nn" and printed["config"]["odometry_noise_scale"] == [1.0, 1.0, 4.0]
    assert printed["config"]["robust_kernel"] == "huber"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["replay", "{bad}", "--association", "nn"], "bad.txt:1"),
        (["replay", "{missing}"], "no such data file"),
        (["replay", "{folder}"], "a folder, not a data file"),
        (["replay", "victoria-park", "--association", "magic"], "association"),
        (["replay", "victoria-park", "--set", "confidence=2"], "confidence"),
        (  # the calibration would replace the scale given without a word
            ["replay", "victoria-park", "--calibrate-odometry", "--set", "odometry_noise_scale=[1, 1, 9.7]"],
            "option '--calibrate-odometry': sets odometry_noise_scale, which is given too",
        ),
        (["replay", "victoria-park", "--calibrate-odometry", "--config", "{scaled}"], "--calibrate-odometry"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], needle: str
) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("ODOMETRY 0 1 0.1 0 0 1 0 0 1 0\n")  # one number short
    scaled = tmp_path / "scaled.toml"
    scaled.write_text("odometry_noise_scale = [1.0, 1.0, 2.0]\n")
    subst = {"{bad}": str(bad), "{missing}": str(tmp_path / "nope.g2o"), "{scaled}": str(scaled),
             "{folder}": str(tmp_path)}  # fmt: skip
    rc = main([subst.get(a, a) for a in args])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("lmslam: error:") and needle in err


def test_a_data_set_without_landmark_observations_says_its_E_is_0_by_construction(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = tmp_path / "odometry.g2o"
    data.write_text("".join(f"EDGE_SE2 {i} {i + 1} 1 0 0.1 100 0 0 100 0 100\n" for i in range(5)))
    assert main(["replay", str(data), "--association", "nn", "--calibrate-odometry"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["E"] == 0
    assert "has no landmark observations, so E is 0 by construction and there is nothing to calibrate" in (
        captured.err
    )


def test_loop_closures_are_counted_and_can_be_left_out(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = tmp_path / "loop.g2o"
    edges = [f"EDGE_SE2 {i} {i + 1} 1 0 1.5708 100 0 0 100 0 100\n" for i in range(4)]
    data.write_text("".join(edges) + "EDGE_SE2 4 0 0 0 0 100 0 0 100 0 100\n")  # round a square, back at 0
    for extra, closures in (([], 1), (["--no-loop-closures"], 0)):
        assert main(["replay", str(data), *extra, "--plot", str(tmp_path / "loop.png")]) == 0
        assert json.loads(capsys.readouterr().out)["loop_closures"] == closures


def test_poses_takes_one_up_to_all_of_the_data_set(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from lmslam.datasets import load_dataset

    data = tmp_path / "odometry.g2o"
    data.write_text("".join(f"EDGE_SE2 {i} {i + 1} 1 0 0.1 100 0 0 100 0 100\n" for i in range(5)))
    n = load_dataset(str(data)).n_poses
    for poses in (1, n):
        assert main(["replay", str(data), "--poses", str(poses)]) == 0
        assert json.loads(capsys.readouterr().out)["poses"] == poses
    for poses in (0, n + 1):
        assert main(["replay", str(data), "--poses", str(poses)]) == 2
        assert f"'--poses': must be in 1..{n}, got {poses}" in capsys.readouterr().err


def test_the_association_comes_from_the_config_unless_an_option_gives_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """defaults < --config < --association < --set, as simulate orders them."""
    config = tmp_path / "slam.toml"
    config.write_text('association = "jcbb"\n')
    data = tmp_path / "odometry.g2o"
    data.write_text("".join(f"EDGE_SE2 {i} {i + 1} 1 0 0.1 100 0 0 100 0 100\n" for i in range(3)))
    for extra, used in (
        ([], "nn"),
        (["--config", str(config)], "jcbb"),
        (["--config", str(config), "--association", "gt"], "gt"),
        (["--association", "gt", "--set", "association=jcbb"], "jcbb"),
        (["--set", "slam.association=gt"], "gt"),
    ):
        assert main(["replay", str(data), *extra]) == 0
        assert json.loads(capsys.readouterr().out)["association"] == used, extra
    assert main(["replay", str(data), "--config", str(config), "--set", "association=magic"]) == 2
    assert "config key 'association': unknown method 'magic'" in capsys.readouterr().err


def test_an_episode_config_gives_its_slam_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A simulate config file (``[sim]``, ``[slam]``) is read for its ``[slam]`` table; its errors name
    their line, and ``--set`` and ``--calibrate-odometry`` see the table's keys."""
    data = tmp_path / "odometry.g2o"
    data.write_text("".join(f"EDGE_SE2 {i} {i + 1} 1 0 0.1 100 0 0 100 0 100\n" for i in range(3)))
    config = tmp_path / "episode.toml"
    slam = 'association = "jcbb"\nrobust_kernel = "huber"\n'
    config.write_text(f"[sim.battery]\ncapacity_m = 80\n[slam]\n{slam}")
    assert main(["replay", str(data), "--config", str(config), "--set", "slam.robust_scale=2"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["association"] == "jcbb" and printed["config"]["robust_kernel"] == "huber"
    assert printed["config"]["robust_scale"] == 2
    config.write_text('[slam]\nodometry_noise_scale = [1, 1, 2]\nrobust_kernel = "hubr"\n')
    assert main(["replay", str(data), "--config", str(config)]) == 2
    err = capsys.readouterr().err
    assert "config key 'slam.robust_kernel': must be one of" in err and f"({config}:3)" in err
    config.write_text("[slam]\nodometry_noise_scale = [1, 1, 2]\n")
    assert main(["replay", str(data), "--config", str(config), "--calibrate-odometry"]) == 2
    assert "sets odometry_noise_scale, which is given too" in capsys.readouterr().err
    config.write_text("[sim.battery]\ncapacity_m = 80\n")  # no [slam]: the defaults (was unknown key 'sim')
    assert main(["replay", str(data), "--config", str(config), "--set", "robust_kernel=huber"]) == 0
    assert json.loads(capsys.readouterr().out)["config"]["robust_kernel"] == "huber"
    config.write_text("[sim.battery]\ncapacity_m = -1\n")
    assert main(["replay", str(data), "--config", str(config)]) == 2
    assert "config key 'sim.battery.capacity_m'" in capsys.readouterr().err

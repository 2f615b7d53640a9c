"""What the drivers' tests share."""

import json
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from experiments.common.cli import parse_args
from experiments.common.experiment import main


def run_learning_nothing(
    module: ModuleType, cls: Any, config: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> tuple[Path, str, dict[str, Any]]:
    """Run driver ``cls`` (of ``module``) on the TOML ``config``, which leaves ours out, checking that it
    learns nothing: no learning episodes in its estimate, no call of the learner, no learning folder.
    Returns its results folder, table.md and meta.json."""

    def no_learner(*_: object, **__: object) -> None:
        raise AssertionError("learned although 'ours' is not evaluated")

    monkeypatch.setattr(module, "learn", no_learner)
    path = tmp_path / "without.toml"
    path.write_text(config)
    out = tmp_path / cls.name
    argv = ["--config", str(path), "--out", str(out), "--quiet", "--workers", "1"]
    assert cls(parse_args(cls.name, "t", argv)).plan().learn_episodes == 0
    assert main(cls, argv) == 0
    assert not (out / "learn").exists()
    return out, (out / "table.md").read_text(), json.loads((out / "meta.json").read_text())


def estimate_error(module: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], *settings: str) -> str:
    """What ``python -m experiments.MODULE --estimate --set SETTING ...`` says on stderr, checking that it
    exits 2 (bad input)."""
    import importlib

    driver = importlib.import_module(f"experiments.{module}")
    cls = next(c for c in vars(driver).values() if getattr(c, "name", None) == module)
    argv = ["--out", str(tmp_path), "--estimate", *(a for s in settings for a in ("--set", s))]
    assert main(cls, argv) == 2
    return capsys.readouterr().err.strip()

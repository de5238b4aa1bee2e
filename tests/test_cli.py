"""CLI contract: invalid input exits 2 with one line on stderr, and nothing runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "executive.cli", *args], capture_output=True, text=True, timeout=120
    )


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "--objects", "zero"], "--objects: not an integer: 'zero'"),
        (["run", "--objects", "0"], "--objects: must be >= 1"),
        (["run", "--method", "teleport"], "--method: invalid choice"),
        (["run", "--driver", "ur7"], "--driver: invalid choice"),
        (["run", "--bogus"], "unrecognized arguments: --bogus"),
        ([], "the following arguments are required: command"),
    ],
)
def test_bad_flags_exit_2_with_one_line(args: list[str], needle: str) -> None:
    result = _run(*args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert needle in lines[0]
    assert "Traceback" not in result.stderr


def test_bad_config_file_exits_2(tmp_path: Path) -> None:
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("robot:\n  push_speed_mps: 0\n")
    result = _run("run", "--config", str(cfg))
    assert result.returncode == 2
    assert result.stderr.strip() == (
        "executive: invalid config: robot.push_speed_mps: Input should be greater than 0"
    )
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("scenario:\n  n_object: 4\n")
    result = _run("run", "--config", str(unknown))
    assert result.returncode == 2
    assert "scenario.n_object: unknown key" in result.stderr


def test_bad_tree_file_exits_2(tmp_path: Path) -> None:
    tree = tmp_path / "tree.yaml"
    tree.write_text("name: broken\nroot:\n  type: Teleport\n")
    result = _run("run", "--tree", str(tree), "--objects", "3")
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1
    assert "Teleport" in result.stderr
    missing = _run("run", "--tree", str(tmp_path / "nope.yaml"))
    assert missing.returncode == 2 and "no such file" in missing.stderr

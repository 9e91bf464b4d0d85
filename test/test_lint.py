"""ruff (pyflakes, pycodestyle, pydocstyle presence; pyproject.toml) finds nothing in the code."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _ruff(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


def test_ruff_finds_nothing() -> None:
    done = _ruff("delan_ros", "test", "bench")
    assert done.returncode == 0, done.stdout + done.stderr


def test_ruff_reads_the_project_settings(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text('"""A module."""\n\nimport os\n\nx = "' + "y" * 130 + '"\n')
    done = _ruff("--config", str(ROOT / "pyproject.toml"), str(bad), cwd=tmp_path)
    assert done.returncode == 1
    assert "F401" in done.stdout and "E501" in done.stdout, done.stdout
    (tmp_path / "undocumented.py").write_text("class Thing:\n    pass\n")
    done = _ruff("--config", str(ROOT / "pyproject.toml"), str(tmp_path / "undocumented.py"), cwd=tmp_path)
    assert "D100" in done.stdout and "D101" in done.stdout, done.stdout

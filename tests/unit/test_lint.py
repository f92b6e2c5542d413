"""ruff and mypy are clean, as configured in pyproject.toml."""

import subprocess
import sys
from pathlib import Path

import pytest

from tests import layering

ROOT = Path(__file__).parents[2]


def test_ruff_is_clean():
    res = subprocess.run([sys.executable, "-m", "ruff", "check", "."], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr


def installed_layout(tmp: Path) -> Path:
    """The package as it is installed, as a tree of links into the source folders."""
    dirs = layering.package_dirs(ROOT)
    for name, folder in sorted(dirs.items()):
        target = tmp.joinpath(*name.split("."))
        target.mkdir(parents=True, exist_ok=True)
        for entry in folder.iterdir():
            if entry.name != "__pycache__" and entry not in dirs.values():
                (target / entry.name).symlink_to(entry)
    return tmp


@pytest.mark.slow
def test_mypy_is_clean(tmp_path):
    tree = installed_layout(tmp_path)
    cmd = [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"),
           "--cache-dir", str(tmp_path / ".mypy_cache"), "-p", "etc_cosim"]
    res = subprocess.run(cmd, cwd=tree, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr

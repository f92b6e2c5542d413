"""What a user installs, and what a user meets: one import package, `etc_cosim`, in both install
modes; child processes that the working directory cannot hijack; progress only on a terminal."""

from __future__ import annotations

import json
import os
import pty
import select
import subprocess
import sys
import time
import venv
from pathlib import Path

import pytest

from etc_cosim import config
from etc_cosim.shell.reference import run_memory
from tests.helpers import counters

ROOT = Path(__file__).parents[2]
BARE = ("common", "plant", "observer", "controller", "helpers", "tests")

# Run in the new environment from a neutral folder: what imports, and what the install holds.
PROBE = f"BARE = {BARE!r}" + """
import importlib.metadata as md, importlib.util as iu, json
files = [str(f) for f in md.files("etc-cosim")]
tops = sorted({f.split("/")[0] for f in files if f.endswith("/__init__.py")})
mapped = sorted({f.split("/")[0] for f in files if f.endswith(".py") and "/" in f})
import etc_cosim.plant.node, etc_cosim.shell.cli
print(json.dumps({"bare": {n: iu.find_spec(n) is not None for n in BARE},
                  "tops": tops, "mapped": mapped,
                  "plant": etc_cosim.plant.node.__file__}))
"""


@pytest.mark.slow
@pytest.mark.xdist_group("install")   # one at a time: both build in the tree (build/, egg-info)
@pytest.mark.parametrize("editable", [False, True], ids=["pip install .", "pip install -e ."])
def test_the_install_holds_one_top_level_package(tmp_path, editable):
    env_dir = tmp_path / "venv"
    venv.create(env_dir, system_site_packages=True, with_pip=True)   # dependencies from here
    py = env_dir / "bin" / "python"
    target = ["-e", str(ROOT)] if editable else [str(ROOT)]
    subprocess.run([py, "-m", "pip", "install", "-q", "--no-deps", *target], check=True,
                   capture_output=True, timeout=300, cwd=tmp_path)
    res = subprocess.run([py, "-c", PROBE], cwd=tmp_path, capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 0, res.stderr
    found = json.loads(res.stdout)
    assert not any(found["bare"].values()), found["bare"]
    if editable:
        assert Path(found["plant"]) == ROOT / "plant" / "node.py"
    else:
        assert found["tops"] == ["etc_cosim"]
        assert found["mapped"] == ["etc_cosim"]
        assert Path(found["plant"]).is_relative_to(env_dir)


@pytest.mark.slow
def test_a_folder_holding_packages_of_the_same_names_cannot_hijack_a_run(tmp_path):
    """`etc-cosim run` started in a folder with a `common/` and an `etc_cosim/` that raise on
    import still runs the scenario over Zenoh, with the same counters as the reference run."""
    for name in ("common", "etc_cosim", "plant"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text(f"raise SystemExit('hijacked by ./{name}')\n")
    sets = ["run.duration_s=1"]
    res = subprocess.run(["etc-cosim", "run", "--set", sets[0], "--json", "r.json", "--quiet"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "hijacked" not in res.stdout + res.stderr
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["scenario"]["transport"] == "zenoh"
    assert counters(rep) == counters(run_memory(config.load(None, sets)).report)


def _on_a_terminal(args: list[str], timeout_s: float = 120) -> tuple[int, str]:
    """Run `etc-cosim ARGS` with stdout and stderr on a pseudo-terminal; its exit code and text."""
    leader, follower = pty.openpty()
    proc = subprocess.Popen(["etc-cosim", *args], stdin=subprocess.DEVNULL, stdout=follower,
                            stderr=follower, close_fds=True)
    os.close(follower)
    out = b""
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([leader], [], [], 0.5)
            if ready:
                try:
                    chunk = os.read(leader, 65536)
                except OSError:   # the terminal closed: every writer has exited
                    break
                if not chunk:
                    break
                out += chunk
            elif proc.poll() is not None:
                break
        return proc.wait(timeout=10), out.decode(errors="replace")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(leader)


@pytest.mark.slow
@pytest.mark.parametrize(("transport", "duration_s"), [("memory", 20), ("zenoh", 3)])
def test_run_shows_progress_on_a_terminal_and_only_there(tmp_path, transport, duration_s):
    """Long enough to take more than the progress line's first 0.25 s."""
    args = ["run", "--transport", transport, "--set", f"run.duration_s={duration_s}"]
    code, text = _on_a_terminal(args)
    assert code == 0, text
    assert f"/{duration_s * 1000:,} samples" in text and "x real time" in text, text
    assert "ETM-p events" in text            # the report follows the progress line

    code, text = _on_a_terminal([*args, "--quiet"])
    assert code == 0 and "samples" not in text, text

    piped = subprocess.run(["etc-cosim", *args], capture_output=True, text=True, timeout=120)
    assert piped.returncode == 0
    assert "x real time" not in piped.stdout + piped.stderr


def test_the_module_runs_as_the_command():
    res = subprocess.run([sys.executable, "-P", "-m", "etc_cosim", "--version"],
                         capture_output=True, text=True, timeout=60, cwd="/")
    assert res.returncode == 0 and res.stdout.startswith("etc-cosim "), res

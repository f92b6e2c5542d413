"""The container commands of docs/containers.md ("Running it"), run as the docs type them, with
compose v2 and with compose 1.29, on an engine that has no image of ours yet.

The commands are read from the docs' code blocks, so the test and the docs cannot drift. What
the test changes, and only that: the project's name (`-p etc-cosim`, so that it collides with
no one's), `docker-compose` for `docker compose` with compose 1.29 (as the docs say to type),
and the documented settings of the environment (`ETC_COSIM_ROUTER_PORT` a free port,
`ETC_COSIM_DURATION_S` a 3 s run, `ETC_COSIM_IMAGE` a tag of its own, absent from the engine
before, removed after). The commands run in a copy of the repository in a temporary folder, so
`docker/certs` and `docker/out` are that copy's.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.container import compose as dc
from tests.helpers import assert_bitwise_equal, log_problems

pytestmark = pytest.mark.docker

SET_UP, BLOCKS = dc.DOC_SET_UP, dc.DOC_BLOCKS
DURATION_S = 3
PROJECT = re.compile(r"(?<=\s)-p etc-cosim(?=\s)")


def as_the_test_types(command: str, tool: dc.Compose, project: str) -> str:
    """The documented command with this test's project name, and `docker-compose` for 1.29."""
    if "docker compose " in command:
        assert PROJECT.search(command), f"a compose command without `-p etc-cosim`: {command}"
        command = PROJECT.sub(f"-p {project}", command)
        if tool.argv == ("docker-compose",):
            command = command.replace("docker compose ", "docker-compose ")
    return command


def _copy_of_the_repository(dest: Path) -> Path:
    """The files git knows of (tracked or not ignored), else the whole tree without caches."""
    try:
        files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others",
                                "--exclude-standard"], cwd=dc.ROOT, check=True,
                               capture_output=True, timeout=60).stdout.decode().split("\0")
    except (OSError, subprocess.CalledProcessError):
        shutil.copytree(dc.ROOT, dest, ignore=shutil.ignore_patterns(
            ".git", "__pycache__", "*.egg-info", "certs", "out"))
        return dest
    for name in filter(None, files):
        src = dc.ROOT / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)
    return dest


class Shell:
    """Runs commands one after the other as typed into one shell: each in its own bash, which
    starts from the exports the one before left (so `export X=...` carries on)."""

    def __init__(self, cwd: Path, env: dict[str, str]) -> None:
        self.cwd, self.env = cwd, env
        self.state = cwd.parent / "shell.env"
        self.state.write_text("")

    def run(self, command: str, timeout: float) -> subprocess.CompletedProcess:
        state = shlex.quote(str(self.state))
        script = f". {state}\n{command}\nstatus=$?\nexport -p > {state}\nexit $status\n"
        return subprocess.run(["bash", "-c", script], cwd=self.cwd, env=self.env, text=True,
                              capture_output=True, timeout=timeout)


def _environment(port: int, image: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("ETC_COSIM_")}
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env.update(ETC_COSIM_ROUTER_PORT=str(port), ETC_COSIM_DURATION_S=str(DURATION_S),
               ETC_COSIM_IMAGE=image)
    return env


def _official_images_problem() -> str | None:
    """None when the engine has (or can pull) the official images the registry block uses."""
    for ref in (dc.OFFICIAL_ROUTER, dc.OFFICIAL_PYTHON):
        if dc.image_present(ref):
            continue
        try:
            res = subprocess.run(["docker", "pull", ref], capture_output=True, text=True,
                                 timeout=300)
        except subprocess.TimeoutExpired:
            return f"`docker pull {ref}` took over 300 s"
        if res.returncode != 0:
            return f"`docker pull {ref}` failed: {res.stderr.strip().splitlines()[-1:]}"
    return None


def _outputs(out: Path, monitored: bool) -> list[Path]:
    return [out / "report.json", out / "trace.npz", *([out / "run.rrd"] if monitored else [])]


def _stamps(paths: list[Path]) -> list[int | None]:
    return [p.stat().st_mtime_ns if p.exists() else None for p in paths]


def _check_run(out: Path, monitored: bool, log: str) -> dict:
    """The outputs of one `compose up`: the trace equals the memory run bit for bit, the
    counters agree, no service logged an error; with the monitor, run.rrd has every sample."""
    report, trace = json.loads((out / "report.json").read_text()), dc.load_trace(out)
    mem = dc.memory_run("paper.toml", DURATION_S)
    assert report["samples"] == mem.report["samples"], f"{report['samples']}:\n{log[-4000:]}"
    assert_bitwise_equal(mem.trace, trace)
    assert dc.fixed_counters(report) == dc.fixed_counters(mem.report)
    assert log_problems(log) == []
    if monitored:
        monitor_log = "\n".join(line for line in log.splitlines()
                                if re.match(r"(\x1b\[[0-9;]*m)*monitor[-_]1 ", line))
        dc.check_recording(out / "run.rrd", report, monitor_log)
    return report


@pytest.mark.parametrize("block", list(BLOCKS))
@pytest.mark.parametrize("major", ["2", "1"], ids=["compose-v2", "compose-v1.29"])
def test_the_documented_commands_run_as_typed_on_an_engine_without_our_image(
        engine, tools, major, block, tmp_path):
    if os.geteuid() != 0:
        pytest.skip("the documented commands chown to the image's user (and debootstrap): root")
    if block == "registry" and (problem := _official_images_problem()):
        pytest.skip(f"no official images: {problem}")
    tool = dc.compose_tool(tools, major)
    name = f"etcdoc{os.getpid()}{block.replace('-', '')}{major}"
    image = f"etc-cosim:{name}"
    assert not dc.image_present(image)
    tree = _copy_of_the_repository(tmp_path / "repo")
    shell = Shell(tree, _environment(dc.free_port(), image))
    commands = [as_the_test_types(c, tool, name)
                for c in dc.doc_commands(SET_UP) + dc.doc_commands(BLOCKS[block])]
    ups = [c for c in commands if re.search(r"\bcompose .*\bup\b", c)]
    assert ups and any("--build" in c for c in ups) and any("--profile monitor" in c for c in ups)
    try:
        out = tree / "docker" / "out"
        for command in commands:
            monitored = "--profile monitor" in command
            before = _stamps(_outputs(out, monitored))
            t0 = time.monotonic()
            res = shell.run(command, timeout=900)
            print(f"{tool.label} {block}: {time.monotonic() - t0:5.1f} s  {command}")
            assert res.returncode == 0, \
                f"`{command}` exited {res.returncode}:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
            if command in ups:
                after = _stamps(_outputs(out, monitored))
                assert all(a is not None and a != b for a, b in zip(after, before, strict=True)), \
                    f"`{command}` did not write {[p.name for p in _outputs(out, monitored)]}"
                report = _check_run(out, monitored, res.stdout)
                print(f"  plant wall time {report['wall_time_s']:.2f} s")
            elif command.startswith("cat docker/out/report.json"):
                assert json.loads(res.stdout) == json.loads(
                    (tree / "docker" / "out" / "report.json").read_text())
        left = subprocess.run(["docker", "ps", "-a", "-q", "--filter",
                               f"label=com.docker.compose.project={name}"],
                              capture_output=True, text=True, timeout=60).stdout.split()
        assert left == [], "containers left after the documented `down`"
    finally:
        files = [a for f in ("compose.yaml", "compose.local-router.yaml")
                 for a in ("-f", str(tree / "docker" / f))]
        subprocess.run([*tool.argv, "-p", name, *files, "--profile", "monitor", "down",
                        "--volumes", "--remove-orphans"], env=shell.env, capture_output=True,
                       timeout=180)
        dc.remove_image(image, prune=False)   # its layers stay as the next run's build cache
        # compose v2 labels each service's build with the service, so the one tag moved through
        # one image per service (the same layers); those it left untagged are this project's
        subprocess.run(["docker", "image", "prune", "--force", "--filter",
                        f"label=com.docker.compose.project={name}"], capture_output=True,
                       timeout=120)

"""A Docker engine, our image and compose projects, for tests/container/ and bench/containers.py.

Everything runs `docker/compose.yaml` itself, through the compose tools found on PATH (compose
v2 as `docker compose`, 1.29 as `docker-compose`), with one generated override file per
project that only says what a test changes: the image tag, where the certificates and the
outputs live on this machine, and extra flags (a shorter run, another scenario) appended to the
roles' own commands. Where the official images are not in the engine (no registry to pull
from), the image is built on the stand-in base of `docker/stand-in-base.sh` and the router is
the one of `docker/compose.local-router.yaml`. Every project, container, network and image made
here has a name unique to this process and is removed by `down` / `remove_image`.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from etc_cosim.shell.launch import free_port

ROOT = Path(__file__).parents[2]
DOCKER = ROOT / "docker"
COMPOSE_FILE = DOCKER / "compose.yaml"
LOCAL_ROUTER_FILE = DOCKER / "compose.local-router.yaml"
STAND_IN_SCRIPT = DOCKER / "stand-in-base.sh"
OFFICIAL_PYTHON = "python:3.11-slim"
OFFICIAL_ROUTER = yaml.safe_load(COMPOSE_FILE.read_text())["services"]["router"]["image"]
STAND_IN_PYTHON = "etc-cosim-base:3.11-bookworm"
IMAGE_UID = 10001                 # the image's user (docker/Dockerfile), who reads /certs
RUN_ID = "docker"                 # the compose file's run id
ROLES = ("plant", "observer", "controller", "monitor")
NO_ENGINE_ENV = "ETC_COSIM_NO_DOCKER"   # .ci/run puts here why it could not provide an engine
DOC = ROOT / "docs" / "containers.md"   # its "Running it" has the commands a user types
DOC_SET_UP = "The certificates"
DOC_BLOCKS = {"registry": "With an image registry", "no-registry": "Without an image registry"}

_serial = itertools.count()


def _run(argv: list[str], timeout: float = 60, **kw: Any) -> subprocess.CompletedProcess:
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout, **kw)


def doc_commands(heading: str, doc: str | None = None) -> list[str]:
    """The commands of the first ```sh block under `### heading`: one per logical line (a line
    ending in a backslash goes on), blank lines and whole-line comments left out."""
    text = DOC.read_text() if doc is None else doc
    m = re.search(rf"^### {re.escape(heading)}\n(.*?)(?=^#{{1,3}} )", text + "\n# end", re.M | re.S)
    assert m, f"docs/containers.md has no section `### {heading}`"
    block = re.search(r"^```sh\n(.*?)^```$", m.group(1), re.M | re.S)
    assert block, f"docs/containers.md: no ```sh block under `### {heading}`"
    commands: list[str] = []
    for line in re.sub(r"\\\n", " ", block.group(1)).splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            commands.append(line)
    return commands


def engine_problem() -> str | None:
    """Why no Docker engine can be used here, or None when one answers."""
    if os.environ.get(NO_ENGINE_ENV):
        return os.environ[NO_ENGINE_ENV]
    if shutil.which("docker") is None:
        return "no docker client on PATH"
    try:
        res = _run(["docker", "info", "--format", "{{.ServerVersion}}"], timeout=30)
    except subprocess.TimeoutExpired:
        return "`docker info` did not answer within 30 s"
    if res.returncode != 0:
        return f"none answers: {res.stderr.strip() or res.stdout.strip()}"
    return None


@dataclass(frozen=True)
class Compose:
    """One compose implementation: how to call it and its version."""
    argv: tuple[str, ...]
    version: str

    @property
    def label(self) -> str:
        return f"compose-{self.version}"


def compose_tools() -> list[Compose]:
    """The compose implementations on PATH, one per version (v2 plugin first)."""
    found: dict[str, Compose] = {}
    for argv in (("docker", "compose"), ("docker-compose",)):
        if shutil.which(argv[0]) is None:
            continue
        try:
            res = _run([*argv, "version", "--short"], timeout=30)
        except subprocess.TimeoutExpired:
            continue
        version = res.stdout.strip().lstrip("v")
        if res.returncode == 0 and version and version not in found:
            found[version] = Compose(argv, version)
    return list(found.values())


def compose_tool(tools: list[Compose], major: str) -> Compose:
    """The compose tool of that major version (2: `docker compose`, 1: 1.29), or a skip."""
    for t in tools:
        if t.version.split(".")[0] == major:
            return t
    import pytest

    pytest.skip(f"no compose {major}.x on PATH (found {[t.version for t in tools]})")


def image_present(ref: str) -> bool:
    return _run(["docker", "image", "inspect", ref]).returncode == 0


def python_image() -> str:
    """The base image to build on: the official one if the engine has it, else the stand-in
    (built once by docker/stand-in-base.sh, then kept as a cache)."""
    if image_present(OFFICIAL_PYTHON):
        return OFFICIAL_PYTHON
    res = _run(["bash", str(STAND_IN_SCRIPT), STAND_IN_PYTHON], timeout=600)
    if res.returncode != 0:
        raise RuntimeError(f"docker/stand-in-base.sh failed:\n{res.stdout}\n{res.stderr}")
    return STAND_IN_PYTHON


def remove_image(tag: str, prune: bool = True) -> None:
    """Remove the tag; with prune=False its untagged parent layers (the legacy builder's cache,
    compose 1.29's) stay for the next build."""
    _run(["docker", "image", "rm", "--force", *([] if prune else ["--no-prune"]), tag],
         timeout=120)


def make_certs(folder: Path) -> Path:
    """The compose file's secure set-up, as docs/containers.md has it: `etc-cosim certs DIR --san
    router --san router2`, both routers' configs for zenohd, and the image's user owning it all."""
    from etc_cosim.shell.launch import ETC_COSIM

    for args in (["certs", str(folder), "--san", "router", "--san", "router2"],
                 ["router-config", "--certs-dir", "/certs", "--listen", "tls/0.0.0.0:7447",
                  "--out", str(folder / "router.json5")],
                 ["router-config", "--certs-dir", "/certs", "--listen", "tls/0.0.0.0:7447",
                  "--connect", "tls/router:7447", "--out", str(folder / "router2.json5")]):
        subprocess.run([*ETC_COSIM, *args], check=True, capture_output=True, timeout=60)
    _chown_tree(folder)
    return folder


def _chown_tree(folder: Path) -> None:
    for p in (folder, *folder.rglob("*")):
        _give(p)


def _give(path: Path) -> None:
    """Let the image's user read (and, for folders, write) `path`: its owner when we are root,
    else open permissions."""
    try:
        os.chown(path, IMAGE_UID, -1)
    except PermissionError:
        path.chmod(0o777 if path.is_dir() else 0o644)


@dataclass
class Project:
    """One compose project of docker/compose.yaml, with its own name, router port and folders."""
    tool: Compose
    image: str                              # our image's tag
    workdir: Path                           # holds certs/, out/ and the override file
    certs: Path
    local_router: bool = True               # docker/compose.local-router.yaml
    role_args: list[str] = field(default_factory=list)   # appended to every role's command
    scenario: str | None = None             # another scenario file of the image's /app/scenarios
    monitor: bool = False                   # the monitor profile
    services: dict[str, dict[str, Any]] = field(default_factory=dict)  # more, per service
    name: str = ""
    port: int = 0

    def __post_init__(self) -> None:
        self.name = self.name or f"etcct{os.getpid()}n{next(_serial)}"
        self.port = self.port or free_port()
        self.out = self.workdir / "out"
        self.out.mkdir(parents=True, exist_ok=True)
        _give(self.out)
        self.override = self.workdir / f"{self.name}.override.yaml"
        self.override.write_text(yaml.safe_dump(self._override()))

    def _override(self) -> dict[str, Any]:
        services = yaml.safe_load(COMPOSE_FILE.read_text())["services"]
        out: dict[str, Any] = {}
        for name, svc in services.items():
            s: dict[str, Any] = {"volumes": [_local(v, self.certs, self.out)
                                             for v in svc.get("volumes", [])]}
            if name not in ("router", "router2") or self.local_router:
                s["image"] = self.image
            if name in ROLES:
                cmd = list(svc["command"])
                if self.scenario:
                    cmd[cmd.index("--scenario") + 1] = f"/app/scenarios/{self.scenario}"
                s["command"] = cmd + self.role_args
            out[name] = {**s, **self.services.get(name, {})}
        return {"services": out}

    # -- compose -----------------------------------------------------------------------------

    def argv(self, *args: str) -> list[str]:
        files = [COMPOSE_FILE, *([LOCAL_ROUTER_FILE] if self.local_router else []), self.override]
        return [*self.tool.argv, "-p", self.name, *(a for f in files for a in ("-f", str(f))),
                *(["--profile", "monitor"] if self.monitor else []), *args]

    def env(self, python_image: str | None = None) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if not k.startswith("ETC_COSIM_")}
        env.update(ETC_COSIM_ROUTER_PORT=str(self.port),
                   ETC_COSIM_MONITOR="1" if self.monitor else "0")
        if python_image:
            env["ETC_COSIM_PYTHON_IMAGE"] = python_image
        return env

    def compose(self, *args: str, timeout: float = 300,
                python_image: str | None = None) -> subprocess.CompletedProcess:
        return _run(self.argv(*args), timeout=timeout, env=self.env(python_image))

    def build(self, python_image: str) -> None:
        """`compose build` of one role's service: docker/Dockerfile, tagged `self.image`."""
        res = self.compose("build", "plant", timeout=900, python_image=python_image)
        if res.returncode != 0:
            raise RuntimeError(f"compose build failed:\n{res.stdout[-4000:]}\n{res.stderr[-4000:]}")

    def up(self, timeout: float = 300) -> subprocess.CompletedProcess:
        """The documented run: `up --exit-code-from plant`, in the foreground."""
        return self.compose("up", "--no-build", "--exit-code-from", "plant", timeout=timeout)

    def up_detached(self) -> None:
        res = self.compose("up", "--no-build", "-d")
        if res.returncode != 0:
            raise RuntimeError(f"compose up -d failed:\n{res.stdout}\n{res.stderr}")

    def container(self, service: str) -> str:
        res = self.compose("ps", "-a", "-q", service)
        cid = res.stdout.strip()
        if res.returncode != 0 or not cid:
            raise RuntimeError(f"no container for {service}: {res.stderr}")
        return cid

    def wait(self, service: str, timeout_s: float) -> int:
        """Wait for a service's container to exit; its exit code."""
        res = _run(["docker", "wait", self.container(service)], timeout=timeout_s)
        return int(res.stdout.strip())

    def logs(self, service: str) -> str:
        res = self.compose("logs", "--no-color", service)
        return res.stdout + res.stderr

    def down(self) -> None:
        self.compose("down", "--volumes", "--remove-orphans", "--timeout", "20", timeout=180)

    # -- results ---------------------------------------------------------------------------

    def report(self) -> dict[str, Any]:
        return json.loads((self.out / "report.json").read_text())

    def trace(self) -> dict[str, Any]:
        return load_trace(self.out)

    def endpoint(self) -> str:
        """The router as this machine reaches it (the published port)."""
        return f"tls/127.0.0.1:{self.port}"


def load_trace(out: Path) -> dict[str, Any]:
    """The trace.npz the plant wrote to the folder of /out."""
    import numpy as np

    with np.load(out / "trace.npz") as data:
        return {k: data[k] for k in data.files}


REPEATS = ("resent_messages", "deduplicated_messages")


def fixed_counters(report: dict[str, Any]) -> dict[str, Any]:
    """tests.helpers.counters without the repeats: in lockstep the plant publishes again what is
    unanswered after 0.2 s of silence (docs/choices.md), which a loaded machine's stalls cause
    now and then; the repeats change no sample (the trace says so), only these two counts."""
    from tests.helpers import counters

    out = counters(report)
    out["links"] = {name: {k: v for k, v in link.items() if k not in REPEATS}
                    for name, link in out["links"].items()}
    return out


def memory_run(scenario: str, duration_s: float) -> Any:
    """The memory run of a scenario of scenarios/ with the compose file's run id: the
    reference a run in containers must equal bit for bit."""
    from etc_cosim import config
    from etc_cosim.shell.reference import run_memory

    sc = config.load(ROOT / "scenarios" / scenario,
                     [f"run.duration_s={duration_s}", f'run.run_id="{RUN_ID}"'])
    return run_memory(sc)


def check_recording(rrd: Path, report: dict[str, Any], monitor_log: str | None = None) -> None:
    """The monitor's recording has one row per sample for every joint entity (the ground truth
    included), one per link message sent and per arm update, one per trigger event; and, given
    the monitor's log, its recount of the links agrees with the nodes'."""
    from collections import Counter

    import pytest

    rr_chunk = pytest.importorskip("rerun.chunk")
    rows: Counter = Counter()
    for chunk in rr_chunk.RrdReader(str(rrd)).stream():
        if not chunk.is_static:
            rows[chunk.entity_path] += chunk.num_rows
    samples = report["samples"][0]
    # a message the plant published again (the 0.2 s re-publish) is a repeat: the monitor
    # records it once, as the nodes count it once

    def every_sample(path: str) -> None:
        assert rows[path] == samples, f"{path}: {rows[path]} rows for {samples} samples"

    for j in (1, 2):
        for name in ("q", "x_d", "e_p", "e_nu", "tau", "w", "w_hat", "w_err"):
            every_sample(f"/joint/{j}/{name}")
        for name in ("etm_p", "etm_nu"):
            assert rows[f"/events/{name}/{j}"] == report["triggers"][name]["events"][j - 1]
    for link in ("measurement", "estimate", "sample", "command"):
        every_sample(f"/links/{link}/sent")
    for path in ("/arm/links", "/arm/joints", "/arm/tip_path", "/arm/desired_tip"):
        every_sample(path)
    if monitor_log is not None:
        plain = re.sub(r"\x1b\[[0-9;]*m", "", monitor_log)
        table = [line for line in plain.splitlines()
                 if any(f" {k} " in f" {line.split('|')[-1].strip()} "
                        for k in ("measurement", "estimate", "sample", "command"))]
        assert len(table) == 4, table
        for line in table:
            # link, heard messages and bytes, the nodes' messages and bytes, agree (a repeat is
            # heard but counted apart, as the nodes count it)
            link, heard, _, sent, _, *agree = line.split("|")[-1].split()
            assert agree == ["yes"] and heard == sent, line


def _local(volume: str, certs: Path, out: Path) -> str:
    """A volume of the compose file with this machine's folder for ./certs and ./out."""
    host, _, rest = volume.partition(":")
    swap = {"./certs": str(certs), "./out": str(out)}
    return f"{swap.get(host, host)}:{rest}"


def wait_for(predicate: Any, timeout_s: float, what: str, poll_s: float = 0.05) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(poll_s)

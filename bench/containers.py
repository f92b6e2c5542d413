"""The secure topology in containers (docker/compose.yaml) against the same topology run locally.

    python bench/containers.py [--runs 3] [--duration-s 10] [--full-runs 1]
                               [--variant containers-unpinned ...]

Both sides are the paper's scenario with mutual TLS, every role in client mode through one
router, and the router's access control: locally `etc-cosim run --secure DIR` (router and roles
as processes of this machine), in containers `docker compose up --exit-code-from plant` of
docker/compose.yaml (one container per role, the plant and observer sharing a network
namespace, the bridge network between them and the router). Runs are interleaved (local,
containers, the optional variants, repeated) so that machine noise hits all alike; then
`--full-runs` more rounds of the full 40 s scenario. Printed per run: the plant's own wall time
(first sample to last, as in the report) and the CPU seconds of everything the run started (the
local processes; all containers of the engine's cgroup); then medians and containers/local
ratios. Needs a Docker engine and a compose tool, as tests/container/ does; the image is built
from docker/Dockerfile (on the stand-in base where python:3.11-slim is not in the engine) and
removed at the end.

Diagnostic variants (what was measured to find where the time went):

    containers-unpinned      the roles with --no-pin (the compose file before it pinned them)
    containers-probe-true    healthchecks that only run /bin/true (the cost of our probe)
    containers-host-network  every container on the host's network (no bridge, no NAT)
    local-unpinned           the local run with --no-pin
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1]))   # tests.container.compose, from a checkout

import yaml

from etc_cosim.security.certs import make_all
from etc_cosim.shell.launch import ETC_COSIM, free_port
from tests.container import compose as dc

ROLES = ("plant", "observer", "controller")
DOCKER_CGROUP = Path("/sys/fs/cgroup/cpuacct/docker/cpuacct.usage")   # cgroup v1, cgroupfs


def _containers_cpu_s() -> float:
    try:
        return int(DOCKER_CGROUP.read_text()) * 1e-9
    except OSError:
        return math.nan


def run_local(certs: Path, duration_s: float, extra: list[str]) -> tuple[float, float]:
    """(plant wall time, CPU seconds of the router and the roles)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.json"
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        res = subprocess.run([*ETC_COSIM, "run", "--secure", str(certs), *extra, "--set",
                              f"run.duration_s={duration_s}", "--quiet", "--json", str(out)],
                             capture_output=True, text=True, timeout=900)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if res.returncode != 0:
            print(f"  local run failed: {res.stderr.strip().splitlines()[-1:]}")
            return math.nan, math.nan
        cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
        return float(json.loads(out.read_text())["wall_time_s"]), cpu


def _project(variant: str, tool: dc.Compose, image: str, work: Path, certs: Path,
             local_router: bool, duration_s: float) -> dc.Project:
    args = ["--set", f"run.duration_s={duration_s}"]
    services: dict[str, dict] = {}
    port = free_port()
    if variant == "containers-unpinned":
        args.append("--no-pin")
    elif variant == "containers-probe-true":
        services = {r: {"healthcheck": {"test": ["CMD", "true"]}} for r in ROLES}
    elif variant == "containers-host-network":   # no bridge: the router on a loopback port
        local = f"tls/127.0.0.1:{port}"
        compose = yaml.safe_load(dc.COMPOSE_FILE.read_text())["services"]
        services = {r: {"network_mode": "host", "healthcheck": {"test": ["CMD", "true"]},
                        "command": [local if x == "tls/router:7447" else x
                                    for x in compose[r]["command"]] + args} for r in ROLES}
        services["router"] = {"network_mode": "host",
                              "command": ["router", "--listen", local, "--secure", "/certs"]}
    return dc.Project(tool, image, work, certs, local_router, args, services=services, port=port)


def run_containers(variant: str, tool: dc.Compose, image: str, work: Path, certs: Path,
                   local_router: bool, duration_s: float) -> tuple[float, float]:
    p = _project(variant, tool, image, work, certs, local_router, duration_s)
    try:
        before = _containers_cpu_s()
        res = p.up(timeout=900)
        cpu = _containers_cpu_s() - before
        if res.returncode != 0:
            print(f"  {variant} failed: {res.stdout[-500:]} {res.stderr[-500:]}")
            return math.nan, math.nan
        return float(p.report()["wall_time_s"]), cpu
    finally:
        p.down()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--duration-s", type=float, default=10.0)
    ap.add_argument("--full-runs", type=int, default=1, help="rounds of the full 40 s scenario")
    ap.add_argument("--variant", action="append", default=[],
                    choices=["containers-unpinned", "containers-probe-true",
                             "containers-host-network", "local-unpinned"])
    a = ap.parse_args()
    problem = dc.engine_problem()
    tools = dc.compose_tools() if problem is None else []
    if problem or not tools:
        sys.exit(f"bench/containers.py: {problem or 'no compose tool on PATH'}")
    tool = tools[0]
    work = Path(tempfile.mkdtemp(prefix="etc-bench-"))
    certs = dc.make_certs(work / "certs")
    local_certs = work / "local-certs"
    make_all(local_certs)
    local_router = not dc.image_present(dc.OFFICIAL_ROUTER)
    image = f"etc-cosim:bench{os.getpid()}"
    base = dc.python_image()
    t0 = time.monotonic()
    dc.Project(tool, image, work / "build", certs, local_router).build(base)
    router = "etc-cosim router (compose.local-router.yaml)" if local_router else dc.OFFICIAL_ROUTER
    print(f"{' '.join(tool.argv)} {tool.version}; image {image} on {base} built in "
          f"{time.monotonic() - t0:.0f} s; router: {router}")
    variants = ["local", "containers", *a.variant]
    try:
        for label, duration, rounds in (("short", a.duration_s, a.runs),
                                        ("full", 40.0, a.full_runs)):
            if rounds <= 0:
                continue
            walls: dict[str, list[tuple[float, float]]] = {v: [] for v in variants}
            for i in range(rounds):
                for v in variants:
                    if v.startswith("local"):
                        r = run_local(local_certs, duration,
                                      ["--no-pin"] if v == "local-unpinned" else [])
                    else:
                        r = run_containers(v, tool, image, work / f"{v}-{label}-{i}", certs,
                                           local_router, duration)
                    walls[v].append(r)
                print(f"{duration:g} s, round {i + 1}: " + ", ".join(
                    f"{v} {w[-1][0]:.2f} s ({w[-1][1]:.1f} CPU s)" for v, w in walls.items()),
                    flush=True)
            _summary(walls, duration, rounds)
    finally:
        dc.remove_image(image)


def _summary(walls: dict[str, list[tuple[float, float]]], duration_s: float, rounds: int) -> None:
    samples = round(duration_s / 0.001)
    ok = {v: [w for w in ws if not math.isnan(w[0])] for v, ws in walls.items()}
    if not ok["local"]:
        print("  every local run failed")
        return
    local = statistics.median(w[0] for w in ok["local"])
    print(f"\n{samples} samples ({duration_s:g} s), median of {rounds}:")
    for v, ws in ok.items():
        if not ws:
            print(f"  {v:26} every run failed")
            continue
        med = statistics.median(w[0] for w in ws)
        cpu = statistics.median(w[1] for w in ws)
        failed = len(walls[v]) - len(ws)
        name = v if not failed else f"{v} ({failed} failed)"
        print(f"  {name:26} {med:7.2f} s  {1e6 * med / samples:6.1f} us/sample  "
              f"{cpu:6.1f} CPU s  ratio to local {med / local:.2f}")
    print()


if __name__ == "__main__":
    main()

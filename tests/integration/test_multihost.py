"""Three hosts on one machine: Linux network namespaces joined by veth pairs.

`robot` (plant and observer, one network namespace as in the compose file), `remote` (the
controller) and `fabric` (the router); the roles run the very commands of docker/compose.yaml.
Addresses are private to the namespaces this test creates and removes.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from etc_cosim import config
from etc_cosim.outputs import interfaces as wire
from etc_cosim.security import certs
from etc_cosim.shell.reference import run_memory
from tests.helpers import assert_bitwise_equal, counters

ROOT = Path(__file__).parents[2]
SERVICES = yaml.safe_load((ROOT / "docker" / "compose.yaml").read_text())["services"]
TAG = f"{os.getpid() % 100000}"
NS = {"fabric": f"etcf{TAG}", "robot": f"etcr{TAG}", "remote": f"etcc{TAG}"}
# (host, host interface, host address, fabric interface, fabric address)
LINKS = [("robot", f"vr{TAG}", "10.231.1.2", f"vfr{TAG}", "10.231.1.1"),
         ("remote", f"vc{TAG}", "10.231.2.2", f"vfc{TAG}", "10.231.2.1")]
PORT = 7447
DURATION = "3"

# Only Linux has network namespaces, and only root may create them. As root on Linux (CI runs
# as root) nothing excuses this test: a missing `ip` or a refused namespace fails it.
IS_LINUX = sys.platform == "linux"
pytestmark = [pytest.mark.skipif(
    not IS_LINUX or os.geteuid() != 0,
    reason=("needs Linux network namespaces" if not IS_LINUX else
            f"needs root to create network namespaces (running as uid {os.geteuid()}); "
            "as root, as in CI, it runs and cannot skip")),
    pytest.mark.xdist_group("multihost")]   # its module fixtures: once, on one worker


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=30)


@pytest.fixture(scope="module")
def hosts():
    if shutil.which("ip") is None:
        pytest.fail("running as root on Linux, the three-host test must run: install iproute2")
    try:
        for ns in NS.values():
            _ip("netns", "add", ns)
            _ip("-n", ns, "link", "set", "lo", "up")
        for host, hif, haddr, fif, faddr in LINKS:
            _ip("link", "add", hif, "type", "veth", "peer", "name", fif)
            _ip("link", "set", hif, "netns", NS[host])
            _ip("link", "set", fif, "netns", NS["fabric"])
            _ip("-n", NS[host], "addr", "add", f"{haddr}/24", "dev", hif)
            _ip("-n", NS["fabric"], "addr", "add", f"{faddr}/24", "dev", fif)
            _ip("-n", NS[host], "link", "set", hif, "up")
            _ip("-n", NS["fabric"], "link", "set", fif, "up")
        yield
    finally:
        for ns in NS.values():
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)


def _in(host: str, args: list[str], **kw) -> subprocess.Popen:
    return subprocess.Popen(["ip", "netns", "exec", NS[host], sys.executable, "-m",
                             "etc_cosim.shell.cli", *args], **kw)


def _compose_command(service: str, router: str, out: Path, extra: list[str]) -> list[str]:
    """The service's command from compose.yaml, with this machine's paths and the router's
    address on the host's own link."""
    swap = {"tls/router:7447": router, "/certs": str(out.parent / "certs"),
            "/app/scenarios/paper.toml": str(ROOT / "scenarios" / "paper.toml"),
            "/out/report.json": str(out / "report.json"),
            "/out/trace.npz": str(out / "trace.npz")}
    return [swap.get(a, a) for a in SERVICES[service]["command"]] + extra


def _run_three_hosts(out: Path, extra: list[str]) -> dict[str, dict[str, int]]:
    """One run across the namespaces; the wire counters of both fabric links during it."""
    out.mkdir(parents=True, exist_ok=True)
    pki = out.parent / "certs"
    if not pki.exists():   # the compose file's secure default, for these addresses
        certs.make_all(pki, sans=tuple(faddr for *_, faddr in LINKS))
    listen = [a for *_, faddr in LINKS for a in ("--listen", f"tls/{faddr}:{PORT}")]
    router = _in("fabric", ["router", *listen, "--secure", str(pki)], stdout=subprocess.PIPE,
                 text=True)
    procs: list[subprocess.Popen] = [router]
    try:
        assert router.stdout is not None and router.stdout.readline().startswith("router ready")
        ifaces = [wire.Interface(fif, NS["fabric"]) for _, _, _, fif, _ in LINKS]
        before = [wire.read(i) for i in ifaces]
        at = {host: f"tls/{faddr}:{PORT}" for host, _, _, _, faddr in LINKS}
        roles = [_in("robot", _compose_command("observer", at["robot"], out, extra)),
                 _in("remote", _compose_command("controller", at["remote"], out, extra))]
        procs += roles
        plant = _in("robot", [*_compose_command("plant", at["robot"], out, extra), "--quiet"],
                    stderr=subprocess.PIPE, text=True)
        procs.append(plant)
        _, err = plant.communicate(timeout=300)
        assert plant.returncode == 0, err
        for p in roles:
            assert p.wait(timeout=30) == 0
        return {host: wire.delta(b, wire.read(i))
                for (host, *_), i, b in zip(LINKS, ifaces, before, strict=True)}
    finally:
        router.terminate()
        for p in procs:           # whatever is left when something failed, by PID
            if p.poll() is None and p is not router:
                p.kill()
            p.wait(timeout=10)


@pytest.fixture(scope="module")
def runs(hosts, tmp_path_factory):
    base = ["--set", f"run.duration_s={DURATION}"]
    out = tmp_path_factory.mktemp("multihost")
    wires = {"etc": _run_three_hosts(out / "etc", base),
             "no_etc": _run_three_hosts(out / "no_etc", [*base, "--set", "trigger.etc=false"])}
    return out, wires


@pytest.mark.slow
def test_three_host_run_equals_the_memory_run_bit_for_bit(runs):
    out, _ = runs
    for name, sets in (("etc", []), ("no_etc", ["trigger.etc=false"])):
        sc = config.load(ROOT / "scenarios" / "paper.toml",
                         [f"run.duration_s={DURATION}", 'run.run_id="docker"', *sets])
        mem = run_memory(sc)
        rep = json.loads((out / name / "report.json").read_text())
        with np.load(out / name / "trace.npz") as data:
            trace = {k: data[k] for k in data.files}
        assert_bitwise_equal(mem.trace, trace)
        assert counters(rep) == counters(mem.report)


@pytest.mark.slow
def test_wire_counters_show_what_the_triggers_save_on_the_remote_link(runs):
    out, wires = runs
    reps = {name: json.loads((out / name / "report.json").read_text())
            for name in ("etc", "no_etc")}
    gated = {name: sum(r["links"][lk]["sent_bytes"] for lk in ("sample", "command"))
             for name, r in reps.items()}
    rows = [(name, f"{host}<->fabric", wires[name][host])
            for name in ("etc", "no_etc") for host in ("robot", "remote")]
    print("\n" + wire.format_table(rows))
    print(f"gated payload bytes: etc {gated['etc']}, no-etc {gated['no_etc']}")
    # the remote link carries the gated links only: their payload is a floor for its wire bytes
    for name in ("etc", "no_etc"):
        assert wires[name]["remote"]["bytes"] > gated[name]
    assert wires["etc"]["remote"]["bytes"] < 0.5 * wires["no_etc"]["remote"]["bytes"]
    assert wires["etc"]["remote"]["packets"] < 0.5 * wires["no_etc"]["remote"]["packets"]
    # the robot link also carries the plant-side bus (client mode: through the router)
    assert wires["etc"]["robot"]["bytes"] > wires["etc"]["remote"]["bytes"]
    (out / "wire.json").write_text(json.dumps({"wire": wires, "gated_payload_bytes": gated}))

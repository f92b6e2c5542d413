"""docker/ checked statically, without an engine: the files parse, every service runs a real
etc-cosim subcommand with real flags, and keys, endpoints, paths and volumes agree. The files
are run for real under a Docker engine by tests/container/ (`-m docker`)."""

from __future__ import annotations

import re
from importlib.metadata import version
from pathlib import Path

import pytest
import yaml

from etc_cosim.protocol import ROLES as ROLE_NAMES
from etc_cosim.shell.cli import _options, _parser
from tests.container import compose as dc

ROOT = Path(__file__).parents[2]
COMPOSE = yaml.safe_load((ROOT / "docker" / "compose.yaml").read_text())
LOCAL_ROUTER = yaml.safe_load((ROOT / "docker" / "compose.local-router.yaml").read_text())
DOCKERFILE = (ROOT / "docker" / "Dockerfile").read_text()
SERVICES = COMPOSE["services"]


def _args(service: str) -> object:
    return _parser().parse_args(SERVICES[service]["command"])


def test_compose_has_a_router_and_every_role():
    assert set(SERVICES) >= {"router", *ROLE_NAMES}


def test_the_router_image_is_pinned_to_the_zenoh_line_we_install():
    image = SERVICES["router"]["image"]
    m = re.fullmatch(r"eclipse/zenoh:(\d+)\.(\d+)\.(\d+)", image)
    assert m, image
    assert list(m.groups()[:2]) == version("eclipse-zenoh").split(".")[:2]


@pytest.mark.parametrize("role", ROLE_NAMES)
def test_each_role_service_runs_that_subcommand_with_real_flags(role):
    args = _args(role)                       # argparse exits on an unknown flag
    assert args.command == role


def test_roles_agree_on_run_id_scenario_and_router_endpoint():
    port = SERVICES["router"]["ports"][0].rsplit(":", 1)[1]   # HOST:CONTAINER
    for role in ROLE_NAMES:
        a = _args(role)
        assert a.run_id == "docker"
        routers = [f"tls/router:{port}", f"tls/router2:{port}"]   # two: none a single point
        assert a.connect == (routers[::-1] if role == "controller" else routers)
        assert a.mode == "client"            # containers reach each other through the router
        assert a.scenario == Path("/app/scenarios/paper.toml")
        assert (ROOT / "scenarios" / a.scenario.name).exists()
        assert "COPY scenarios/ scenarios/" in DOCKERFILE and "WORKDIR /app" in DOCKERFILE


def test_secure_by_default_with_certificates_from_a_volume():
    router = SERVICES["router"]
    assert router["command"] == ["-c", "/certs/router.json5"]
    assert "./certs:/certs:ro" in router["volumes"]
    for role in (*ROLE_NAMES, "monitor"):
        a = _parser().parse_args(SERVICES[role]["command"])
        assert a.secure == "/certs", role
        assert "./certs:/certs:ro" in SERVICES[role]["volumes"], role
        assert all(c.startswith("tls/") for c in a.connect), role


def test_the_router_config_the_compose_file_expects_is_what_router_config_writes(tmp_path):
    out = tmp_path / "router.json5"
    _parser().parse_args(["router-config", "--certs-dir", "/certs", "--listen",
                          "tls/0.0.0.0:7447", "--out", str(out)])   # the documented command
    from etc_cosim.shell.cli import main
    assert main(["router-config", "--certs-dir", "/certs", "--listen", "tls/0.0.0.0:7447",
                 "--out", str(out)]) == 0
    import json
    doc = json.loads(out.read_text())
    assert doc["mode"] == "router" and doc["listen"]["endpoints"] == ["tls/0.0.0.0:7447"]
    assert doc["transport"]["link"]["tls"]["enable_mtls"] is True
    assert doc["transport"]["link"]["tls"]["listen_certificate"] == "/certs/router.pem"
    assert doc["access_control"]["default_permission"] == "deny"


def test_plant_and_observer_share_one_network_namespace_and_the_controller_has_its_own():
    assert SERVICES["plant"]["network_mode"] == SERVICES["observer"]["network_mode"]
    assert SERVICES["plant"]["network_mode"] == "service:robot"
    assert "network_mode" not in SERVICES["controller"]
    # the namespace's holder is no role, so the plant can depend on observer and controller:
    # compose starts it last and stops it first (`down` interrupts the run, the plant reports)
    assert set(SERVICES["plant"]["depends_on"]) == {"router", "router2", "observer", "controller"}
    robot = SERVICES["robot"]
    assert robot["entrypoint"][:2] == ["python", "-c"]          # waits for SIGTERM, exits 0
    compile(robot["entrypoint"][2], "robot", "exec")
    assert "sigwait" in robot["entrypoint"][2]
    for role in ROLE_NAMES:
        assert "plant" not in SERVICES[role].get("depends_on", {})


def test_the_roles_are_pinned_like_a_local_run_and_healthchecks_are_not_too_frequent():
    for role in ("plant", "observer", "controller"):
        a = _args(role)
        assert _options(a).pin_cpu == 0, role     # lockstep, as the compose file runs
        interval = SERVICES[role]["healthcheck"]["interval"]
        assert interval.endswith("s") and int(interval[:-1]) >= 30, role


def test_the_report_and_trace_are_written_to_a_mounted_volume():
    a = _args("plant")
    mounts = [v.split(":")[1] for v in SERVICES["plant"]["volumes"]]
    assert any(str(a.json).startswith(m + "/") for m in mounts)
    assert any(str(a.trace).startswith(m + "/") for m in mounts)
    assert "mkdir -p /out" in DOCKERFILE and "chown etc /out" in DOCKERFILE


@pytest.mark.parametrize("role", ROLE_NAMES)
def test_healthchecks_probe_that_roles_liveliness_token(role):
    test = SERVICES[role]["healthcheck"]["test"]
    assert test[:2] == ["CMD", "etc-cosim"]
    a = _parser().parse_args(test[2:])
    assert a.command == "probe" and a.role == role and a.run_id == _args(role).run_id
    assert a.connect == _args(role).connect and a.secure == "/certs"


def test_dockerfile_installs_every_package_runs_as_non_root_with_etc_cosim_entrypoint():
    assert re.search(r"^ARG PYTHON_IMAGE=python:3\.11-slim$", DOCKERFILE, re.M)
    assert re.search(r"^FROM \$\{PYTHON_IMAGE\}$", DOCKERFILE, re.M)
    for pkg in ("common", "plant", "observer", "controller"):
        assert f"COPY {pkg}/ {pkg}/" in DOCKERFILE
    assert re.search(r"^USER etc$", DOCKERFILE, re.M)
    assert 'ENTRYPOINT ["etc-cosim"]' in DOCKERFILE
    assert "STOPSIGNAL SIGTERM" in DOCKERFILE
    cmd = re.search(r'^CMD \[(.*)\]$', DOCKERFILE, re.M)
    assert cmd
    _parser().parse_args([s.strip().strip('"') for s in cmd.group(1).split(",")])


def test_the_monitor_sits_behind_a_profile_and_the_plant_can_wait_for_it():
    mon = SERVICES["monitor"]
    assert mon["profiles"] == ["monitor"]
    a = _parser().parse_args(mon["command"])
    assert a.command == "monitor" and a.run_id == _args("plant").run_id
    assert a.connect == _args("plant").connect
    mounts = [v.split(":")[1] for v in mon["volumes"]]
    assert any(a.rerun_save.startswith(m + "/") for m in mounts)
    assert SERVICES["plant"]["environment"]["ETC_COSIM_MONITOR"] == "${ETC_COSIM_MONITOR:-0}"
    assert '".[rerun]"' in DOCKERFILE


def test_compose_1_29_can_read_the_file_no_top_level_name_and_a_settable_base_image():
    assert "name" not in COMPOSE            # compose v2 only; the project name comes from -p
    args = SERVICES["plant"]["build"]["args"]
    assert args["PYTHON_IMAGE"] == "${ETC_COSIM_PYTHON_IMAGE:-python:3.11-slim}"


def test_the_local_router_override_runs_our_router_as_router_config_describes_it():
    assert set(LOCAL_ROUTER["services"]) == {"router", "router2"}
    for name, router in LOCAL_ROUTER["services"].items():
        assert router["image"] == SERVICES["plant"]["image"]
        a = _parser().parse_args(router["command"])
        assert a.command == "router" and a.secure == "/certs"
        assert a.listen == ["tls/0.0.0.0:7447"]   # docs/containers.md's router-config
        assert a.connect == ([] if name == "router" else ["tls/router:7447"])


def test_the_local_routers_are_built_like_the_roles_so_compose_never_pulls_our_image():
    # compose 1.29 pulls a service's image when it has no build section, before building any
    for name, router in LOCAL_ROUTER["services"].items():
        assert router["build"] == SERVICES["plant"]["build"], name
    assert SERVICES["plant"]["image"] == "${ETC_COSIM_IMAGE:-etc-cosim:latest}"


def test_every_role_runs_the_length_of_the_environment_and_its_default_is_the_papers():
    import tomllib

    paper = tomllib.loads((ROOT / "scenarios" / "paper.toml").read_text())["run"]["duration_s"]
    for role in (*ROLE_NAMES, "monitor"):
        cmd = SERVICES[role]["command"]
        assert cmd[cmd.index("--set") + 1] == "run.duration_s=${ETC_COSIM_DURATION_S:-40.0}", role
    assert float("40.0") == paper


def test_the_build_context_holds_what_the_dockerfile_copies_and_no_certificates():
    ignore = [line for line in (ROOT / ".dockerignore").read_text().splitlines()
              if line and not line.startswith("#")]
    assert ignore[0] == "*"        # an allowlist: docker/certs and docker/out stay out
    copied = re.findall(r"^COPY (.+) \S+$", DOCKERFILE, re.M)
    sources = {s.rstrip("/") for line in copied for s in line.split()}
    assert sources == {line[1:] for line in ignore if line.startswith("!")}
    assert "**/__pycache__" in ignore


@pytest.mark.parametrize("heading", [dc.DOC_SET_UP, *dc.DOC_BLOCKS.values()])
def test_the_documented_container_commands_are_real(heading):
    """Without an engine: every `etc-cosim` line of docs/containers.md parses with the real
    CLI, every compose line names the project and files that exist (tests/container runs
    them for real)."""
    import shlex

    commands = dc.doc_commands(heading)
    assert commands
    for command in commands:
        words = shlex.split(command, comments=True)
        words = [w for w in words if not re.fullmatch(r"[A-Z_]+=.*", w)]   # VAR=... prefixes
        if words[0] == "etc-cosim":
            _parser().parse_args(words[1:])           # argparse exits on a bad flag
        elif words[:2] == ["docker", "compose"]:
            assert words[2:4] == ["-p", "etc-cosim"], command
            files = [words[i + 1] for i, w in enumerate(words) if w == "-f"]
            assert files[0] == "docker/compose.yaml" and all((ROOT / f).exists() for f in files)
        elif words[0].startswith("docker/"):
            assert (ROOT / words[0]).exists(), command

"""The rings hold: the core imports numpy only, the nodes know nothing of the wire, the clock or
the network, only the shell imports the nodes, and no two packages import each other.

The checker (tests/layering.py) follows imports transitively; the planted imports below show
that it fails when a forbidden import appears anywhere in the chain."""

from __future__ import annotations

import ast
import shutil
from pathlib import Path

import pytest

from tests import layering

ROOT = Path(__file__).parents[2]
SOURCE = ("pyproject.toml", "common", "plant", "observer", "controller")


def test_the_tree_keeps_its_rings():
    assert layering.violations(ROOT) == []


def test_only_the_pinocchio_arm_reaches_pinocchio():
    internal, external = layering.graph(ROOT)
    assert layering.ring_of("etc_cosim.core.pinocchio_arm") == "pinocchio"
    assert [m for m in external if "pinocchio" in external[m]] == ["etc_cosim.core.pinocchio_arm"]
    importers = sorted(m for m, deps in internal.items() if "etc_cosim.core.pinocchio_arm" in deps)
    assert importers and all(layering.ring_of(m) == "shell" for m in importers), importers


def test_every_installed_folder_is_read():
    mods = layering.modules(ROOT)
    assert {"etc_cosim.core.arm", "etc_cosim.plant.node", "etc_cosim.observer.fxo",
            "etc_cosim.controller.node", "etc_cosim.wire.schema",
            "etc_cosim.shell.cli"} <= set(mods)
    assert all(layering.ring_of(m) for m in mods)


def _copy(tmp: Path) -> Path:
    for name in SOURCE:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, tmp / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy(src, tmp / name)
    return tmp


PLANTED = [  # (file, line added, a word the violation must name)
    ("common/core/laws.py", "import zenoh", "zenoh"),
    ("common/core/arm.py", "import msgpack", "msgpack"),
    ("plant/sensor.py", "import time", "time"),
    ("plant/node.py", "from etc_cosim.wire.endpoint import Endpoint", "etc_cosim.wire.endpoint"),
    ("controller/node.py", "from etc_cosim import config", "etc_cosim.config"),
    ("common/protocol.py", "import msgpack", "through etc_cosim.protocol"),   # nodes, transitively
    ("common/wire/endpoint.py", "from etc_cosim.shell import options", "etc_cosim.shell.options"),
    ("common/outputs/report.py", "from etc_cosim.plant import node", "etc_cosim.plant.node"),
    ("common/core/arm.py", "from etc_cosim.plant import sensor", "import cycle"),
    # Pinocchio: only etc_cosim.core.pinocchio_arm may reach it, and only the shell import that
    ("plant/dynamics.py", "import pinocchio", "reaches pinocchio"),
    ("common/core/laws.py", "import pinocchio as pin", "reaches pinocchio"),
    ("plant/actuator.py", "from etc_cosim.core import pinocchio_arm", "(pinocchio)"),
    ("plant/node.py", "from etc_cosim.core.pinocchio_arm import PinocchioArm", "pinocchio_arm"),
    ("common/outputs/monitor.py", "import etc_cosim.core.pinocchio_arm", "pinocchio_arm"),
    ("common/core/pinocchio_arm.py", "import zenoh", "zenoh"),
    # the network models: virtual time only, no clock, no I/O, no wire
    ("common/network/can.py", "import time", "time"),
    ("common/network/queues.py", "import msgpack", "msgpack"),
    ("common/network/tdma.py", "from etc_cosim.wire import memory", "etc_cosim.wire.memory"),
    ("common/network/rta.py", "from etc_cosim import config", "etc_cosim.config"),
]


@pytest.mark.parametrize(("rel", "line", "named"), PLANTED,
                         ids=[f"{p[0]}:{p[1]}" for p in PLANTED])
def test_a_planted_import_is_caught(tmp_path, rel, line, named):
    root = _copy(tmp_path)
    path = root / rel
    path.write_text(path.read_text() + f"\n\ndef _planted() -> None:\n    {line}\n")
    found = layering.violations(root)
    assert found, f"{line} in {rel} went unnoticed"
    assert any(named in v for v in found), found


def test_tests_and_benchmarks_import_the_installed_package_only():
    bare = {"common", "plant", "observer", "controller", "helpers"}
    for path in [*ROOT.glob("tests/**/*.py"), *ROOT.glob("bench/*.py")]:
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level
                     else [])
            assert not {n.split(".")[0] for n in names} & bare, f"{path}: {names}"


def test_importing_a_ring_does_not_load_the_api_behind_the_package_root():
    """The root's names load the shell's API on first use only (PEP 562), which is why the rings'
    imports of the root are not counted as imports of the shell."""
    import subprocess
    import sys

    code = ("import sys, etc_cosim.core.laws, etc_cosim.plant.node, etc_cosim.wire.schema; "
            "assert not [m for m in sys.modules if m.startswith('etc_cosim.shell')], "
            "sorted(sys.modules); import etc_cosim; etc_cosim.run; "
            "assert 'etc_cosim.shell.api' in sys.modules")
    subprocess.run([sys.executable, "-P", "-c", code], check=True)

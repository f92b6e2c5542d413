"""The core imports numpy only and the nodes know nothing of the wire, the clock or the network."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[2]
CORE = ["common/arm.py", "common/laws.py", "common/trajectory.py", "plant/disturbance.py",
        "plant/dynamics.py", "plant/sensor.py", "plant/actuator.py", "observer/fxo.py"]
NODES = ["common/messages.py", "common/ledger.py", "plant/node.py", "plant/trace.py",
         "observer/node.py", "controller/node.py"]
FORBIDDEN = {"zenoh", "msgpack", "rerun", "time", "socket", "threading", "asyncio", "logging"}


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("rel", CORE + NODES)
def test_module_has_no_io_imports(rel):
    assert not (_imports(ROOT / rel) & FORBIDDEN)


@pytest.mark.parametrize("rel", CORE)
def test_core_imports_only_numpy_math_and_the_core(rel):
    allowed = {"__future__", "math", "dataclasses", "typing", "numpy", "common", "plant",
               "observer"}
    assert _imports(ROOT / rel) <= allowed

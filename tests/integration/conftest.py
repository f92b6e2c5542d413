"""Fixtures of the integration tests: a fresh Zenoh router on a free loopback port, the
processes a test starts, stopped when it ends whatever happened, and the paper's run."""

from collections.abc import Iterator

import pytest

from etc_cosim import config
from etc_cosim.shell.reference import run_memory
from tests.helpers import Procs, Router

# The tests of `paper` keep to one xdist worker, so that it runs once in the whole suite.
ON_PAPER = pytest.mark.xdist_group("paper")


@pytest.fixture(scope="session")
def paper():
    """The paper's scenario, its 40 s in memory (read only)."""
    return run_memory(config.load())


@pytest.fixture
def router() -> Iterator[Router]:
    r = Router()
    yield r
    r.stop()


@pytest.fixture
def procs() -> Iterator[Procs]:
    p = Procs()
    yield p
    p.stop_all()

"""Fixtures of the integration tests: a fresh Zenoh router on a free loopback port, and the
processes a test starts, stopped when it ends whatever happened."""

from collections.abc import Iterator

import pytest

from tests.helpers import Procs, Router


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

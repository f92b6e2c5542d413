"""A fresh Zenoh router on a free loopback port for each test that asks for one."""

from collections.abc import Iterator

import pytest

from tests.helpers import Router


@pytest.fixture
def router() -> Iterator[Router]:
    r = Router()
    yield r
    r.stop()

"""Fixtures of the container tests: the engine (or a skip saying why there is none), the
compose tools, our image built once from docker/Dockerfile, and the certificates."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.container import compose as dc


@pytest.fixture(scope="session")
def engine() -> None:
    problem = dc.engine_problem()
    if problem:
        pytest.skip(f"no Docker engine: {problem}")


@pytest.fixture(scope="session")
def tools(engine) -> list[dc.Compose]:
    found = dc.compose_tools()
    if not found:
        pytest.skip("no compose tool on PATH (neither `docker compose` nor `docker-compose`)")
    print("compose tools: " + ", ".join(f"{' '.join(t.argv)} {t.version}" for t in found))
    return found


@pytest.fixture(scope="session")
def local_router(engine) -> bool:
    """Our router (docker/compose.local-router.yaml) unless the engine has the official one."""
    return not dc.image_present(dc.OFFICIAL_ROUTER)


@pytest.fixture(scope="session")
def certs(engine, tmp_path_factory) -> Path:
    return dc.make_certs(tmp_path_factory.mktemp("compose") / "certs")


@pytest.fixture(scope="session")
def image(tools, certs, local_router) -> Iterator[str]:
    """Our image, built by `compose build` from docker/Dockerfile, removed at the end."""
    base = dc.python_image()
    tag = f"etc-cosim:ct{os.getpid()}"
    builder = dc.Project(tools[0], tag, certs.parent / "build", certs, local_router)
    builder.build(base)
    print(f"image {tag} on {base}")
    try:
        yield tag
    finally:
        dc.remove_image(tag)


@pytest.fixture
def project(image, tools, certs, local_router, tmp_path):
    """Make projects of the first compose tool (or another); every one is taken down."""
    made: list[dc.Project] = []

    def make(tool: dc.Compose | None = None, **kw) -> dc.Project:
        p = dc.Project(tool or tools[0], image, tmp_path / f"p{len(made)}", certs, local_router,
                       **kw)
        made.append(p)
        return p

    yield make
    for p in made:
        p.down()

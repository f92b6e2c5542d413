# The routers from our own image (`etc-cosim router`, a Python session in router mode, with the
# same TLS and access control as router.json5 and router2.json5) instead of the official
# eclipse/zenoh image, for an engine that cannot pull images. Add it after the main file:
#   docker compose -p etc-cosim -f docker/compose.yaml -f docker/compose.local-router.yaml up ...
# The routers carry the roles' build section too: a service with an image and no build is
# pulled, and compose 1.29 pulls such images before it builds anything, so on an engine without
# our image yet `up --build` failed at once, trying to pull etc-cosim:latest for the routers.
x-build: &build
  context: ..
  dockerfile: docker/Dockerfile
  args:
    PYTHON_IMAGE: ${ETC_COSIM_PYTHON_IMAGE:-python:3.11-slim}

services:
  router:
    image: ${ETC_COSIM_IMAGE:-etc-cosim:latest}
    build: *build
    command: ["router", "--listen", "tls/0.0.0.0:7447", "--secure", "/certs"]
  router2:
    image: ${ETC_COSIM_IMAGE:-etc-cosim:latest}
    build: *build
    command: ["router", "--listen", "tls/0.0.0.0:7447", "--connect", "tls/router:7447",
              "--secure", "/certs"]

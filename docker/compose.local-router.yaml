# The routers from our own image (`etc-cosim router`, a Python session in router mode, with the
# same TLS and access control as router.json5 and router2.json5) instead of the official eclipse/zenoh image, for
# an engine that cannot pull images. Add it after the main file:
#   docker compose -p etc-cosim -f docker/compose.yaml -f docker/compose.local-router.yaml up ...
services:
  router:
    image: etc-cosim:latest
    command: ["router", "--listen", "tls/0.0.0.0:7447", "--secure", "/certs"]
  router2:
    image: etc-cosim:latest
    command: ["router", "--listen", "tls/0.0.0.0:7447", "--connect", "tls/router:7447",
              "--secure", "/certs"]

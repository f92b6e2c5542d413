# The router from our own image (`etc-cosim router`, a Python session in router mode, with the
# same TLS and access control as router.json5) instead of the official eclipse/zenoh image, for
# an engine that cannot pull images. Add it after the main file:
#   docker compose -p etc-cosim -f docker/compose.yaml -f docker/compose.local-router.yaml up ...
services:
  router:
    image: etc-cosim:latest
    command: ["router", "--listen", "tls/0.0.0.0:7447", "--secure", "/certs"]

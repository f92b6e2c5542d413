# The paper's scenario in containers, secure by default (mutual TLS, the router's ACL). From the
# repository's root, with compose v2 (`docker compose`) or compose 1.29 (`docker-compose`, the
# same arguments); docs/containers.md ("Running it") has the whole sequence, which a container
# test runs as typed:
#   etc-cosim certs docker/certs --san router --san router2
#   etc-cosim router-config --certs-dir /certs --listen tls/0.0.0.0:7447 \
#       --out docker/certs/router.json5
#   etc-cosim router-config --certs-dir /certs --listen tls/0.0.0.0:7447 \
#       --connect tls/router:7447 --out docker/certs/router2.json5
#   mkdir -p docker/out && chown -R 10001 docker/certs docker/out   # the image's user
#   docker compose -p etc-cosim -f docker/compose.yaml up --build --exit-code-from plant
# The report lands in docker/out/report.json (and the trace in docker/out/trace.npz).
# With the Rerun monitor (recording to docker/out/run.rrd): ETC_COSIM_MONITOR=1 and
# `--profile monitor` before `up`. Without an image registry: docker/stand-in-base.sh and
# `-f docker/compose.local-router.yaml` (docs/containers.md).
#
# Settings from the environment: ETC_COSIM_ROUTER_PORT (the router's port on the host, 7447),
# ETC_COSIM_DURATION_S (the run's simulated length, 40.0 as in paper.toml), ETC_COSIM_MONITOR
# (0 or 1), ETC_COSIM_IMAGE (our image's tag, etc-cosim:latest), ETC_COSIM_PYTHON_IMAGE (the
# base image, python:3.11-slim).
#
# The roles are pinned to CPU 0 (`--pin-cpu 0`): a lockstep sample is a chain of wake-ups through
# the routers, and in containers a wake-up across CPUs cost more than the work itself (docs/containers.md).
# Two linked routers, so that none is a single point of failure: every role knows both, the
# controller tries router2 first, the others router.
x-role: &role
  image: ${ETC_COSIM_IMAGE:-etc-cosim:latest}
  build:
    context: ..
    dockerfile: docker/Dockerfile
    args:
      PYTHON_IMAGE: ${ETC_COSIM_PYTHON_IMAGE:-python:3.11-slim}
  depends_on:
    router:
      condition: service_started
    router2:
      condition: service_started
  restart: "no"

services:
  router:
    image: eclipse/zenoh:1.10.2        # zenohd of the same 1.10 line as eclipse-zenoh 1.10.x
    command: ["-c", "/certs/router.json5"]   # from `etc-cosim router-config`: TLS + ACL
    volumes:
      - ./certs:/certs:ro
    ports:
      - "${ETC_COSIM_ROUTER_PORT:-7447}:7447"

  router2:                             # linked to the first (router2.json5 connects to it)
    image: eclipse/zenoh:1.10.2
    command: ["-c", "/certs/router2.json5"]
    volumes:
      - ./certs:/certs:ro
    depends_on:
      router:
        condition: service_started

  robot:                               # holds the robot's network namespace for plant and
    <<: *role                          # observer, so that the plant can depend on the observer
    entrypoint: ["python", "-c", "import signal as s; t = {s.SIGTERM, s.SIGINT}; s.pthread_sigmask(s.SIG_BLOCK, t); s.sigwait(t)"]

  plant:                               # the robot: arm, sensor and servo
    <<: *role
    network_mode: "service:robot"
    depends_on:                        # started last and stopped first (docs/containers.md)
      router:
        condition: service_started
      router2:
        condition: service_started
      observer:
        condition: service_started
      controller:
        condition: service_started
    command: ["plant", "--scenario", "/app/scenarios/paper.toml",
              "--set", "run.duration_s=${ETC_COSIM_DURATION_S:-40.0}", "--run-id", "docker",
              "--mode", "client", "--connect", "tls/router:7447", "--connect", "tls/router2:7447",
              "--secure", "/certs", "--pin-cpu", "0",
              "--json", "/out/report.json", "--trace", "/out/trace.npz"]
    environment:
      ETC_COSIM_MONITOR: ${ETC_COSIM_MONITOR:-0}   # 1: wait for the monitor, send it the truth
    volumes:
      - ./out:/out
      - ./certs:/certs:ro
    healthcheck:
      test: ["CMD", "etc-cosim", "probe", "--role", "plant", "--run-id", "docker",
             "--connect", "tls/router:7447", "--connect", "tls/router2:7447", "--secure", "/certs"]
      interval: 30s                    # each probe is a Python start-up: not too often
      timeout: 10s
      start_period: 30s

  observer:                            # beside the plant: one robot, one network namespace
    <<: *role
    network_mode: "service:robot"
    environment:
      ETC_COSIM_MONITOR: ${ETC_COSIM_MONITOR:-0}   # 1: wait for the monitor before joining
    volumes:
      - ./certs:/certs:ro
    command: ["observer", "--scenario", "/app/scenarios/paper.toml",
              "--set", "run.duration_s=${ETC_COSIM_DURATION_S:-40.0}", "--run-id", "docker",
              "--mode", "client", "--connect", "tls/router:7447", "--connect", "tls/router2:7447",
              "--secure", "/certs", "--pin-cpu", "0"]
    healthcheck:
      test: ["CMD", "etc-cosim", "probe", "--role", "observer", "--run-id", "docker",
             "--connect", "tls/router:7447", "--connect", "tls/router2:7447", "--secure", "/certs"]
      interval: 30s
      timeout: 10s
      start_period: 30s

  controller:                          # the remote side of both gated links
    <<: *role
    environment:
      ETC_COSIM_MONITOR: ${ETC_COSIM_MONITOR:-0}   # 1: wait for the monitor before joining
    volumes:
      - ./certs:/certs:ro
    command: ["controller", "--scenario", "/app/scenarios/paper.toml",
              "--set", "run.duration_s=${ETC_COSIM_DURATION_S:-40.0}", "--run-id", "docker",
              "--mode", "client", "--connect", "tls/router2:7447", "--connect", "tls/router:7447",
              "--secure", "/certs", "--pin-cpu", "0"]
    healthcheck:
      test: ["CMD", "etc-cosim", "probe", "--role", "controller", "--run-id", "docker",
             "--connect", "tls/router2:7447", "--connect", "tls/router:7447", "--secure", "/certs"]
      interval: 30s
      timeout: 10s
      start_period: 30s

  monitor:                             # only listens; records the run for Rerun
    <<: *role
    profiles: ["monitor"]
    command: ["monitor", "--scenario", "/app/scenarios/paper.toml",
              "--set", "run.duration_s=${ETC_COSIM_DURATION_S:-40.0}", "--run-id", "docker",
              "--mode", "client", "--connect", "tls/router:7447", "--connect", "tls/router2:7447",
              "--secure", "/certs", "--no-pin",
              "--rerun-save", "/out/run.rrd"]
    volumes:
      - ./out:/out
      - ./certs:/certs:ro

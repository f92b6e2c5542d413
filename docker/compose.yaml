# The paper's scenario in containers, secure by default (mutual TLS, the router's ACL):
#   etc-cosim certs docker/certs --san router
#   etc-cosim router-config --certs-dir /certs --listen tls/0.0.0.0:7447 \
#       --out docker/certs/router.json5
#   chown -R 10001 docker/certs          # the image's user must read its key
#   docker compose -f docker/compose.yaml up --build --exit-code-from plant
# The report lands in docker/out/report.json (and the trace in docker/out/trace.npz).
# With the Rerun monitor (recording to docker/out/run.rrd):
#   ETC_COSIM_MONITOR=1 docker compose -f docker/compose.yaml --profile monitor up --build \
#     --exit-code-from plant
x-role: &role
  image: etc-cosim:latest
  build:
    context: ..
    dockerfile: docker/Dockerfile
    args:
      PYTHON_IMAGE: ${ETC_COSIM_PYTHON_IMAGE:-python:3.11-slim}
  depends_on:
    router:
      condition: service_started
  restart: "no"

services:
  router:
    image: eclipse/zenoh:1.10.2        # zenohd of the same 1.10 line as eclipse-zenoh 1.10.x
    command: ["-c", "/certs/router.json5"]   # from `etc-cosim router-config`: TLS + ACL
    volumes:
      - ./certs:/certs:ro
    ports:
      - "${ETC_COSIM_ROUTER_PORT:-7447}:7447"   # the host port: ETC_COSIM_ROUTER_PORT

  plant:                               # the robot: arm, sensor and servo
    <<: *role
    command: ["plant", "--scenario", "/app/scenarios/paper.toml", "--run-id", "docker",
              "--mode", "client", "--connect", "tls/router:7447", "--secure", "/certs", "--no-pin",
              "--json", "/out/report.json", "--trace", "/out/trace.npz"]
    environment:
      ETC_COSIM_MONITOR: ${ETC_COSIM_MONITOR:-0}   # 1: wait for the monitor, send it the truth
    volumes:
      - ./out:/out
      - ./certs:/certs:ro
    healthcheck:
      test: ["CMD", "etc-cosim", "probe", "--role", "plant", "--run-id", "docker",
             "--connect", "tls/router:7447", "--secure", "/certs"]
      interval: 5s
      timeout: 4s
      start_period: 30s

  observer:                            # beside the plant: one robot, one network namespace
    <<: *role
    network_mode: "service:plant"
    volumes:
      - ./certs:/certs:ro
    depends_on:
      plant:
        condition: service_started
    command: ["observer", "--scenario", "/app/scenarios/paper.toml", "--run-id", "docker",
              "--mode", "client", "--connect", "tls/router:7447", "--secure", "/certs", "--no-pin"]
    healthcheck:
      test: ["CMD", "etc-cosim", "probe", "--role", "observer", "--run-id", "docker",
             "--connect", "tls/router:7447", "--secure", "/certs"]
      interval: 5s
      timeout: 4s
      start_period: 30s

  controller:                          # the remote side of both gated links
    <<: *role
    volumes:
      - ./certs:/certs:ro
    command: ["controller", "--scenario", "/app/scenarios/paper.toml", "--run-id", "docker",
              "--mode", "client", "--connect", "tls/router:7447", "--secure", "/certs", "--no-pin"]
    healthcheck:
      test: ["CMD", "etc-cosim", "probe", "--role", "controller", "--run-id", "docker",
             "--connect", "tls/router:7447", "--secure", "/certs"]
      interval: 5s
      timeout: 4s
      start_period: 30s

  monitor:                             # only listens; records the run for Rerun
    <<: *role
    profiles: ["monitor"]
    command: ["monitor", "--scenario", "/app/scenarios/paper.toml", "--run-id", "docker",
              "--mode", "client", "--connect", "tls/router:7447", "--secure", "/certs", "--no-pin",
              "--rerun-save", "/out/run.rrd"]
    volumes:
      - ./out:/out
      - ./certs:/certs:ro

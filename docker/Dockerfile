# One image for every role: etc-cosim {plant,observer,controller,router,run,probe} ...
# PYTHON_IMAGE: the official image by default; docker/stand-in-base.sh makes a stand-in for an
# engine that cannot pull.
ARG PYTHON_IMAGE=python:3.11-slim
FROM ${PYTHON_IMAGE}

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1

WORKDIR /app
# The dependencies (with the rerun extra and the build backend) in a layer of their own, which
# only a change of pyproject.toml rebuilds; a change of the code then costs seconds, not a
# download of every wheel.
COPY pyproject.toml ./
RUN python -c "import tomllib; t = tomllib.load(open('pyproject.toml', 'rb')); \
p = t['project']; print(*t['build-system']['requires'], *p['dependencies'], \
*p['optional-dependencies']['rerun'], sep='\n')" > /tmp/requirements.txt \
 && pip install -r /tmp/requirements.txt \
 && rm /tmp/requirements.txt
COPY README.md ./
COPY common/ common/
COPY plant/ plant/
COPY observer/ observer/
COPY controller/ controller/
COPY scenarios/ scenarios/
RUN pip install --no-deps --no-build-isolation ".[rerun]" \
 && pip check \
 && useradd --create-home --uid 10001 etc \
 && mkdir -p /out \
 && chown etc /out

USER etc
# The roles turn SIGTERM into an orderly stop that still writes the report (Python as PID 1
# would otherwise ignore it).
STOPSIGNAL SIGTERM
ENTRYPOINT ["etc-cosim"]
CMD ["run", "--transport", "memory"]

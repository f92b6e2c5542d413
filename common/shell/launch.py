"""`etc-cosim run` on Zenoh: a router and the three roles as child processes of one command.

The plant child prints the report and writes --json/--trace; this parent only starts, watches
and stops processes. Children get their own process group, so Ctrl-C reaches the parent alone
and becomes an orderly shutdown: SIGTERM to the plant, which still gathers and writes what it
has and ends the run, after which the other roles leave by themselves.
"""

from __future__ import annotations

import os
import select
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from typing import Any

from etc_cosim.protocol import CONTROLLER, MONITOR, NETWORK, OBSERVER, PLANT, ROLES
from etc_cosim.shell.options import Options

# How a child process is started: this interpreter, with `-P` so that the working directory is
# not put first on sys.path (a folder holding a `etc_cosim/` of its own cannot hijack the run).
ETC_COSIM = (sys.executable, "-P", "-m", "etc_cosim")


@dataclass
class Child:
    role: str
    proc: subprocess.Popen


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _spawn(role: str, args: list[str], **kw: Any) -> Child:
    return Child(role, subprocess.Popen([*ETC_COSIM, role, *args], start_new_session=True, **kw))


def _start_router(endpoint: str, lowlatency: bool, secure: str | None, opts: Options,
                  peers: list[str] | None = None) -> Child:
    args = ["--listen", endpoint, *(["--lowlatency"] if lowlatency else []),
            "--rt-priority", str(opts.rt_priority),
            *(["--secure", secure] if secure else []),
            *(a for p in peers or [] for a in ("--connect", p))]
    router = _spawn("router", args, stdout=subprocess.PIPE, text=True)
    out = router.proc.stdout
    ready = select.select([out], [], [], opts.router_start_s)[0] if out is not None else []
    line = out.readline() if ready and out is not None else ""
    if not line.startswith("router ready"):
        _stop_all([router], opts.infra_stop_s)
        raise RuntimeError(f"the router did not come up on {endpoint} within "
                           f"{opts.router_start_s:g} s")
    return router


def _stop_all(children: list[Child], grace_s: float) -> None:
    for c in children:
        if c.proc.poll() is None:
            c.proc.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for c in children:
        try:
            c.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            c.proc.kill()
            c.proc.wait()


class _Launch:
    """What a launch starts and must stop: the signals it catches while the roles run, the
    infrastructure (routers, a monitor) and the roles. Leaving it stops the roles, then the
    infrastructure, and gives the signals their former handlers back."""

    def __init__(self, opts: Options):
        self.opts = opts
        self.interrupted: list[int] = []
        self.infra: list[Child] = []
        self.roles: list[Child] = []

    def __enter__(self) -> _Launch:
        self._old = {s: signal.signal(s, lambda signum, _f: self.interrupted.append(signum))
                     for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *_exc: object) -> None:
        _stop_all(self.roles, self.opts.roles_stop_s)
        _stop_all(self.infra, self.opts.infra_stop_s)
        for s, h in self._old.items():
            signal.signal(s, h)

    def routers(self, n: int, lowlatency: bool, secure: str | None) -> list[str]:
        """`n` local routers, each linked to those before it (one fabric); their endpoints."""
        connect: list[str] = []
        for _ in range(n):
            endpoint = f"{'tls' if secure else 'tcp'}/127.0.0.1:{free_port()}"
            self.infra.append(_start_router(endpoint, lowlatency, secure, self.opts,
                                            list(connect)))
            connect.append(endpoint)
        return connect


def launch(role_args: list[str], plant_args: list[str], connect: list[str],
           run_timeout_s: float, lowlatency: bool, monitor_args: list[str] | None = None,
           secure: str | None = None, opts: Options | None = None, routers: int = 1) -> int:
    """Start (`routers` linked routers and) the roles, wait for the plant, stop everything;
    return the plant's code. Every role gets every router's endpoint; the controller tries
    them in another order than the others, so that no one router carries the whole run."""
    opts = opts or Options()
    with _Launch(opts) as run:
        connect = list(connect) or run.routers(routers, lowlatency, secure)

        def net(role: str) -> list[str]:
            order = connect[1:] + connect[:1] if role == CONTROLLER else connect
            if not secure:     # peers talk directly once they met: one router to meet at
                return ["--connect", order[0], "--listen", "tcp/127.0.0.1:0"]
            return [a for ep in order for a in ("--connect", ep)]   # clients: all, in order

        watched: list[str] = []
        if monitor_args:   # on another CPU than pinned roles: it must never slow them down
            run.infra.append(_spawn(MONITOR, [*_other_cpu(role_args), *net(MONITOR),
                                              *monitor_args]))
            watched = ["--monitor"]      # every role waits for it: it hears all from the first
        for role in (*(r for r in ROLES if r != PLANT), PLANT):   # the plant last: it waits
            run.roles.append(_spawn(role, [*role_args, *net(role), *watched,
                                           *(plant_args if role == PLANT else [])]))
        code = _watch(run.roles, run_timeout_s, run.interrupted, opts)
        if monitor_args:
            monitor = run.infra[-1].proc
            try:
                monitor.wait(timeout=opts.monitor_finish_s)   # let it finish recording
            except subprocess.TimeoutExpired:
                print("etc-cosim run: the monitor did not finish its recording", file=sys.stderr)
                code = code or 1
            else:
                code = code or (1 if monitor.returncode else 0)
        return code


def _other_cpu(role_args: list[str]) -> list[str]:
    """The roles' flags with the pinned CPU moved to another one, when there is one."""
    if "--pin-cpu" not in role_args:
        return role_args
    i = role_args.index("--pin-cpu")
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else [0]
    others = [c for c in cpus if str(c) != role_args[i + 1]]
    return [*role_args[:i + 1], str(others[0] if others else cpus[0]), *role_args[i + 2:]]


def _watch(roles: list[Child], run_timeout_s: float, interrupted: list[int],
           opts: Options, plants: int = 1) -> int:
    """Wait for the plants (the last `plants` of `roles`), then for the others to leave;
    return the first plant's non-zero code, else 0 (1 if a role failed or hung)."""
    ps, others = roles[len(roles) - plants:], roles[:len(roles) - plants]
    deadline = time.monotonic() + run_timeout_s
    asked_to_stop = False
    while any(p.proc.poll() is None for p in ps):
        for c in others:
            code = c.proc.poll()
            if code not in (None, 0):
                print(f"etc-cosim run: the {c.role} failed (exit code {code}); stopping the run",
                      file=sys.stderr)
                _stop_all(ps, opts.plant_stop_s)
                return 1
        if (interrupted or time.monotonic() > deadline) and not asked_to_stop:
            if not interrupted:
                print(f"etc-cosim run: no result after {run_timeout_s:g} s; stopping the run",
                      file=sys.stderr)
            for p in ps:
                if p.proc.poll() is None:
                    p.proc.send_signal(signal.SIGTERM)   # the plant still writes what it has
            asked_to_stop = True
            deadline = time.monotonic() + opts.plant_stop_s
        elif asked_to_stop and time.monotonic() > deadline:
            for p in ps:
                if p.proc.poll() is None:
                    p.proc.kill()
        time.sleep(opts.watch_poll_s)
    for c in others:   # they leave when the plant ends the run
        try:
            c.proc.wait(timeout=opts.peers_leave_s)
        except subprocess.TimeoutExpired:
            print(f"etc-cosim run: the {c.role} did not leave after the run", file=sys.stderr)
            return 1
        if c.proc.returncode != 0:
            print(f"etc-cosim run: the {c.role} exited with code {c.proc.returncode}",
                  file=sys.stderr)
            return 1
    code = next((p.proc.returncode for p in ps if p.proc.returncode != 0), 0)
    if code != 0:
        print(f"etc-cosim run: the {ps[0].role} exited with code {code}", file=sys.stderr)
    elif interrupted or asked_to_stop:
        return 1
    return code


def launch_fleet(role_args: list[str], plant_args: list[list[str]], connect: list[str],
                 run_timeout_s: float, lowlatency: bool, opts: Options | None = None,
                 routers: int = 1) -> int:
    """A networked run on Zenoh: (`routers` linked routers,) the network component and, for
    each arm i, its observer, controller and plant with `--arm i` and the plant's flags
    `plant_args[i]`. Returns the first failing plant's code, else 0."""
    opts = opts or Options()
    with _Launch(opts) as run:
        connect = list(connect) or run.routers(routers, lowlatency, None)
        net = ["--connect", connect[0], "--listen", "tcp/127.0.0.1:0"]
        run.roles.append(_spawn(NETWORK, [*role_args, *net]))
        for a in range(len(plant_args)):
            for role in (OBSERVER, CONTROLLER):
                run.roles.append(_spawn(role, [*role_args, "--arm", str(a), *net]))
        for a, pa in enumerate(plant_args):      # the plants last: they wait for the others
            run.roles.append(_spawn(PLANT, [*role_args, "--arm", str(a), *net, *pa]))
        return _watch(run.roles, run_timeout_s, run.interrupted, opts, plants=len(plant_args))

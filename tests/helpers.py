"""Helpers for tests on real processes and real Zenoh sessions over loopback (free ports only)."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import numpy as np

from etc_cosim.shell.launch import ETC_COSIM, free_port

CLI = list(ETC_COSIM)


class Router:
    def __init__(self) -> None:
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.proc = subprocess.Popen([*CLI, "router", "--listen", self.endpoint],
                                     stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        assert line.startswith("router ready"), line

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(timeout=10)


def cli(*args: str, timeout: float = 300, check: bool = True) -> subprocess.CompletedProcess:
    res = subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout)
    if check and res.returncode != 0:
        raise AssertionError(f"etc-cosim {' '.join(args)} exited {res.returncode}:\n"
                             f"{res.stdout}\n{res.stderr}")
    return res


def load_run(tmp: Path, name: str) -> tuple[dict, dict[str, np.ndarray]]:
    rep = json.loads((tmp / f"{name}.json").read_text())
    with np.load(tmp / f"{name}.npz") as data:
        trace = {k: data[k] for k in data.files}
    return rep, trace


def assert_bitwise_equal(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    """Every column, every float, to the bit."""
    assert a.keys() == b.keys()
    for key in a:
        x, y = np.ascontiguousarray(a[key]), np.ascontiguousarray(b[key])
        assert x.shape == y.shape and x.dtype == y.dtype, key
        assert x.tobytes() == y.tobytes(), f"{key} differs at {np.argwhere(x != y)[:3].tolist()}"


# A lockstep plant publishes again what is unanswered after 0.2 s of silence (a message may die
# with a router), and its peers answer repeats again: on a loaded machine (parallel tests) a clean
# run may count a few. They leave the trace and every other count as they are.
AGAIN = ("resent_messages", "deduplicated_messages")


def counters(rep: dict) -> dict:
    """The report's counts (everything but timings and the re-sends, AGAIN)."""
    return {"samples": rep["samples"], "triggers": rep["triggers"],
            "links": {name: {k: v for k, v in link.items() if k not in AGAIN}
                      for name, link in rep["links"].items()}}


def role(name: str, router: Router, *args: str, **kw) -> subprocess.Popen:
    """A role process connected to `router`."""
    return subprocess.Popen([*CLI, name, "--connect", router.endpoint, *args], **kw)


def tokens(router: Router, run_id: str) -> set[str]:
    """The roles holding a liveliness token in run `run_id`."""
    from etc_cosim.wire.transport import NetConfig, open_session

    with open_session(NetConfig("client", (), (router.endpoint,))) as s:
        replies = s.liveliness().get(f"etc/{run_id}/alive/*/*", timeout=2.0)
        return {str(r.ok.key_expr).rsplit("/", 2)[-2] for r in replies if r.ok is not None}


def wait_for_token(router: Router, run_id: str, node: str, present: bool = True,
                   timeout_s: float = 60) -> None:
    deadline = time.monotonic() + timeout_s
    while (node in tokens(router, run_id)) != present:
        assert time.monotonic() < deadline, f"{node} token on {run_id}: wanted {present}"
        time.sleep(0.05)


class Procs:
    """The processes a test starts; the fixture `procs` kills whatever is left, by PID."""

    def __init__(self) -> None:
        self.started: list[subprocess.Popen] = []

    def start(self, args: list[str], **kw) -> subprocess.Popen:
        p = subprocess.Popen(args, **kw)
        self.started.append(p)
        return p

    def role(self, name: str, router: Router, *args: str, **kw) -> subprocess.Popen:
        """A role process connected to `router`."""
        return self.start([*CLI, name, "--connect", router.endpoint, *args], **kw)

    def stop_all(self) -> None:
        for p in self.started:
            if p.poll() is None:
                p.kill()            # SIGKILL ends a stopped (SIGSTOP) process too
            p.wait(timeout=30)


def _wait(cond, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, f"gave up after {timeout_s:g} s: {what}"
        time.sleep(0.01)


def wait_for_subscriber(router: Router, key: str, timeout_s: float = 60) -> None:
    """Block until the router knows of a subscriber on `key` (a publisher of ours matches it)."""
    from etc_cosim.wire.transport import NetConfig, open_session

    with open_session(NetConfig("client", (), (router.endpoint,))) as s:
        pub = s.declare_publisher(key)
        _wait(lambda: pub.matching_status.matching, timeout_s, f"a subscriber on {key}")
        pub.undeclare()


def wait_for_samples(router: Router, run_id: str, count: int, timeout_s: float = 60,
                     secure: str | None = None) -> None:
    """Block until the plant of `run_id` has published `count` more measurements: the run is
    under way and advancing. `secure`: listen with the monitor's certificate from that folder."""
    from etc_cosim.wire.keys import Keys
    from etc_cosim.wire.transport import NetConfig, open_session

    heard = [0]

    def on(_sample) -> None:
        heard[0] += 1

    net = NetConfig("client", (), (router.endpoint,), secure=secure, identity="monitor")
    with open_session(net) as s:
        sub = s.declare_subscriber(Keys(run_id, 0).measurement, on)
        _wait(lambda: heard[0] >= count, timeout_s, f"{count} samples of {run_id}")
        sub.undeclare()


def log_problems(log: str) -> list[str]:
    """The lines of a process's log that report an error or a warning: zenoh's ERROR and WARN
    (printed with colour codes even into a file), a Python traceback or logging's ERROR:."""
    import re

    plain = re.sub(r"\x1b\[[0-9;]*m", "", log)
    return [line for line in plain.splitlines()
            if re.search(r"\b(ERROR|WARN)\b|Traceback \(most recent call last\)", line)]

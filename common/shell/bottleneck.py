"""The wall-clock bottleneck run: N arms in network namespaces send their gated traffic over
real Zenoh through links shaped by `tbf`, and each message's one-way latency is measured and
set beside the virtual `ethernet` model of the same network fed the same messages.

    plan = bottleneck.plan_from_trace(trace, arms=8, policy="triggers", seed=1)
    res = bottleneck.experiment(plan, netns.Shaping(1e6))
    res.table()

Roles (one process per namespace, `python -m etc_cosim.shell.bottleneck arm|ctrl ...`):

- arm i publishes its samples (`bn/<i>/sample/<j>`) at the plan's instants and records when
  each command for it (`bn/<i>/command/<j>`) arrives;
- ctrl (the controllers of every arm, on one host) records when each sample arrives and
  answers it with its command at once, as the lockstep's controller does in virtual time;
- a Zenoh router (`etc-cosim router`) in the switch namespace forwards between them.

Every session is a client of that router with multicast scouting off; publishers are reliable
with congestion control BLOCK (nothing is dropped at the sender) and express, as a run's nodes
publish. Times are CLOCK_MONOTONIC, which every namespace of the host shares: a latency is the
receiver's clock at the subscriber's callback minus the sender's just before `put`.

The virtual models get each message at the instant it was really sent (so the comparison is
of the network, not of the senders' timing): the `ethernet` model with every link at the rate,
and a token-bucket replay of tbf itself (per link: a bucket of `burst` bytes filled at the
rate, a packet leaves once the bucket holds its charge; a veth sends in no time).
"""

from __future__ import annotations

import argparse
import os
import queue
import random
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack
import numpy as np

from etc_cosim import network as net
from etc_cosim.protocol import COMMAND, SAMPLE, Command, Sample
from etc_cosim.shell import netns
from etc_cosim.shell.launch import ETC_COSIM
from etc_cosim.wire.schema import Codec

RUN_ID = "bottleneck"
POLICIES = ("triggers", "periodic")
# Bytes of a frame's payload besides the message, one message a packet, as tc counts them on
# these links (`bench/bottleneck.py --calibrate`): IPv4 20 + TCP 20 + TCP timestamps 12 + Zenoh's
# framing, about 63 from a client to the router and 92-102 from the router (which adds its
# timestamp). The ethernet model has one header size for every link: their mean, so that a
# message's two hops carry as many bytes in the model as on the veths.
HEADER_BYTES = 80
TCP_IP_BYTES = 52        # of those: IPv4, TCP and its timestamps option, once a packet
MSS = 1448               # TCP's payload a packet on a 1500-byte MTU with timestamps
START_DELAY_S = 1.5      # from the go signal to the plan's t = 0: every process is waiting
SETTLE_S = 3.0           # after the plan's last message: what is still queued arrives
READY_S = 30.0           # a role's session and declarations (a loaded machine is slow)


# -- the plan ----------------------------------------------------------------------------------


@dataclass
class Plan:
    """What each arm sends and when: per arm a list of (t_ns from the start, joint, k,
    sample payload), and the command payload that answers (arm, joint, k), if any."""

    n_joints: int
    arms: list[list[tuple[int, int, int, bytes]]]
    answers: dict[tuple[int, int, int], bytes] = field(default_factory=dict)
    policy: str = ""

    @property
    def end_ns(self) -> int:
        return max((m[-1][0] for m in self.arms if m), default=0)

    def messages(self) -> int:
        return sum(len(m) for m in self.arms) + len(self.answers)

    def dump(self, path: Path) -> None:
        path.write_bytes(msgpack.packb({
            "n_joints": self.n_joints, "policy": self.policy,
            "arms": [[list(m) for m in arm] for arm in self.arms],
            "answers": [[*key, p] for key, p in sorted(self.answers.items())]}))

    @classmethod
    def load(cls, path: Path) -> Plan:
        d = msgpack.unpackb(path.read_bytes())
        return cls(d["n_joints"], [[tuple(m) for m in arm] for arm in d["arms"]],
                   {(a, j, k): p for a, j, k, p in d["answers"]}, d["policy"])


def plan_from_trace(trace: Mapping[str, np.ndarray], arms: int, policy: str = "triggers",
                    seed: int = 0, duration_s: float | None = None,
                    period_s: float = 1e-3) -> Plan:
    """Each arm sends what the run's plant sent: a sample of joint j at t_k when its ETM-p or
    ETM-nu fired ("triggers"; "periodic": at every t_k), answered by a command. The payloads
    are the run's wire encoding of the trace's values (a command's phi_p and u_nu stand in
    the errors of that instant: same fields, same size). Arm i's timing is the run's shifted
    by a seeded offset, cyclically within [0, duration_s), so the arms are out of phase."""
    if policy not in POLICIES:
        raise ValueError(f"policy = {policy!r}: expected one of {', '.join(POLICIES)}")
    if arms < 1:
        raise ValueError(f"arms = {arms!r}: must be >= 1")
    n_samples, n_joints = trace["q"].shape
    if duration_s is not None:
        n_samples = min(n_samples, round(duration_s / period_s))
    span = n_samples * period_s
    fired = np.ones((n_samples, n_joints), bool) if policy == "periodic" else (
        trace["etm_p"][:n_samples] | trace["etm_nu"][:n_samples])
    codec = Codec(RUN_ID, n_joints)
    rng = random.Random(seed)
    offsets = [0.0] + [rng.uniform(0.0, span) for _ in range(arms - 1)]
    base: list[tuple[float, int, int, bytes, bytes]] = []
    seq = [0] * n_joints
    for k, j in zip(*np.nonzero(fired), strict=True):
        k, j = int(k), int(j)
        p = policy == "periodic" or bool(trace["etm_p"][k, j])
        nu = policy == "periodic" or bool(trace["etm_nu"][k, j])
        t = k * period_s
        smp = codec.encode(Sample(k, seq[j], j, t, float(trace["q"][k, j]),
                                  float(trace["qd"][k, j]), p, nu))
        cmd = codec.encode(Command(k, seq[j], j, float(trace["e_p"][k, j]) if p else None,
                                   float(trace["e_nu"][k, j]) if nu else None))
        seq[j] += 1
        base.append((t, j, k, smp, cmd))
    plan = Plan(n_joints, [], {}, policy)
    for a, off in enumerate(offsets):
        msgs = sorted((round(((t + off) % span) * 1e9), j, k, smp, cmd)
                      for t, j, k, smp, cmd in base)
        plan.arms.append([(t, j, k, smp) for t, j, k, smp, _ in msgs])
        plan.answers.update({(a, j, k): cmd for _, j, k, _, cmd in msgs})
    return plan


def burst_plan(messages: int, n_joints: int = 2) -> Plan:
    """One arm sends `messages` samples at once (t = 0), nothing answers them."""
    codec = Codec(RUN_ID, n_joints)
    return Plan(n_joints, [[(0, k % n_joints, k, codec.encode(
        Sample(k, k // n_joints, k % n_joints, k * 1e-3, 0.1 * k, -0.1 * k, True, True)))
        for k in range(messages)]], {}, "burst")


def calibration_plan(messages: int = 200, spacing_s: float = 0.02, n_joints: int = 2) -> Plan:
    """Samples `spacing_s` apart, each answered: sparse enough that every message is a packet
    of its own on every link (the ACKs ride on the next message), to count the headers."""
    codec = Codec(RUN_ID, n_joints)
    plan = burst_plan(messages, n_joints)
    plan.arms[0] = [(round(k * spacing_s * 1e9), j, k, p) for _, j, k, p in plan.arms[0]]
    plan.answers = {(0, j, k): codec.encode(Command(k, k // n_joints, j, 0.1 * k, -0.1 * k))
                    for _, j, k, _ in plan.arms[0]}
    plan.policy = "calibration"
    return plan


def header_bytes_seen(res: Result) -> dict[str, float]:
    """Per shaped port: bytes a packet beyond the 14-byte Ethernet header and the mean size of
    the messages it carries (only meaningful for a plan of one message a packet)."""
    sizes = payload_sizes(res.plan)
    out = {}
    for medium, c in res.tc.items():
        link = SAMPLE if medium in ("up:arm0", "down:ctrl") else COMMAND
        mean = float(np.mean([n for m, n in sizes.items() if m[1] == link]))
        out[medium] = round(c["bytes"] / max(c["packets"], 1) - 14 - mean, 1)
    return out


# -- the roles (each a process in its own namespace) -------------------------------------------


def _session(connect: str) -> Any:
    from etc_cosim.wire.transport import NetConfig, open_session

    deadline = time.monotonic() + READY_S
    while True:
        try:
            return open_session(NetConfig("client", connect=(connect,)))
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def _publisher(session: Any, key: str) -> Any:
    import zenoh

    return session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK,
                                     reliability=zenoh.Reliability.RELIABLE, express=True)


def _await_match(pubs: Iterable[Any], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    for pub in pubs:
        while not pub.matching_status.matching:
            if time.monotonic() > deadline:
                raise TimeoutError(f"no subscriber for {pub.key_expr} within {timeout_s:g} s")
            time.sleep(0.005)


def _sleep_until(t_ns: int) -> None:
    dt = t_ns - time.monotonic_ns()
    if dt > 0:
        time.sleep(dt / 1e9)


def _wait_end() -> None:
    """Say this role has all it will get, and keep the session (and what it still has to
    send) open until the parent says every role is done."""
    print("received", flush=True)
    sys.stdin.readline()


def arm_role(plan: Plan, arm: int, connect: str, out: Path, settle_s: float) -> None:
    codec = Codec(RUN_ID, plan.n_joints)
    msgs = plan.arms[arm]
    expected = sum(1 for key in plan.answers if key[0] == arm)
    got: list[tuple[str, bytes, int]] = []
    done = threading.Event()

    def on_command(s: Any) -> None:
        got.append((str(s.key_expr), bytes(s.payload), time.monotonic_ns()))
        if len(got) >= expected:
            done.set()

    with _session(connect) as session:
        pubs = {j: _publisher(session, f"bn/{arm}/{SAMPLE}/{j}") for j in range(plan.n_joints)}
        sub = session.declare_subscriber(f"bn/{arm}/{COMMAND}/*", on_command)
        _await_match(pubs.values(), READY_S)
        print("ready", flush=True)
        t0 = int(sys.stdin.readline())
        sent = []
        for t, j, k, payload in msgs:
            _sleep_until(t0 + t)
            ts = time.monotonic_ns()
            pubs[j].put(payload)
            sent.append((j, k, ts))
        if expected:
            done.wait(max(0.0, (t0 + plan.end_ns - time.monotonic_ns()) / 1e9) + settle_s)
        _wait_end()
        sub.undeclare()
        recv = []
        for key, payload, ts in list(got):
            j = int(key.rsplit("/", 1)[1])
            recv.append((j, codec.decode(COMMAND, payload, j).k, ts))
    out.write_bytes(msgpack.packb({"sent": sent, "recv": recv}))


def ctrl_role(plan: Plan, connect: str, out: Path, settle_s: float) -> None:
    codec = Codec(RUN_ID, plan.n_joints)
    inbox: queue.SimpleQueue[tuple[str, bytes, int]] = queue.SimpleQueue()
    expected = sum(len(m) for m in plan.arms)
    with _session(connect) as session:
        sub = session.declare_subscriber(
            f"bn/*/{SAMPLE}/*", lambda s: inbox.put((str(s.key_expr), bytes(s.payload),
                                                     time.monotonic_ns())))
        pubs = {(a, j): _publisher(session, f"bn/{a}/{COMMAND}/{j}")
                for a in range(len(plan.arms)) for j in range(plan.n_joints)
                if any(key[:2] == (a, j) for key in plan.answers)}
        print("ready", flush=True)
        t0 = int(sys.stdin.readline())
        _await_match(pubs.values(), READY_S)
        deadline = t0 + plan.end_ns + int(settle_s * 1e9)
        recv: list[tuple[int, int, int, int]] = []
        sent: list[tuple[int, int, int, int]] = []
        while len(recv) < expected:
            try:
                key, payload, ts = inbox.get(timeout=max(0.0, (deadline - time.monotonic_ns())
                                                         / 1e9))
            except queue.Empty:
                break
            _, a_, _, j_ = key.split("/")
            a, j = int(a_), int(j_)
            k = codec.decode(SAMPLE, payload, j).k
            recv.append((a, j, k, ts))
            answer = plan.answers.get((a, j, k))
            if answer is not None:
                t_put = time.monotonic_ns()
                pubs[(a, j)].put(answer)
                sent.append((a, j, k, t_put))
        _wait_end()
        sub.undeclare()
    out.write_bytes(msgpack.packb({"sent": sent, "recv": recv}))


def _main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m etc_cosim.shell.bottleneck")
    ap.add_argument("role", choices=("arm", "ctrl"))
    ap.add_argument("--plan", type=Path, required=True)
    ap.add_argument("--arm", type=int, default=0)
    ap.add_argument("--connect", required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--settle", type=float, default=SETTLE_S)
    args = ap.parse_args(argv)
    plan = Plan.load(args.plan)
    if args.role == "arm":
        arm_role(plan, args.arm, args.connect, args.out, args.settle)
    else:
        ctrl_role(plan, args.connect, args.out, args.settle)
    return 0


# -- the experiment ----------------------------------------------------------------------------

Key = tuple[int, str, int, int]          # (arm, link, joint, k)


@dataclass
class Result:
    """What one bottleneck run measured, with the models' latencies of the same messages."""

    plan: Plan
    shaping: netns.Shaping | None
    shape: str
    sent: dict[Key, int]                 # ns, relative to the plan's t = 0
    received: dict[Key, int]
    tc: dict[str, dict[str, int]]        # the shaped ports' counters, by the model's medium
    header_bytes: int = HEADER_BYTES
    model: dict[Key, int] = field(default_factory=dict)      # the ethernet model's latency, ns
    bucket: dict[Key, int] = field(default_factory=dict)     # the token-bucket replay's, ns
    packed: dict[Key, int] = field(default_factory=dict)     # the same, messages packed
    utilisation: dict[str, float] = field(default_factory=dict)
    also: dict[str, dict[Key, int]] = field(default_factory=dict)    # e.g. "no tbf": measured

    def measured(self) -> dict[Key, int]:
        return {m: self.received[m] - t for m, t in self.sent.items() if m in self.received}

    def lost(self) -> int:
        return sum(1 for m in self.sent if m not in self.received)

    def columns(self) -> list[tuple[str, dict[Key, int]]]:
        """(name, latency of each message in ns): measured, the other runs of the same plan
        (`also`), the models."""
        meas = self.measured()
        cols = [("measured", meas), *self.also.items()]
        if self.model:
            cols += [("ethernet", {m: x for m, x in self.model.items() if m in meas}),
                     ("tbf replay", {m: x for m, x in self.bucket.items() if m in meas}),
                     ("tbf packed", {m: x for m, x in self.packed.items() if m in meas})]
        return cols

    def rows(self) -> list[dict[str, Any]]:
        """Percentiles in ms per link (and both), measured beside each model."""
        out = []
        for link in (SAMPLE, COMMAND, "all"):
            row: dict[str, Any] = {"link": link,
                                   "messages": sum(1 for m in self.sent if link in ("all", m[1]))}
            for name, lat in self.columns():
                row[name] = percentiles([x for m, x in lat.items() if link in ("all", m[1])])
            if row["messages"]:
                out.append(row)
        return out

    def table(self) -> str:
        lines = [f"{'link':8}{'messages':>9}  {'':11}{'p50':>9}{'p90':>9}{'p99':>9}{'max':>9}"
                 "   (ms)"]
        names = [name for name, _ in self.columns()]
        for row in self.rows():
            for i, name in enumerate(names):
                p = row[name]
                head = f"{row['link']:8}{row['messages']:>9}" if i == 0 else " " * 17
                lines.append(f"{head}  {name:11}" + "".join(
                    f"{p[q]:9.3f}" if p[q] is not None else f"{'-':>9}"
                    for q in ("p50", "p90", "p99", "max")))
        return "\n".join(lines)

    def summary(self) -> dict[str, Any]:
        return {"policy": self.plan.policy, "arms": len(self.plan.arms),
                "rate_bps": self.shaping.rate_bps if self.shaping else None,
                "burst_bytes": self.shaping.burst_bytes if self.shaping else None,
                "shape": self.shape, "header_bytes": self.header_bytes,
                "messages": len(self.sent), "lost": self.lost(), "rows": self.rows(),
                "utilisation": self.utilisation, "tc": self.tc}


def percentiles(values_ns: list[int]) -> dict[str, float | None]:
    if not values_ns:
        return {"p50": None, "p90": None, "p99": None, "max": None}
    a = np.asarray(values_ns, float) / 1e6
    p50, p90, p99 = np.percentile(a, [50, 90, 99])
    return {"p50": float(p50), "p90": float(p90), "p99": float(p99), "max": float(a.max())}


def _spawn(topo: netns.Topology, ns: str, argv: list[str], procs: list[subprocess.Popen],
           pin: int | None = None) -> subprocess.Popen:
    if pin is not None:       # taskset execs the command: the PID stays the command's
        argv = ["taskset", "-c", str(pin), *argv]
    # unbuffered: select() on the pipe sees every line
    p = subprocess.Popen(topo.cmd(ns, argv), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                         bufsize=0)
    procs.append(p)
    return p


def _await_line(p: subprocess.Popen, want: str, what: str, timeout_s: float) -> None:
    import select

    assert p.stdout is not None
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        if not select.select([p.stdout], [], [], left)[0]:
            break
        line = p.stdout.readline().decode(errors="replace")
        if not line:
            raise RuntimeError(f"{what} exited ({p.wait()}) before saying {want!r}")
        if line.startswith(want):
            return
    raise RuntimeError(f"{what} did not say {want!r} within {timeout_s:g} s")


def _tell(procs: Iterable[subprocess.Popen], line: str) -> None:
    for p in procs:
        assert p.stdin is not None
        p.stdin.write(f"{line}\n".encode())
        p.stdin.flush()


def experiment(plan: Plan, shaping: netns.Shaping | None, shape: str = "all",
               header_bytes: int = HEADER_BYTES, prefix: str = "",
               settle_s: float = SETTLE_S, pin: int | None = None) -> Result:
    """Build the namespaces, run the plan through them, tear everything down, and compare.

    pin: run every process of the run on this CPU (on a VM whose idle CPUs halt, a wake-up
    across CPUs costs tens of microseconds)."""
    arms = len(plan.arms)
    procs: list[subprocess.Popen] = []
    with tempfile.TemporaryDirectory(prefix="etc-bottleneck-") as tmp, \
            netns.Topology(arms, shaping, shape, prefix) as topo:   # type: ignore[arg-type]
        try:
            os.chmod(tmp, 0o755)
            plan_file = Path(tmp) / "plan.msgpack"
            plan.dump(plan_file)
            role = [*ETC_COSIM[:2], "-m", "etc_cosim.shell.bottleneck"]
            router = _spawn(topo, topo.switch, [*ETC_COSIM, "router", "--listen",
                                                f"tcp/0.0.0.0:{netns.ROUTER_PORT}"], procs, pin)
            ctrl = _spawn(topo, topo.ctrl, [*role, "ctrl", "--plan", str(plan_file),
                                            "--connect", topo.endpoint_for_ctrl(),
                                            "--out", f"{tmp}/ctrl.msgpack",
                                            "--settle", str(settle_s)], procs, pin)
            arm_procs = [_spawn(topo, topo.arm[i], [
                *role, "arm", "--plan", str(plan_file), "--arm", str(i),
                "--connect", topo.endpoint_for_arm(i), "--out", f"{tmp}/arm{i}.msgpack",
                "--settle", str(settle_s)], procs, pin)
                for i in range(arms)]
            # all started at once: the clients retry until the router is up, the arms'
            # publishers wait for the controller host's subscriber
            _await_line(router, "router ready", "the router", READY_S)
            _await_line(ctrl, "ready", "the controller host", READY_S)
            for i, p in enumerate(arm_procs):
                _await_line(p, "ready", f"arm {i}", READY_S)
            before = {medium: topo.stats(ns, dev) for ns, dev, medium in topo.shaped()}
            t0 = time.monotonic_ns() + int(START_DELAY_S * 1e9)
            roles = (ctrl, *arm_procs)
            _tell(roles, str(t0))
            limit = START_DELAY_S + plan.end_ns / 1e9 + settle_s + READY_S
            for i, p in enumerate(roles):
                _await_line(p, "received", f"arm {i - 1}" if i else "the controller host",
                            limit)
            _tell(roles, "end")
            for p in roles:
                if p.wait(timeout=READY_S) != 0:
                    raise RuntimeError(f"a role exited with {p.returncode}")
            tc = {}
            for ns, dev, medium in topo.shaped():
                after = topo.stats(ns, dev)
                tc[medium] = {k: v - before[medium].get(k, 0) if k != "tbf" else v
                              for k, v in after.items()}
            logs = {"ctrl": msgpack.unpackb(Path(tmp, "ctrl.msgpack").read_bytes())}
            for i in range(arms):
                logs[f"arm{i}"] = msgpack.unpackb(Path(tmp, f"arm{i}.msgpack").read_bytes())
        finally:
            for p in procs:          # ours, by PID; the router last
                if p.poll() is None:
                    p.terminate()
            for p in procs:
                try:
                    p.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
    sent: dict[Key, int] = {}
    received: dict[Key, int] = {}
    for i in range(arms):
        for j, k, ts in logs[f"arm{i}"]["sent"]:
            sent[(i, SAMPLE, j, k)] = ts - t0
        for j, k, ts in logs[f"arm{i}"]["recv"]:
            received[(i, COMMAND, j, k)] = ts - t0
    for a, j, k, ts in logs["ctrl"]["recv"]:
        received[(a, SAMPLE, j, k)] = ts - t0
    for a, j, k, ts in logs["ctrl"]["sent"]:
        sent[(a, COMMAND, j, k)] = ts - t0
    res = Result(plan, shaping, shape, sent, received, tc, header_bytes)
    if shaping is not None:
        sizes = payload_sizes(plan)
        res.model, res.utilisation = ethernet_latency(sent, sizes, arms, plan.n_joints,
                                                      shaping.rate_bps, header_bytes)
        res.bucket = bucket_latency(sent, sizes, shaping, shape, header_bytes)
        res.packed = bucket_latency(sent, sizes, shaping, shape, header_bytes, packed=True)
    return res


def payload_sizes(plan: Plan) -> dict[Key, int]:
    sizes = {(a, SAMPLE, j, k): len(p) for a, msgs in enumerate(plan.arms)
             for _, j, k, p in msgs}
    sizes.update({(a, COMMAND, j, k): len(p) for (a, j, k), p in plan.answers.items()})
    return sizes


# -- the virtual models of the same network ----------------------------------------------------


def _node(arm: int, link: str) -> tuple[str, str]:
    """(sender, receiver) of a message of `link` of arm `arm`."""
    return (f"arm{arm}", "ctrl") if link == SAMPLE else ("ctrl", f"arm{arm}")


def path(m: Key) -> tuple[str, str]:
    """The media a message crosses: its sender's uplink and the switch's port to its receiver."""
    src, dst = _node(m[0], m[1])
    return f"up:{src}", f"down:{dst}"


def ethernet_latency(sent: Mapping[Key, int], sizes: Mapping[Key, int], arms: int,
                     n_joints: int, rate_bps: float, header_bytes: int,
                     ) -> tuple[dict[Key, int], dict[str, float]]:
    """Each message's latency (ns) in the `ethernet` model, every link at `rate_bps`, fed
    the messages at the instants they were sent; and its media's utilisation."""
    flows = {(a, link, j): net.Flow(*_node(a, link), link, arm=a, joint=j)
             for a in range(arms) for link in (SAMPLE, COMMAND) for j in range(n_joints)}
    params = net.EthernetParams(bit_rate=rate_bps, header_bytes=header_bytes,
                                queue_depth=1 << 20, port_depth=1 << 20)
    model = net.build(params, list(flows.values()))
    order = sorted(sent, key=lambda m: (sent[m], m))
    t_first = sent[order[0]] if order else 0
    shift = max(0, -t_first)          # the model's time starts at 0
    seqs: dict[tuple[net.Flow, int], Key] = {}
    for m in order:
        f = flows[(m[0], m[1], m[2])]
        seqs[(f, model.submit(net.to_ps((sent[m] + shift) / 1e9), f, sizes[m]))] = m
    lat = {}
    end = 0
    for d in model.deliveries_until(1 << 62):
        m = seqs[(d.flow, d.seq)]
        t = round(net.seconds(d.t) * 1e9) - shift
        lat[m] = t - sent[m]
        end = max(end, d.t)
    return lat, {k: round(v, 4) for k, v in model.utilisation(0, max(end, 1)).items()}


def bucket_latency(sent: Mapping[Key, int], sizes: Mapping[Key, int], shaping: netns.Shaping,
                   shape: str, header_bytes: int, packed: bool = False) -> dict[Key, int]:
    """Each message's latency (ns) through tbf's token buckets on the shaped links, packets
    charged as tbf charges them (the kernel's frame + overhead, at least mpu), the buckets full
    at the start, every hop in no time otherwise. A bucket of b bytes at rate R: a packet of
    L bytes leaves once the bucket holds L (FIFO), then the bucket has L less.

    packed=False: one packet a message, `header_bytes` of headers each. packed=True: as TCP
    does with data it could not send yet, the packet formed when the link can take one
    carries every message waiting (up to one MSS): one TCP/IP header a packet, the rest of
    `header_bytes` (Zenoh's framing) a message."""
    ns_per_byte = 8e9 / shaping.rate_bps
    b = shaping.burst_bytes
    per_packet = 14 + TCP_IP_BYTES + shaping.overhead if packed else 14 + shaping.overhead
    per_msg = header_bytes - TCP_IP_BYTES if packed else header_bytes

    def hop(arrivals: list[tuple[int, Key]]) -> dict[Key, int]:
        arrivals.sort()
        tokens, t_last, free, out, i = float(b), 0, 0, {}, 0
        while i < len(arrivals):
            t = max(arrivals[i][0], free)
            packet = [arrivals[i][1]]
            size = per_msg + sizes[packet[0]]
            i += 1
            while packed and i < len(arrivals) and arrivals[i][0] <= t and \
                    size + per_msg + sizes[arrivals[i][1]] <= MSS:
                packet.append(arrivals[i][1])
                size += per_msg + sizes[arrivals[i][1]]
                i += 1
            need = max(per_packet + size, shaping.mpu)
            tokens = min(b, tokens + (t - t_last) / ns_per_byte)
            if tokens >= need:
                dep, tokens = t, tokens - need
            else:
                dep, tokens = t + round((need - tokens) * ns_per_byte), 0.0
            t_last = free = dep
            out.update(dict.fromkeys(packet, dep))
        return out

    def through(links: dict[str, list[tuple[int, Key]]]) -> dict[Key, int]:
        out = {}
        for name, arrivals in links.items():
            out.update(hop(arrivals) if shaped(name) else {m: t for t, m in arrivals})
        return out

    def shaped(medium: str) -> bool:
        return shape == "all" or (shape == "shared" and medium == "down:ctrl")

    up: dict[str, list[tuple[int, Key]]] = {}
    for m, t in sent.items():
        up.setdefault(path(m)[0], []).append((t, m))
    at_switch = through(up)
    down: dict[str, list[tuple[int, Key]]] = {}
    for m, t in at_switch.items():
        down.setdefault(path(m)[1], []).append((t, m))
    return {m: t - sent[m] for m, t in through(down).items()}


if __name__ == "__main__":
    sys.exit(_main())

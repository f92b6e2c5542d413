"""The role processes: one node each on Zenoh. They own the clock, the CPU and the signals.

The plant is the time master. In lockstep it waits for its peers' liveliness, runs every sample
as soon as its answers are in, then gathers every node's counters, ends the run and reports.
Observer and controller are purely reactive and leave when the plant ends the run or vanishes.
"""

from __future__ import annotations

import logging
import os
import signal
import statistics
import sys
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

from etc_cosim.config import Scenario
from etc_cosim.outputs import report
from etc_cosim.outputs.progress import Progress
from etc_cosim.plant.node import PlantNode
from etc_cosim.protocol import (
    COMMAND,
    CONTROLLER,
    ESTIMATE,
    MEASUREMENT,
    MONITOR,
    NETWORK,
    NOCOMMAND,
    OBSERVER,
    PEERS,
    PLANT,
    TRUTH,
    Node,
)
from etc_cosim.shell import agreement, realtime, wiring
from etc_cosim.shell.options import Options
from etc_cosim.wire.endpoint import Endpoint
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.schema import (
    Codec,
    SchemaError,
    decode_stats,
    encode_report,
    encode_stats,
)
from etc_cosim.wire.transport import (
    ALIVE,
    DATA,
    END,
    GONE,
    QUERY,
    Fabric,
    NetConfig,
    TransportError,
    open_session,
    run_router,
)

log = logging.getLogger(__name__)

LATE_ITEMS = 64   # realtime: what a late plant still handles before its next sample
EVERY_SAMPLE = {PLANT: ESTIMATE, OBSERVER: MEASUREMENT}   # the link each node hears every sample


class Stop:
    """SIGINT and SIGTERM become a flag the loop checks (Python as PID 1 ignores SIGTERM)."""

    def __init__(self) -> None:
        self.flag = False
        self.fabric: Fabric | None = None
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum: int, _frame: Any) -> None:
        self.flag = True
        if self.fabric is not None:
            self.fabric.wake()


def pin(cpu: int | None) -> None:
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {cpu})
        except OSError as exc:
            log.warning("cannot pin to CPU %s: %s", cpu, exc)


def _prepare(opts: Options) -> dict[str, Any] | None:
    """Realtime: the whole preparation (realtime.py); lockstep: only the scheduling policy."""
    if opts.clock == "realtime":
        return realtime.enter(opts.rt_priority)
    realtime.schedule(opts.rt_priority)
    return None


def _attach(fabric: Fabric, node: Node, keys: Keys, opts: Options) -> None:
    hot = EVERY_SAMPLE.get(node.name) if opts.clock == "lockstep" and opts.hot_link else None
    fabric.subscribe([keys.subscription(link) for link in node.subscriptions],
                     hot=None if hot is None else keys.subscription(hot))
    control = [link for link in node.publications if link != TRUTH]
    fabric.publish(key for link in control for key in keys.keys_of(link))
    # The monitor subscribes to the whole run, which a secure router does not reveal to the
    # plant, so the truth publisher never shows a match there: the plant waits for the
    # monitor's token instead, which the monitor declares after its subscription.
    fabric.publish([keys.truth] if TRUTH in node.publications else [], await_match=False)


def _stats(ep: Endpoint, extra: dict[str, Any] | None = None) -> bytes:
    return encode_stats(ep.node.name, ep.ledger.to_dict(), extra or {})


def serve_responder(sc: Scenario, role: str, net: NetConfig, opts: Options,
                    monitored: bool = False, arm: int = 0) -> int:
    """Run the observer or the controller (of arm `arm` of a fleet) until the plant ends the
    run or disappears.

    Monitored, it joins only once it sees the monitor's token, which the monitor declares after
    its subscription: the plant starts when it sees our token, and our first answer must reach
    the monitor too (the plant's own messages travel behind the token it saw)."""
    pin(opts.pin_cpu)
    stop = Stop()
    n = sc.n_joints
    keys, codec = wiring.keys(sc, arm), Codec(sc.run.run_id, n)
    asc = wiring.arm_scenario(sc, arm)
    node = wiring.responder(asc, role, lockstep=opts.clock == "lockstep")
    runs = {"agreement": agreement.record(sc)}
    setup = _prepare(opts)
    ep = Endpoint(node, codec, keys, wiring.impairments(asc, node.subscriptions),
                  time.perf_counter if opts.clock == "realtime" else None)
    with open_session(net) as session:
        fabric = stop.fabric = Fabric(session, keys, role)
        _attach(fabric, node, keys, opts)
        fabric.watch_end()
        fabric.serve_stats()
        if monitored:
            fabric.wait_alive({MONITOR}, opts.startup_timeout_s, lambda _item: None)
        fabric.announce(opts.startup_timeout_s)
        log.info("%s live on %s", role, keys.root)
        code = 0
        plant_gone: float | None = None   # the plant's token vanished then: left, or moved?
        grace = opts.grace_s if opts.clock == "lockstep" else 0.0
        while not stop.flag:
            due = ep.next_due()
            wait = None if due is None else max(0.0, due - time.perf_counter())
            if plant_gone is not None:
                wait = max(0.0, plant_gone + grace - time.monotonic())
                if wait == 0.0:
                    print(f"etc-cosim {role}: the plant left {keys.root} without ending the run",
                          file=sys.stderr)
                    code = 3
                    break
            item = fabric.next(wait)
            fabric.send(ep.release())
            if item is None:
                continue
            tag, key, value = item
            if tag == DATA:
                fabric.send(ep.deliver(key, value))
            elif tag == QUERY:
                fabric.reply(value, _stats(ep, runs))
            elif tag == END:
                if value:   # the plant refused to start: why
                    why = value.decode(errors="replace")[:4000]
                    print(f"etc-cosim {role}: the plant did not start the run: {why}",
                          file=sys.stderr)
                    code = 2
                break
            else:
                fabric.track(item)
                if tag == GONE and key == PLANT:
                    plant_gone = time.monotonic()
                elif tag == ALIVE and key == PLANT:
                    plant_gone = None
        fabric.close()
    if setup is not None:
        realtime.leave(setup)
    return code


@dataclass
class PlantResult:
    report: report.Report | None
    trace: dict[str, Any]
    error: str | None
    diverged: bool = False


def serve_plant(sc: Scenario, net: NetConfig, opts: Options, monitored: bool = False,
                progress: bool = False, arm: int = 0) -> PlantResult:
    """Run the plant (of arm `arm` of a fleet) as time master; return the report of whatever
    was completed. A networked run's plant waits for the network component too, and reports
    its figures."""
    pin(opts.pin_cpu)
    stop = Stop()
    n = sc.n_joints
    keys, codec = wiring.keys(sc, arm), Codec(sc.run.run_id, n)
    asc = wiring.arm_scenario(sc, arm)
    plant = wiring.plant(asc, lockstep=opts.clock == "lockstep", truth=monitored)
    peers = {*PEERS, MONITOR} if monitored else set(PEERS)
    answering = (*PEERS, NETWORK) if sc.networked else PEERS    # whose counters it gathers
    ep = Endpoint(plant, codec, keys, wiring.impairments(asc, plant.subscriptions),
                  time.perf_counter if opts.clock == "realtime" else None)
    error: str | None = None
    diverged = False
    extra: dict[str, Any] = {}
    wall = 0.0
    bar = Progress(plant.samples, sc.run.period_s, enabled=progress)
    setup = _prepare(opts)
    with open_session(net) as session:
        fabric = stop.fabric = Fabric(session, keys, PLANT)
        _attach(fabric, plant, keys, opts)
        loop = _Loop(fabric, ep, plant, keys, stop, opts, bar)
        try:
            fabric.wait_alive({*peers, *answering}, opts.startup_timeout_s, loop.control)
            refused = _disagreements(fabric, sc, opts, answering)
            if refused:
                fabric.put(keys.sync("end"), refused.encode())
                fabric.wait_gone(peers, timeout_s=opts.gather_s)
                fabric.close()
                if setup is not None:
                    realtime.leave(setup)
                raise agreement.Disagreement(refused)
            fabric.announce(opts.startup_timeout_s)
            t0 = time.perf_counter()
            try:
                if opts.clock == "lockstep":
                    loop.lockstep(opts.timeout_s)
                else:
                    extra["realtime"] = loop.realtime(sc.run.period_s, opts.apply_at)
            finally:
                bar.close()
                if setup is not None:
                    extra["realtime_process"] = realtime.leave(setup)   # the plant's
            wall = time.perf_counter() - t0
            if plant.stopped:
                error, diverged = plant.stopped, True
            elif stop.flag and not plant.done:
                error = f"interrupted at sample {plant.k} of {plant.samples}"
        except TransportError as exc:
            error = str(exc)
        grace = opts.gather_s if error is None else opts.gather_failed_s
        gathered = fabric.gather([p for p in answering if p in fabric.alive], timeout_s=grace)
        ledgers = _ledgers(ep, gathered, extra, answering)
        if sc.networked:
            extra["network"] = _network_report(gathered.get(NETWORK))
            if sc.fleet.arms >= 1:
                extra["fleet"] = {"arm": arm, "arms": sc.fleet.arms}
        extra["plant"] = plant.counters()
        extra.update(wiring.report_extra(asc, plant.arm.model))
        if plant.stopped:
            extra["stopped"] = plant.stopped
        extra["faults"] = {"events": plant.faults + loop.faults,
                           "on_controller_loss": sc.control.on_controller_loss}
        trace = plant.trace.arrays()
        rep = report.build(asc, trace, ledgers, wall, "zenoh", extra)
        if monitored and rep is not None:
            fabric.put(keys.report, encode_report(rep))
            # the monitor finishes its recording before observer and controller leave: under
            # compose's --exit-code-from, the first container to exit stops all the others
            fabric.wait_gone({MONITOR}, opts.monitor_finish_s if error is None else grace)
        fabric.put(keys.sync("end"), b"")
        fabric.wait_gone(peers, timeout_s=grace)  # so that none mistakes our exit for a crash
        fabric.close()
    return PlantResult(rep, trace, error, diverged)


def _disagreements(fabric: Fabric, sc: Scenario, opts: Options,
                   peers: tuple[str, ...] = PEERS) -> str:
    """Why the peers do not run what the plant runs ("" when they do): their records, asked for
    with their counters before sample 0."""
    mine = agreement.record(sc)
    gathered = fabric.gather(peers, timeout_s=opts.gather_s)
    found: dict[str, list[str]] = {}
    for peer in peers:
        try:
            theirs = decode_stats(gathered[peer])["extra"].get("agreement")
        except KeyError:
            found[peer] = [f"the {peer} did not answer within {opts.gather_s:g} s"]
            continue
        except SchemaError as exc:
            found[peer] = [f"the {peer}'s record was refused: {exc}"]
            continue
        diffs = agreement.differences(mine, theirs, peer)
        if diffs:
            found[peer] = diffs
    return agreement.refusal(found) if found else ""


def _network_report(payload: bytes | None) -> dict[str, Any] | None:
    """The network component's figures for this arm, from its counters' reply."""
    if payload is None:
        return None
    try:
        return dict(decode_stats(payload)["extra"]["network"])
    except (SchemaError, KeyError, TypeError, ValueError) as exc:
        log.warning("the network's figures were refused: %s", exc)
        return None


def _ledgers(ep: Endpoint, gathered: dict[str, bytes], extra: dict[str, Any],
             expected: tuple[str, ...] = PEERS) -> dict[str, Any]:
    ledgers = {PLANT: ep.ledger.to_dict()}
    for name, payload in gathered.items():
        try:
            ledgers[name] = decode_stats(payload)["ledger"]
        except SchemaError as exc:
            log.warning("stats of %s rejected: %s", name, exc)
    missing = [p for p in expected if p not in ledgers]
    if missing:
        extra["missing_counters"] = missing
    return ledgers


class _Loop:
    """The plant's two drivers over one inbox."""

    def __init__(self, fabric: Fabric, ep: Endpoint, plant: PlantNode, keys: Keys, stop: Stop,
                 opts: Options, progress: Progress):
        self.fabric, self.ep, self.plant, self.keys, self.stop = fabric, ep, plant, keys, stop
        self.opts, self.progress = opts, progress
        self.faults: list[dict[str, Any]] = []
        # peers whose token vanished: when, and which process held it; lost once gone for the
        # grace (lockstep), unless that very process reappears (it moved to another router)
        self.grace_s = opts.grace_s if opts.clock == "lockstep" else 0.0
        self._gone: dict[str, tuple[float, str]] = {}

    def _up(self, node: str) -> bool:
        return self.plant.controller_up if node == CONTROLLER else self.plant.observer_up

    def _fault(self, node: str, event: str) -> None:
        self.faults.append({"node": node, "event": event, "sample": self.plant.k,
                            "wall_time": time.time()})
        log.warning("the %s %s at sample %d", node, event, self.plant.k)

    def control(self, item: tuple[int, str, Any]) -> None:
        """Everything that is not control-link data."""
        tag, key, instance = item
        self.fabric.track(item)
        if tag == GONE and key in PEERS and self._up(key) and key not in self.fabric.alive:
            self._gone.setdefault(key, (time.monotonic(), instance))
            self.check_gone()
        elif tag == ALIVE and key in self._gone:
            if self._gone.pop(key)[1] == instance:
                log.info("the %s moved to another router", key)   # it did not leave
            else:                                   # a new process replaced it
                self._lost(key)
                self.control(item)
        elif tag == ALIVE and key in PEERS and not self._up(key):
            self.fabric.wait_matched(self.opts.rematch_s)   # its subscriptions reach us first
            self._fault(key, "came back")
            self.plant.peer_back(key)

    def check_gone(self) -> None:
        """A peer gone for longer than the grace is lost: the plant's safe policy takes over."""
        now = time.monotonic()
        for node, (since, _) in list(self._gone.items()):
            if now - since >= self.grace_s:
                del self._gone[node]
                self._lost(node)

    def _lost(self, node: str) -> None:
        self._fault(node, "left")
        self.fabric.send(self.ep.outgoing(self.plant.peer_lost(node)))

    def _wait_s(self) -> float:
        """How long the lockstep may wait for the next item before it acts itself."""
        if not self._gone:
            return self.opts.resend_s
        first = min(since for since, _ in self._gone.values())
        return max(0.0, min(self.opts.resend_s, first + self.grace_s - time.monotonic()))

    def lockstep(self, timeout_s: float) -> None:
        fabric, ep, plant = self.fabric, self.ep, self.plant
        fabric.send(ep.start())
        heard = time.monotonic()
        while not plant.done and not self.stop.flag:
            item = fabric.next(self._wait_s())
            self.check_gone()
            if item is None:
                if time.monotonic() - heard >= timeout_s:
                    raise TransportError(f"no answer for {timeout_s:g} s at sample {plant.k}: "
                                         f"waiting for {plant.waiting_for()}")
                fabric.send(ep.resend(plant.unanswered()))   # at least once: idempotent
                continue
            if item[0] == DATA:
                heard = time.monotonic()
                fabric.send(ep.deliver(item[1], item[2]))
                self.progress.update(plant.k)
            else:
                self.control(item)

    def realtime(self, h: float, apply_at: float) -> dict[str, Any]:
        """Pace samples at h on the wall clock; count what arrives too late."""
        fabric, ep, plant, keys = self.fabric, self.ep, self.plant, self.keys
        n = len(keys.sample)
        sample_joint = {k: j for j, k in enumerate(keys.sample)}

        sent_at: list[deque[float]] = [deque() for _ in range(n)]
        rtt: list[list[float]] = [[] for _ in range(n)]
        misses = 0
        clock = time.perf_counter
        spin = self.opts.spin_us * 1e-6

        def send(wires: list[tuple[str, bytes]]) -> None:
            now = clock()
            for key, _ in wires:
                j = sample_joint.get(key)
                if j is not None:
                    sent_at[j].append(now)
            fabric.send(wires)

        def serve(until: float, early_exit: bool) -> None:
            """Handle what arrives until `until` (or, early_exit, until the plant is ready).
            Even when late, what has arrived by then is handled: a plant that catches up
            must not run its samples blind (nor stay behind for a flood: LATE_ITEMS at most)."""
            handled_late = 0
            while not (early_exit and plant.ready) and not self.stop.flag:
                remaining = until - clock()
                if remaining <= 0:
                    handled_late += 1
                    if handled_late > LATE_ITEMS:
                        return
                due = ep.next_due()
                wait = remaining - spin if due is None else min(remaining - spin, due - clock())
                item = fabric.next(max(wait, 0.0))
                fabric.send(ep.release())
                if item is None:
                    if remaining <= 0:
                        return
                    if wait <= 0:        # polling before the deadline (--spin-us)
                        os.sched_yield()   # lets Zenoh's threads take the GIL
                    continue
                if item[0] == DATA:
                    fabric.send(ep.deliver(item[1], item[2]))
                else:
                    self.control(item)

        def answered(link: str, j: int | None, lost: bool) -> None:
            """A sample's answer reached the plant's node (a command), or never will."""
            if link in (COMMAND, NOCOMMAND) and j is not None and sent_at[j]:
                sent = sent_at[j].popleft()
                if link == COMMAND and not lost:
                    rtt[j].append(clock() - sent)

        ep.observe = answered
        t0 = clock()
        send(ep.start())
        k = 0
        while not plant.done and not self.stop.flag:
            serve(t0 + (k + apply_at) * h, early_exit=True)
            outs = ep.outgoing(plant.tick())
            k += 1
            if clock() > t0 + k * h:
                misses += 1
            serve(t0 + k * h, early_exit=False)
            send(outs)
            self.progress.update(k)
        return {"samples": k, "deadline_misses": misses,
                "deadline_miss_pct": 100.0 * misses / k if k else 0.0,
                "late_estimates": plant.late_estimates, "late_commands": plant.late_commands,
                "apply_at": apply_at,
                "command_rtt_us": [_percentiles(r) for r in rtt]}


def _percentiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p50": None, "p99": None, "max": None, "count": 0}
    us = sorted(v * 1e6 for v in values)
    p99 = us[min(len(us) - 1, int(0.99 * len(us)))]
    return {"p50": statistics.median(us), "p99": p99, "max": us[-1], "count": len(us)}


def serve_router(net: NetConfig) -> int:
    stop = Stop()

    def ready() -> None:
        print(f"router ready on {', '.join(net.listen)}", flush=True)

    run_router(net, lambda: stop.flag, ready)
    return 0

"""The Zenoh transport: the only module that imports zenoh.

Each process runs one node through a Fabric: subscribers that only hand samples to the node's
thread (an unbounded inbox, so nothing is dropped and no Zenoh thread ever waits on the node),
reliable publishers with congestion control BLOCK on every key the node sends on (DROP loses
messages in loopback bursts), a liveliness token, a queryable serving the node's counters, and
the end-of-run signal.

In lockstep the link a node hears every sample (the plant's estimate, the observer's
measurement) is "hot": Zenoh's network thread puts its samples in a channel the node's thread
reads itself, with no Python callback and no second thread hop on the way (25-40 us less per
round trip here; the channel holds 65,536 samples before Zenoh's thread waits for the node).
The node's thread then sleeps in that channel, so whatever arrives elsewhere rings it: an empty
sample, with this process's secret as attachment, put on the hot key for this session only. A
heartbeat rings it too, for timeouts and signal handlers.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import os
import secrets
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from etc_cosim.wire.inbox import Inbox
from etc_cosim.wire.keys import Keys

log = logging.getLogger(__name__)

# What the node's thread takes from its inbox: (tag, key, value)
DATA, QUERY, END, ALIVE, GONE, WAKE = range(6)
MATCH_POLL_S = 0.001     # how often to look at a publisher's matching status
ROUTER_POLL_S = 0.05     # how often a router looks at its stop flag
HEARTBEAT_S = 0.02       # a hot wait wakes this often: timeouts and signals lag by this much
HOT_CAPACITY = 1 << 16   # samples a hot channel holds before Zenoh's thread waits for the node


class TransportError(RuntimeError):
    """A peer is missing, silent or gone, or the session cannot be opened."""


@dataclass(frozen=True)
class NetConfig:
    mode: str = "peer"                     # "peer", "client" or "router"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    multicast_scouting: bool = False
    lowlatency: bool = False
    extra: dict[str, Any] = field(default_factory=dict)   # any other zenoh config path -> value
    secure: str | None = None              # a folder from `etc-cosim certs`: mutual TLS
    identity: str = ""                     # whose certificate (the role) in that folder


def zenoh_config(net: NetConfig) -> zenoh.Config:
    """Map our settings onto zenoh's configuration, one `insert_json5` per setting."""
    conf = zenoh.Config()
    for path, value in settings_of(net).items():
        try:
            conf.insert_json5(path, json.dumps(value))
        except zenoh.ZError as exc:
            raise TransportError(f"zenoh setting {path} = {value!r}: {exc}") from exc
    return conf


def settings_of(net: NetConfig) -> dict[str, Any]:
    """Our settings as zenoh configuration paths and values."""
    settings: dict[str, Any] = {
        "mode": net.mode,
        "scouting/multicast/enabled": net.multicast_scouting,
        **net.extra,
    }
    if net.listen:
        settings["listen/endpoints"] = list(net.listen)
    if net.connect:
        settings["connect/endpoints"] = list(net.connect)
    if net.secure:
        d = Path(net.secure)
        key, cert = str(d / f"{net.identity}.key"), str(d / f"{net.identity}.pem")
        settings.update({
            "transport/link/tls/root_ca_certificate": str(d / "ca.pem"),
            "transport/link/tls/listen_private_key": key,
            "transport/link/tls/listen_certificate": cert,
            "transport/link/tls/connect_private_key": key,
            "transport/link/tls/connect_certificate": cert,
            "transport/link/tls/enable_mtls": True,
        })
    if net.lowlatency:
        settings["transport/unicast/lowlatency"] = True
        settings["transport/unicast/qos/enabled"] = False
    return settings


def config_file(net: NetConfig) -> dict[str, Any]:
    """The same settings as one nested config document, for zenohd's `-c FILE`."""
    doc: dict[str, Any] = {}
    for path, value in settings_of(net).items():
        node = doc
        *parents, leaf = path.split("/")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return doc


def open_session(net: NetConfig) -> zenoh.Session:
    zenoh.init_log_from_env_or("error")
    try:
        return zenoh.open(zenoh_config(net))
    except zenoh.ZError as exc:
        raise TransportError(f"cannot open a zenoh session ({net.mode}, listen {list(net.listen)}, "
                             f"connect {list(net.connect)}): {exc}") from exc


class Fabric:
    """One process's view of a run on Zenoh."""

    def __init__(self, session: zenoh.Session, keys: Keys, name: str,
                 heartbeat_s: float = HEARTBEAT_S):
        self.session, self.keys, self.name = session, keys, name
        self.heartbeat_s = heartbeat_s
        self.inbox: Inbox[tuple[int, str, Any]] = Inbox()
        self._entities: list[Any] = []          # keep every declared entity alive
        self._pubs: dict[str, zenoh.Publisher] = {}
        self._awaited: list[str] = []           # publishers `wait_matched` waits for
        self.alive: set[str] = set()            # nodes with a token
        self._tokens: dict[str, set[str]] = {}  # node -> the instances holding a token
        self.instance = f"{os.getpid()}-{secrets.token_hex(4)}"   # this process, this start
        self._hot: zenoh.Subscriber[zenoh.Handler[zenoh.Sample]] | None = None
        self._hot_key = ""
        self._secret = secrets.token_bytes(16)      # marks this process's own rings
        self._closed = threading.Event()
        self._ringing = threading.Lock()
        self._heartbeat: threading.Thread | None = None
        put = self._put

        def on_alive(s: zenoh.Sample) -> None:
            node, instance = str(s.key_expr).rsplit("/", 2)[-2:]
            put((GONE if s.kind == zenoh.SampleKind.DELETE else ALIVE, node, instance))

        live = session.liveliness()
        self._entities.append(live.declare_subscriber(keys.alive("*", "*"), on_alive,
                                                      history=True))

    # -- declarations ---------------------------------------------------------------------
    # Each role declares only what the router's access control lets it declare: a denied
    # declaration is dropped by the router, and undeclaring it at the end makes the router log
    # an error ("Unknown subscriber", "Unknown id").

    def _put(self, item: tuple[int, str, Any]) -> None:
        """From Zenoh's threads: into the inbox, and wake a node asleep on its hot link."""
        self.inbox.put(item)
        if self._hot is not None:
            self._ring()

    def _ring(self) -> None:
        # one ring at a time, and none once closing: a put racing the session's close fails
        # it ("Already borrowed")
        with self._ringing:
            if self._hot is not None:
                self.session.put(self._hot_key, b"", attachment=self._secret,
                                 allowed_destination=zenoh.Locality.SESSION_LOCAL)

    def _beat(self) -> None:
        while not self._closed.wait(self.heartbeat_s):
            self._ring()

    def watch_end(self, key: str | None = None) -> None:
        """Hear the plant's end of run (observer and controller; the plant only sends it), on
        `key` (a fleet's network: each arm's)."""
        put = self._put

        def on_end(s: zenoh.Sample) -> None:
            put((END, str(s.key_expr), s.payload.to_bytes()))

        self._entities.append(self.session.declare_subscriber(key or self.keys.sync("end"),
                                                              on_end))

    def subscribe(self, key_exprs: Iterable[str], hot: str | None = None,
                  ring: str | None = None) -> None:
        """Subscribe to each key expression; `hot` (one of them) goes to a channel instead,
        rung on `ring` (a key it matches; the hot key itself by default)."""
        put = self._put

        def on_data(s: zenoh.Sample) -> None:
            put((DATA, str(s.key_expr), s.payload.to_bytes()))

        for ke in key_exprs:
            if ke != hot:
                self._entities.append(self.session.declare_subscriber(ke, on_data))
        if hot is not None:
            self._hot_key = ring or hot
            self._hot = self.session.declare_subscriber(hot,
                                                        zenoh.handlers.FifoChannel(HOT_CAPACITY))
            self._entities.append(self._hot)
            self._heartbeat = threading.Thread(target=self._beat, name="heartbeat", daemon=True)
            self._heartbeat.start()

    def publish(self, keys: Iterable[str], express: bool = True, await_match: bool = True) -> None:
        for key in keys:
            if await_match:
                self._awaited.append(key)
            self._pubs[key] = self.session.declare_publisher(
                key, congestion_control=zenoh.CongestionControl.BLOCK,
                reliability=zenoh.Reliability.RELIABLE, express=express)

    def serve_stats(self, key: str | None = None) -> None:
        """Answer the plant's query for this node's counters (observer and controller) on
        `key` (a fleet's network: each arm's); the item names the key asked."""
        put = self._put
        key = key or self.keys.stats(self.name)
        self._entities.append(self.session.declare_queryable(
            key, lambda q: put((QUERY, key, q))))

    def wait_matched(self, timeout_s: float) -> None:
        """Wait until every awaited publisher has a subscriber."""
        deadline = time.monotonic() + timeout_s
        for key in self._awaited:
            pub = self._pubs[key]
            # zenoh's stub says bool; it is a MatchingStatus, an object that is always true
            while not pub.matching_status.matching:  # type: ignore[attr-defined]
                if time.monotonic() > deadline:
                    raise TransportError(f"{self.name}: nobody subscribes to {key} after "
                                         f"{timeout_s:g} s")
                time.sleep(MATCH_POLL_S)

    def announce(self, timeout_s: float, tokens: Iterable[str] = ()) -> None:
        """Wait until every publisher has a subscriber, then declare this node alive (on the
        keys `tokens`, when given: a fleet's network is alive in every arm)."""
        self.wait_matched(timeout_s)
        for key in tokens or [self.keys.alive(self.name, self.instance)]:
            self._entities.append(self.session.liveliness().declare_token(key))

    # -- traffic ---------------------------------------------------------------------------

    def send(self, wires: list[tuple[str, bytes]]) -> None:
        for key, payload in wires:
            self._pubs[key].put(payload)

    def put(self, key: str, payload: bytes) -> None:
        self.session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)

    def wake(self) -> None:
        """Make a blocked `next` return (from a signal handler, which runs on the node's thread:
        a hot wait has already woken up to run it)."""
        self.inbox.put((WAKE, "", None))

    def next(self, timeout_s: float | None) -> tuple[int, str, Any] | None:
        """The next item for the node, or None once `timeout_s` has passed."""
        hot = self._hot
        if hot is None:
            return self.inbox.get(timeout_s)
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            item = self.inbox.poll()
            if item is not None:
                return item
            s = hot.try_recv()
            if s is None:
                if deadline is not None and time.monotonic() >= deadline:
                    return None
                s = hot.recv()
            payload = s.payload.to_bytes()
            if payload or s.attachment is None or s.attachment.to_bytes() != self._secret:
                return DATA, str(s.key_expr), payload

    @staticmethod
    def reply(query: zenoh.Query, payload: bytes) -> None:
        query.reply(query.key_expr, payload)
        query.drop()   # finalises the query now, not whenever Python frees it

    def wait_alive(self, names: set[str], timeout_s: float,
                   on_other: Callable[[tuple[int, str, Any]], None]) -> None:
        """Block until every node in `names` holds its liveliness token."""
        deadline = time.monotonic() + timeout_s
        while not names <= self.alive:
            item = self.next(max(0.0, deadline - time.monotonic()))
            if item is None:
                missing = ", ".join(sorted(names - self.alive))
                raise TransportError(f"{self.name}: no sign of {missing} after {timeout_s:g} s "
                                     f"on {self.keys.root}")
            self.track(item)
            on_other(item)

    def wait_gone(self, names: set[str], timeout_s: float) -> None:
        """Give the named nodes up to `timeout_s` to drop their tokens; other items are dropped."""
        deadline = time.monotonic() + timeout_s
        while names & self.alive:
            item = self.next(deadline - time.monotonic())
            if item is None:
                return
            self.track(item)

    def track(self, item: tuple[int, str, Any]) -> None:
        tag, node, instance = item
        if tag in (ALIVE, GONE):
            tokens = self._tokens.setdefault(node, set())
            (tokens.add if tag == ALIVE else tokens.discard)(instance)
            (self.alive.add if tokens else self.alive.discard)(node)

    def gather(self, names: Iterable[str], timeout_s: float) -> dict[str, bytes]:
        """Ask each named node for its counters; missing answers are simply absent."""
        out = {}
        for name in names:
            for reply in self.session.get(self.keys.stats(name), timeout=timeout_s):
                if reply.ok is not None:
                    out[name] = reply.ok.payload.to_bytes()
        return out

    def close(self) -> None:
        self._closed.set()
        if self._heartbeat is not None:
            self._heartbeat.join()
        with self._ringing:
            self._hot = None
        for e in reversed(self._entities):
            with contextlib.suppress(zenoh.ZError):
                e.undeclare()
        for p in self._pubs.values():
            p.undeclare()
        self._entities.clear()
        self._pubs.clear()
        self._awaited.clear()


def token_present(net: NetConfig, key: str, timeout_s: float) -> bool:
    """Whether a liveliness token on `key` is visible from a fresh session on this fabric."""
    with open_session(net) as session:
        replies = session.liveliness().get(key, timeout=timeout_s)
        return any(r.ok is not None for r in replies)


def run_router(net: NetConfig, stop: Callable[[], bool], ready: Callable[[], None]) -> None:
    """A Python session in router mode; returns when `stop()` says so."""
    with open_session(dataclasses.replace(net, mode="router")):
        ready()
        while not stop():
            time.sleep(ROUTER_POLL_S)

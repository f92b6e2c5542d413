"""The network component of a networked run: every message that crosses the network passes
through it, like a switch, and a network model in virtual time decides when it arrives.

The same code runs in the memory transport (a receiver on the in-memory bus) and on Zenoh (a
process of its own). It is a barrier per sample: round k starts once every active plant has
said it is done with sample k (NetDone) and every message it announced has entered; then the
model steps from delivery to delivery through t_k. A sample delivered to its controller at t
is answered at t (the controller computes in no time): the switch waits for that answer and
submits it at t before it steps further. When nothing more arrives by t_k it sends each plant
its tick (what it caused for that plant in this round, and the drops through t_k). A plant
applies at sample k what the network delivered in (t_k-1, t_k].

Nothing depends on the order in which messages of one round arrive: the model orders an
instant by the flows' ranks and sequence numbers, and the switch starts a round only when all
of it is in. So a fleet's Zenoh run equals its memory run bit for bit.
"""

from __future__ import annotations

from array import array
from typing import Any

import numpy as np

from etc_cosim import network as net
from etc_cosim.protocol import COMMAND, NETDONE, NETWORK, SAMPLE, Command, NetTick, Sample
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.ledger import Ledger
from etc_cosim.wire.schema import Codec, SchemaError

Wire = tuple[str, bytes]
PERCENTILES = (50, 90, 99)


class Switch:
    """The network component for `keys` (one per arm), with `flows[(arm, link, joint)]`.

    payload_bytes: the size the model sees of every message (0: the payload's own bytes).
    measure_from_s: the latency percentiles count the messages submitted from this time on,
    and `dropped_after` the drops from then on (the deliveries and `dropped` count all).
    """

    name = NETWORK

    def __init__(self, model: net.Network, keys: list[Keys], codec: Codec,
                 flows: dict[tuple[int, str, int], net.Flow], period_s: float,
                 payload_bytes: int = 0, measure_from_s: float = 0.0):
        self.model, self.keys, self.codec = model, keys, codec
        self.via = keys[0].via
        self.h = net.to_ps(period_s)
        self.size = payload_bytes
        self._flows = flows
        n = len(keys)
        self._route: dict[str, tuple[int, str, int | None]] = {}
        for a, ks in enumerate(keys):
            for key, (link, j) in ks.into_net.items():
                self._route[key] = (a, link, j)
        self.k = 0                                   # the round: deliveries through t_k
        self.active = [True] * n                     # a stopped plant's arm is not waited for
        self._n_active = n
        self._done: list[Any] = [None] * n           # each plant's NetDone of round k
        self._got = [0] * n                          # messages of round k in, per arm
        self._complete = [False] * n
        self._n_complete = 0
        self._started = False
        self._await: dict[tuple[int, int, int], int] = {}   # (arm, joint, seq) -> its time
        self._caused = [0] * n
        self._drops: list[list[tuple[str, int, int, str]]] = [[] for _ in range(n)]
        self._round_out: list[list[Wire]] = [[] for _ in range(n)]
        self._last_round: list[list[Wire]] = [[] for _ in range(n)]
        self._last_seq: dict[str, int] = {}
        self.ledgers = [Ledger() for _ in range(n)]
        # per (arm, link): latency, queueing, transmission, propagation of each delivery (ps)
        self.latency: dict[tuple[int, str], tuple[array, array, array, array]] = {}
        self.delivered: dict[tuple[int, str], int] = {}
        self.dropped_after: dict[tuple[int, str], dict[str, int]] = {}   # from measure_from_s
        self._from = net.to_ps(measure_from_s)
        self.rounds = 0

    @property
    def subscriptions(self) -> list[str]:
        return list(self._route)

    def start(self) -> list[Wire]:
        return []

    def deliver(self, key: str, payload: bytes) -> list[Wire]:
        """Take one message that arrived on `key`; return what to send now."""
        r = self._route.get(key)
        if r is None:
            return []
        a, link, joint = r
        led = self.ledgers[a]
        try:
            msg = self.codec.decode(link, payload, joint)
        except SchemaError as exc:
            led.count_rejected(link, exc.reason, joint)
            return []
        if link == NETDONE:
            return self._done_msg(a, msg)
        assert joint is not None and (type(msg) is Sample or type(msg) is Command)
        seq = msg.seq
        if self._last_seq.get(key, -1) >= seq:       # sent again (at least once): seen
            led.deduplicated[(link, joint)] += 1
            return []
        self._last_seq[key] = seq
        led.count_received(link, joint, len(payload))
        t = self._await.pop((a, joint, seq), None) if link == COMMAND else None
        if t is None:        # entered at its sample's instant: part of the round
            if msg.k != self.k:
                led.count_rejected(link, "stale" if msg.k < self.k else "future", joint)
                return []
            t = msg.k * self.h
            self._got[a] += 1
            self._check_complete(a)
        self.model.submit(t, self._flows[(a, link, joint)], self.size or payload,
                          (self.keys[a].delivered(link, joint), payload, seq))
        return self._progress()

    def _done_msg(self, a: int, msg: Any) -> list[Wire]:
        led = self.ledgers[a]
        if msg.stop and self.active[a] and msg.k in (self.k - 1, self.k):
            self.active[a] = False       # it stopped (diverged): the others go on without it
            self._n_active -= 1
            if self._complete[a]:
                self._n_complete -= 1
                self._complete[a] = False
            return self._progress()
        if msg.k == self.k and self._done[a] is None and self.active[a]:
            self._done[a] = msg
            self._check_complete(a)
            return self._progress()
        if msg.k == self.k - 1 or (msg.k == self.k and self._done[a] == msg):
            # sent again (at least once): a plant without its tick gets the last round again
            led.deduplicated[(NETDONE, None)] += 1
            again = list(self._last_round[a]) if msg.k < self.k else []
            for key, _ in again:
                led.resent[self.keys[a].route(key) or (NETDONE, None)] += 1
            return again
        led.count_rejected(NETDONE, "stale" if msg.k < self.k else "future")
        return []

    def _check_complete(self, a: int) -> None:
        done = self._done[a]
        if (not self._complete[a] and done is not None and self.active[a]
                and self._got[a] >= done.into):
            self._complete[a] = True
            self._n_complete += 1

    def _progress(self) -> list[Wire]:
        if self._await:
            return []
        if not self._started:
            if not self._n_active or self._n_complete < self._n_active:
                return []
            self._started = True
        out: list[Wire] = []
        until = self.k * self.h
        model = self.model
        answered = COMMAND in self.via
        while (t := model.next_delivery(until)) is not None:
            for d in model.deliveries_until(t):
                f = d.flow
                self._record(d)
                a = f.arm
                if not self.active[a]:
                    continue
                key, payload, seq = d.data
                self.ledgers[a].count_sent(f.link, f.joint, len(payload))
                out.append((key, payload))
                if f.link == SAMPLE and answered:
                    self._await[(a, f.joint, seq)] = t      # its command enters at t
                else:
                    self._caused[a] += 1                   # a command for the plant
                    if f.link == COMMAND:
                        self._round_out[a].append((key, payload))
            if self._await:
                return out
        for x in model.drops_until(until + 1):
            f = x.flow
            self.ledgers[f.arm].dropped[(f.link, f.joint, x.reason)] += 1
            if x.t >= self._from:
                late = self.dropped_after.setdefault((f.arm, f.link), {})
                late[x.reason] = late.get(x.reason, 0) + 1
            self._drops[f.arm].append((f.link, f.joint, x.data[2], x.reason))
        for a, ks in enumerate(self.keys):
            if self.active[a]:
                tick = (ks.tick, self.codec.encode(NetTick(self.k, self._caused[a],
                                                           tuple(self._drops[a]))))
                out.append(tick)
                self._round_out[a].append(tick)
                self.ledgers[a].count_sent("nettick", None, len(tick[1]))
            self._last_round[a] = self._round_out[a]
        n = len(self.keys)
        self._round_out = [[] for _ in range(n)]
        self._drops = [[] for _ in range(n)]
        self._done, self._got, self._caused = [None] * n, [0] * n, [0] * n
        self._complete, self._n_complete, self._started = [False] * n, 0, False
        self.k += 1
        self.rounds = self.k
        return out

    def _record(self, d: net.Delivery) -> None:
        key = (d.flow.arm, d.flow.link)
        self.delivered[key] = self.delivered.get(key, 0) + 1
        if d.t_submit < self._from:
            return
        cols = self.latency.get(key)
        if cols is None:
            cols = self.latency[key] = (array("q"), array("q"), array("q"), array("q"))
        cols[0].append(d.t - d.t_submit)
        cols[1].append(d.queueing)
        cols[2].append(d.transmission)
        cols[3].append(d.propagation)

    # -- the report --------------------------------------------------------------------

    def awaiting(self) -> str:
        """What the switch waits for, for error messages."""
        if self._await:
            return f"{len(self._await)} commands answering delivered samples"
        missing = [a for a in range(len(self.keys)) if self.active[a] and not self._complete[a]]
        return f"round {self.k}: the traffic of arms {missing[:8]}" if missing else "nothing"

    def utilisation(self) -> dict[str, float]:
        """Each medium's busy fraction over the rounds run."""
        return self.model.utilisation(0, max(1, self.rounds) * self.h)

    def report(self, arm: int) -> dict[str, Any]:
        """The network's figures for one arm: latency per link (split, percentiles in us),
        drops by reason, and the network's utilisation."""
        led = self.ledgers[arm].to_dict()
        links = {}
        for link in self.via:
            cols = self.latency.get((arm, link))
            dropped: dict[str, int] = {}
            for lk, _j, reason, c in led["dropped"]:
                if lk == link:
                    dropped[reason] = dropped.get(reason, 0) + c
            links[link] = {
                "delivered": self.delivered.get((arm, link), 0),
                "dropped": dropped,
                "dropped_after": dict(sorted(self.dropped_after.get((arm, link), {}).items())),
                **{name: _percentiles(cols[i] if cols else array("q"))
                   for i, name in enumerate(("latency_us", "queueing_us", "transmission_us",
                                             "propagation_us"))},
            }
        return {"model": self.model.params.model, "links": links,
                **self.summary(), "arm": arm}

    def summary(self) -> dict[str, Any]:
        """What holds for the whole network: utilisation, counts, what is still in flight."""
        use = self.utilisation()
        c = self.model.counts
        in_flight = c["submitted"] - c["delivered"] - c["overflow"] - c["superseded"] - c["loss"]
        after: dict[str, int] = {}
        for drops in self.dropped_after.values():
            for reason, count in drops.items():
                after[reason] = after.get(reason, 0) + count
        return {"utilisation": use, "measured_from_s": net.seconds(self._from),
                "dropped_after": dict(sorted(after.items())),
                "utilisation_max": max(use.values()) if use else 0.0,
                "busiest": max(use, key=lambda m: use[m]) if use else None,
                "counts": dict(c), "in_flight_at_end": in_flight,
                "rounds": self.rounds, "arms": len(self.keys)}


def _percentiles(ps: array) -> dict[str, float | int | None]:
    """Nearest-rank percentiles, the mean and the maximum of picosecond values, in us."""
    n = len(ps)
    if not n:
        return {"count": 0, "mean": None, **{f"p{p}": None for p in PERCENTILES}, "max": None}
    a = np.sort(np.frombuffer(ps, dtype=np.int64))
    out: dict[str, float | int | None] = {"count": n, "mean": float(a.mean()) / 1e6}
    for p in PERCENTILES:
        out[f"p{p}"] = float(a[max(0, -(-p * n // 100) - 1)]) / 1e6
    out["max"] = float(a[-1]) / 1e6
    return out

"""The network role: the network component of a networked run as a process on Zenoh.

One process for the whole fleet. It hears what every arm's senders put on <root>/net/..., runs
the switch (etc_cosim.wire.switch, the same code as in the memory run) and publishes what it
delivers on the keys the receivers hear, and each plant's tick. In every arm's key space it
holds a liveliness token and serves its counters for that arm (its ledger, the arm's network
figures, the record of what it runs), which the plant gathers before sample 0 and at the end.
It leaves once every arm's plant has ended the run, or after a silence no live run has.
"""

from __future__ import annotations

import sys
import time

from etc_cosim.config import Scenario
from etc_cosim.protocol import NETWORK
from etc_cosim.shell import agreement, wiring
from etc_cosim.shell.options import Options
from etc_cosim.shell.roles import Stop, _prepare, pin
from etc_cosim.wire.schema import encode_stats
from etc_cosim.wire.switch import Switch
from etc_cosim.wire.transport import DATA, END, QUERY, Fabric, NetConfig, open_session

POLL_S = 0.5     # how often the loop looks at the silence while nothing arrives


def sent_keys(sw: Switch) -> list[str]:
    """Every key the switch may send on: each arm's delivered keys and its tick."""
    n = len(sw.keys[0].sample)
    return [key for ks in sw.keys
            for key in [*(ks.delivered(link, j) for link in ks.via for j in range(n)), ks.tick]]


def serve_network(sc: Scenario, net: NetConfig, opts: Options) -> int:
    """Run the network component until every arm's plant has ended the run."""
    pin(opts.pin_cpu)
    stop = Stop()
    sw = wiring.switch(sc)
    record = {"agreement": agreement.record(sc)}
    stats_of = {ks.stats(NETWORK): a for a, ks in enumerate(sw.keys)}
    end_of = {ks.sync("end"): a for a, ks in enumerate(sw.keys)}
    setup = _prepare(opts)
    code = 0
    with open_session(net) as session:
        fabric = stop.fabric = Fabric(session, sw.keys[0], NETWORK)
        fabric.subscribe(sorted({f"{ks.root}/net/**" for ks in sw.keys}))
        fabric.publish(sent_keys(sw))
        for ks in sw.keys:
            fabric.watch_end(ks.sync("end"))
            fabric.serve_stats(ks.stats(NETWORK))
        fabric.announce(opts.startup_timeout_s,
                        [ks.alive(NETWORK, fabric.instance) for ks in sw.keys])
        ended: set[int] = set()
        heard, started = time.monotonic(), False
        while not stop.flag and len(ended) < len(sw.keys):
            item = fabric.next(POLL_S)
            now = time.monotonic()
            if item is None:
                # before the first sample the plants may still be starting; after it, a live
                # run is never silent for longer than a plant waits before giving up
                silence = (opts.timeout_s + opts.gather_s) if started else opts.startup_timeout_s
                if now - heard > silence:
                    print(f"etc-cosim network: nothing heard for {silence:g} s at round {sw.k} "
                          f"(waiting for {sw.awaiting()}); leaving", file=sys.stderr)
                    code = 3
                    break
                continue
            tag, key, value = item
            if tag == DATA:
                heard, started = now, True
                fabric.send(sw.deliver(key, value))
            elif tag == QUERY:
                heard = now
                a = stats_of[key]
                fabric.reply(value, encode_stats(NETWORK, sw.ledgers[a].to_dict(),
                                                 {**record, "network": sw.report(a)}))
            elif tag == END:
                a = end_of[key]
                ended.add(a)
                if value:   # a plant refused to start: why
                    why = value.decode(errors="replace")[:4000]
                    print(f"etc-cosim network: the plant of arm {a} did not start the run: "
                          f"{why}", file=sys.stderr)
                    code = 2
            else:
                fabric.track(item)
        fabric.close()
    if setup is not None:
        from etc_cosim.shell import realtime

        realtime.leave(setup)
    return code

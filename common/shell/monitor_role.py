"""The monitor role: listens to a whole run, records it in Rerun and recounts every link.

It publishes nothing. Rerun is imported only here (through `etc_cosim.outputs.monitor`), and only
when the role starts.
"""

from __future__ import annotations

import contextlib
import time
from typing import Any

from etc_cosim.config import Scenario
from etc_cosim.core.arm import PlanarChain
from etc_cosim.protocol import LINKS, MONITOR
from etc_cosim.shell import wiring
from etc_cosim.shell.options import Options
from etc_cosim.shell.roles import Stop, pin
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.schema import Codec, SchemaError, decode_report
from etc_cosim.wire.transport import DATA, Fabric, NetConfig, open_session


def serve_monitor(sc: Scenario, net: NetConfig, opts: Options, sink: dict[str, Any]) -> int:
    """Listen to the whole run, record it in Rerun, and recount every link."""
    from etc_cosim.outputs import monitor  # rerun is imported only by the monitor

    pin(opts.pin_cpu)
    stop = Stop()
    n = sc.arm.n_joints
    keys, codec = Keys(sc.run.run_id, n), Codec(sc.run.run_id, n)
    arm = PlanarChain(wiring.arm_params(sc))
    rec = monitor.open_recording(sc.run.run_id, **sink)
    recorder = monitor.Recorder(rec, n, sc.run.period_s, arm)
    final: dict[str, Any] | None = None
    with open_session(net) as session:
        fabric = stop.fabric = Fabric(session, keys, MONITOR)
        fabric.subscribe([f"{keys.root}/**"])
        fabric.announce(opts.startup_timeout_s)
        ending_by: float | None = None   # after the end, other publishers' last messages may lag
        while not stop.flag:
            if ending_by is not None and (final is None or _counts_agree(recorder.counts, final)
                                          or time.monotonic() > ending_by):
                break
            item = fabric.next(None if ending_by is None
                               else max(0.0, ending_by - time.monotonic()))
            if item is None:
                continue
            tag, key, value = item
            if tag != DATA:
                fabric.track(item)
                continue
            if key == keys.sync("end"):   # a run that failed before its report
                ending_by = ending_by or time.monotonic() + opts.monitor_tail_s
                continue
            if key == keys.report:        # the plant waits for us to leave before its end
                with contextlib.suppress(SchemaError):
                    final = decode_report(value)
                ending_by = ending_by or time.monotonic() + opts.monitor_tail_s
                continue
            route = keys.route(key)
            if route is None:
                continue
            link, joint = route
            with contextlib.suppress(SchemaError):   # what the nodes refuse, we do not record
                recorder.hear(link, codec.decode(link, value, joint), len(value))
        recorder.flush()
        rec.flush()               # all on disk before our token goes: the plant then ends the run
        fabric.close()
    print(monitor_counts(recorder.counts, final), flush=True)
    return 0 if final is None or _counts_agree(recorder.counts, final) else 4


def _counts_agree(counts: dict[str, list[int]], final: dict[str, Any]) -> bool:
    return all(counts.get(name, [0, 0]) == [lk["sent_messages"], lk["sent_bytes"]]
               for name, lk in final["links"].items())


def monitor_counts(counts: dict[str, list[int]], final: dict[str, Any] | None) -> str:
    """The monitor's own per-link counts next to the nodes' counters."""
    lines = [f"{'monitor heard':14}{'messages':>10}{'bytes':>12}{'nodes sent':>12}"
             f"{'bytes':>12}  agree"]
    for name in LINKS:
        m, b = counts.get(name, [0, 0])
        if final is None:
            lines.append(f"{name:14}{m:>10d}{b:>12d}{'-':>12}{'-':>12}  (no report heard)")
            continue
        lk = final["links"][name]
        ok = [m, b] == [lk["sent_messages"], lk["sent_bytes"]]
        lines.append(f"{name:14}{m:>10d}{b:>12d}{lk['sent_messages']:>12d}"
                     f"{lk['sent_bytes']:>12d}  {'yes' if ok else 'NO: MISMATCH'}")
    return "\n".join(lines)



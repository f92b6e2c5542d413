"""The monitor role: listens to a whole run, records it in Rerun and recounts every link.

It publishes nothing. Rerun is imported only here (through `etc_cosim.outputs.monitor`), and only
when the role starts.
"""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path
from typing import Any

from etc_cosim.config import Scenario
from etc_cosim.protocol import LINKS, MONITOR
from etc_cosim.shell import wiring
from etc_cosim.shell.options import Options
from etc_cosim.shell.roles import Stop, pin
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.schema import Codec, SchemaError, decode_report
from etc_cosim.wire.transport import DATA, Fabric, NetConfig, open_session


def serve_monitor(sc: Scenario, net: NetConfig, opts: Options, sink: dict[str, Any],
                  counts_json: str | None = None) -> int:
    """Listen to the whole run, record it in Rerun, and recount every link; write the counts
    as JSON to `counts_json` if given."""
    from etc_cosim.outputs import monitor  # rerun is imported only by the monitor

    pin(opts.pin_cpu)
    stop = Stop()
    n = sc.n_joints
    keys, codec = Keys(sc.run.run_id, n), Codec(sc.run.run_id, n)
    rec = monitor.open_recording(sc.run.run_id, **sink)
    recorder = monitor.Recorder(rec, n, sc.run.period_s, _arm_view(sc, rec, monitor))
    final: dict[str, Any] | None = None
    with open_session(net) as session:
        fabric = stop.fabric = Fabric(session, keys, MONITOR)
        everything = f"{keys.root}/**"
        fabric.subscribe([everything], hot=everything if opts.hot_link else None,
                         ring=f"{keys.root}/ring/{MONITOR}")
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
                recorder.hear(link, codec.decode(link, value, joint), len(value), key)
        recorder.flush()
        rec.flush()               # all on disk before our token goes: the plant then ends the run
        fabric.close()
    print(monitor_counts(recorder.counts, final), flush=True)
    if counts_json:
        record = counts_record(recorder.counts, final)
        for name, heard in record["links"].items():
            heard["heard_again_messages"] = recorder.repeats.get(name, 0)
        Path(counts_json).write_text(json.dumps(record, indent=1) + "\n")
    return 0 if final is None or _counts_agree(recorder.counts, final) else 4


def _arm_view(sc: Scenario, rec: Any, monitor: Any) -> Any:
    """A planar arm in 2-D; a URDF arm in 3-D from its URDF file."""
    if sc.arm.planar:
        return monitor.PlanarView(sc.arm.l)
    model = wiring.arm_model(sc)
    return monitor.RobotView(rec, wiring.urdf_path(sc), model.joint_names, model.tip,
                             sc.initial.q, wiring.package_dirs(sc))


def _counts_agree(counts: dict[str, list[int]], final: dict[str, Any]) -> bool:
    return all(counts.get(name, [0, 0]) == [lk["sent_messages"], lk["sent_bytes"]]
               for name, lk in final["links"].items())


def counts_record(counts: dict[str, list[int]], final: dict[str, Any] | None) -> dict[str, Any]:
    """What `monitor_counts` prints, as data: per link what the monitor heard and, once the
    report was heard, what the nodes sent (None before)."""
    links: dict[str, Any] = {}
    for name in LINKS:
        m, b = counts.get(name, [0, 0])
        lk = final["links"][name] if final is not None else None
        links[name] = {"heard_messages": m, "heard_bytes": b,
                       "sent_messages": lk["sent_messages"] if lk else None,
                       "sent_bytes": lk["sent_bytes"] if lk else None,
                       "agree": [m, b] == [lk["sent_messages"], lk["sent_bytes"]] if lk else None}
    return {"report_heard": final is not None,
            "agree": final is not None and _counts_agree(counts, final), "links": links}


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



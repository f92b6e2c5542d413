"""The wall-clock bottleneck: N arms in network namespaces over real Zenoh through tbf-shaped
veths, each message's one-way latency beside the virtual ethernet model of the same network.

    sudo python bench/bottleneck.py [--arms 8] [--rate 1e6] [--policy triggers|periodic]
        [--duration S] [--seed 1] [--burst 1600] [--shape all|shared] [--baseline]
        [--pin CPU] [--trace RUN.npz] [--json OUT]
    sudo python bench/bottleneck.py --calibrate      # the headers a message carries per link

The message timing is a memory run's of the default scenario (or --scenario, --set): the
samples the triggers sent (or every sample, --policy periodic), each answered by its command;
arm i is shifted by a seeded offset. Every link is a veth to a switch namespace (a Zenoh
router), shaped both ways by tbf at --rate (--shape shared: only the switch's port to the
controller host, which every arm's samples share). Prints p50/p90/p99/max of the measured
latencies, of the ethernet model (every link at the rate, store and forward) and of a replay
of tbf's token buckets, both fed the messages at the instants they were really sent; then
what tc counted on each shaped port. See docs/bottleneck.md for what the differences mean.
Needs root and iproute2; exit 2 with the reason otherwise.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--arms", type=int, default=8)
    ap.add_argument("--rate", type=float, default=1e6, help="bit/s of every shaped link")
    ap.add_argument("--policy", choices=("triggers", "periodic"), default="triggers")
    ap.add_argument("--duration", type=float, default=None,
                    help="seconds of the scenario to send (default: the whole run)")
    ap.add_argument("--seed", type=int, default=1, help="the arms' phase offsets")
    ap.add_argument("--burst", type=int, default=1600, help="tbf's bucket, bytes")
    ap.add_argument("--limit", type=int, default=1 << 20, help="tbf's queue, bytes")
    ap.add_argument("--shape", choices=("all", "shared"), default="all")
    ap.add_argument("--header-bytes", type=int, default=None,
                    help="the model's protocol headers per frame (default: the calibrated value)")
    ap.add_argument("--settle", type=float, default=None,
                    help="seconds to wait after the last message (default 3)")
    ap.add_argument("--scenario", default=None)
    ap.add_argument("--trace", type=Path, default=None,
                    help="the memory run's trace (.npz): read it if it exists, else write it")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--calibrate", action="store_true",
                    help="sparse messages, one a packet: the header bytes tc counts per link")
    ap.add_argument("--baseline", action="store_true",
                    help="run the same plan again with no tbf, beside it (the host's own latency)")
    ap.add_argument("--pin", type=int, default=None, metavar="CPU",
                    help="run every process of the run on this CPU")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)

    import etc_cosim
    from etc_cosim.shell import bottleneck as bn
    from etc_cosim.shell import netns

    for name, value, ok in (("--arms", args.arms, 1 <= args.arms <= netns.MAX_ARMS),
                            ("--rate", args.rate, args.rate > 0),
                            ("--duration", args.duration,
                             args.duration is None or args.duration > 0),
                            ("--header-bytes", args.header_bytes,
                             args.header_bytes is None or args.header_bytes >= 0),
                            ("--settle", args.settle, args.settle is None or args.settle >= 0)):
        if not ok:
            print(f"bench/bottleneck.py: {name} = {value!r}: out of range", file=sys.stderr)
            return 2
    try:
        shaping = netns.Shaping(args.rate, args.burst, args.limit)
        netns.require()
    except netns.NetnsError as exc:
        print(f"bench/bottleneck.py: {exc}", file=sys.stderr)
        return 2

    if args.calibrate:
        plan = bn.calibration_plan()
    else:
        overrides = list(args.set)
        if args.duration is not None:
            overrides.append(f"run.duration_s={args.duration!r}")
        t = time.perf_counter()
        period_s = etc_cosim.load(args.scenario, overrides).run.period_s
        if args.trace is not None and args.trace.exists():
            with np.load(args.trace) as data:
                trace = {k: data[k] for k in data.files}
            dur = args.duration if args.duration is not None else trace["t"].size * period_s
            print(f"trace {args.trace}: {trace['t'].size} samples")
        else:
            trace = etc_cosim.run(args.scenario, overrides).trace
            dur = None
            print(f"memory run: {time.perf_counter() - t:.1f} s")
            if args.trace is not None:
                np.savez(args.trace, **trace)
        plan = bn.plan_from_trace(trace, args.arms, args.policy, args.seed, dur, period_s)
        print(f"{plan.messages()} messages for {args.arms} arms over {plan.end_ns / 1e9:.1f} s")
    header = bn.HEADER_BYTES if args.header_bytes is None else args.header_bytes
    settle = bn.SETTLE_S if args.settle is None else args.settle
    # SIGTERM as an exception, so that the namespaces are torn down on the way out
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    t = time.perf_counter()
    try:
        res = bn.experiment(plan, shaping, "all" if args.calibrate else args.shape, header,
                            settle_s=settle, pin=args.pin)
        wall = time.perf_counter() - t
        if args.baseline:
            base = bn.experiment(plan, None, "none", settle_s=settle, pin=args.pin)
            res.also["no tbf"] = base.measured()
            print(f"the same plan without tbf: {len(base.sent)} messages, lost {base.lost()}")
    except netns.NetnsError as exc:
        print(f"bench/bottleneck.py: {exc}", file=sys.stderr)
        return 2
    except (RuntimeError, TimeoutError, subprocess.TimeoutExpired) as exc:
        print(f"bench/bottleneck.py: the run failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("bench/bottleneck.py: interrupted (the namespaces are gone)", file=sys.stderr)
        return 130
    when = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    print(f"{when}  {plan.policy}, {len(plan.arms)} arms, tbf {args.rate:g} bit/s, burst "
          f"{args.burst} B, shape {res.shape}, model header_bytes {header}  ({wall:.1f} s; "
          f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())})")
    print(f"messages {len(res.sent)}, lost {res.lost()}; ethernet model utilisation "
          f"down:ctrl {res.utilisation.get('down:ctrl', 0):.3f}, up:ctrl "
          f"{res.utilisation.get('up:ctrl', 0):.3f}")
    print(res.table())
    sizes = bn.payload_sizes(plan)
    print("per shaped port: what tbf charged (its bytes + overhead a packet) against the "
          "model's frames of the same messages")
    for medium, c in res.tc.items():
        carried = [m for m in res.sent if medium in bn.path(m)]
        frames = sum(38 + max(header + sizes[m], 46) for m in carried)
        charged = c.get("bytes", 0) + shaping.overhead * c.get("packets", 0)
        print(f"  {medium:10} {c.get('packets', 0):7} packets, {charged:9} B charged "
              f"(dropped {c.get('dropped', 0)}); model: {len(carried):6} frames, {frames:9} B")
    if args.calibrate:
        print("header bytes a packet carries beyond its message:", bn.header_bytes_seen(res))
    if args.json:
        args.json.write_text(json.dumps({"date": when, "wall_s": round(wall, 1),
                                         **res.summary()}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""What a network model costs per message, model by model (medians over rounds).

    python bench/network.py [--arms 8] [--samples 2000] [--rounds 5] [--payload 16]

A lockstep fleet: every sample (1 kHz) each arm's plant sends a sample per joint (2 joints)
to its controller, always ("periodic") or with probability 0.05 ("gated"); the controller
answers each delivered sample with a command at the instant it arrives (the caller steps from
delivery to delivery with next_delivery). Timed: submissions, the stepping, the drops. Prints
microseconds of CPU time (process_time: the machine may be shared) per message and per
arm-sample, beside the messages delivered and dropped, and for scale the CPU time of one
sample of the plant's RK4 step on the default scenario, timed in the same process.
"""

from __future__ import annotations

import argparse
import random
import statistics
import time

from etc_cosim import config
from etc_cosim import network as net
from etc_cosim.shell import wiring

CONFIGS = {
    "ideal": net.IdealParams(),
    "can 1M worst": net.CanParams(bit_rate=1e6, queue_policy="newest"),
    "can 1M exact": net.CanParams(bit_rate=1e6, stuffing="exact", queue_policy="newest"),
    "ethernet 100M": net.EthernetParams(bit_rate=100e6),
    "tdma 10M": net.TdmaParams(bit_rate=10e6, slot_s=20e-6),
}


def fleet(arms: int, joints: int) -> tuple[list[net.Flow], list[net.Flow]]:
    samples = [net.Flow(f"arm{a}/plant", f"arm{a}/controller", "sample", arm=a, joint=j,
                        period_s=1e-3) for a in range(arms) for j in range(joints)]
    commands = [net.Flow(f"arm{a}/controller", f"arm{a}/plant", "command", arm=a, joint=j)
                for a in range(arms) for j in range(joints)]
    return samples, commands


def run(params: net.Common, arms: int, samples: int, p: float, payload: bytes,
        seed: int) -> tuple[float, int, int, int]:
    """(seconds, messages, delivered, dropped)."""
    sample_flows, command_flows = fleet(arms, 2)
    model = net.build(params, sample_flows + command_flows)
    answer = {f: c for f, c in zip(sample_flows, command_flows, strict=True)}
    rng = random.Random(seed)
    plan = [[f for f in sample_flows if p >= 1 or rng.random() < p] for _ in range(samples)]
    h = net.to_ps(1e-3)
    sent = delivered = dropped = 0
    t0 = time.process_time()
    for k, senders in enumerate(plan):
        for f in senders:
            model.submit(k * h, f, payload)
        sent += len(senders)
        end = (k + 1) * h
        while (t := model.next_delivery(end)) is not None:
            for d in model.deliveries_until(t):
                delivered += 1
                if d.flow.link == "sample":
                    model.submit(d.t, answer[d.flow], payload)
                    sent += 1
        dropped += len(model.drops_until(end))
    elapsed = time.process_time() - t0
    return elapsed, sent, delivered, dropped


def plant_step_us() -> float:
    sc = config.load()
    plant = wiring.plant(sc)
    q, qd, tau = tuple(sc.initial.q), (0.3, 0.2), (5.0, 4.0)
    best = []
    for _ in range(5):
        t0 = time.process_time()
        for _ in range(2000):
            plant.arm.step(0.1, q, qd, tau, sc.run.period_s, 1)
        best.append((time.process_time() - t0) / 2000 * 1e6)
    return min(best)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--arms", type=int, default=8)
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--payload", type=int, default=16, help="bytes per message")
    args = ap.parse_args()
    payload = bytes(random.Random(1).randrange(256) for _ in range(args.payload))
    print(f"{args.arms} arms x 2 joints, {args.samples} samples, {args.payload} B a message, "
          f"median of {args.rounds} rounds")
    print(f"{'model':16} {'traffic':9} {'messages':>9} {'delivered':>9} {'dropped':>8} "
          f"{'us/message':>10} {'us/arm-sample':>13}")
    for name, params in CONFIGS.items():
        for traffic, p in (("periodic", 1.0), ("gated", 0.05)):
            rounds = [run(params, args.arms, args.samples, p, payload, seed)
                      for seed in range(args.rounds)]
            per_msg = statistics.median(s / n * 1e6 for s, n, _, _ in rounds)
            per_arm = statistics.median(s / (args.arms * args.samples) * 1e6
                                        for s, *_ in rounds)
            _, n, ok, lost = rounds[0]
            print(f"{name:16} {traffic:9} {n:9} {ok:9} {lost:8} {per_msg:10.2f} {per_arm:13.2f}")
    print(f"for scale: one RK4 step of the default plant, {plant_step_us():.2f} us")


if __name__ == "__main__":
    main()

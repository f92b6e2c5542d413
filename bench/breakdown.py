"""Where one lockstep sample's time goes: each piece of the reference run timed alone (us).

    python bench/breakdown.py [--scenario scenarios/panda.toml]
"""

from __future__ import annotations

import argparse
import timeit

from etc_cosim import config
from etc_cosim.protocol import Estimate, Measurement
from etc_cosim.shell import wiring
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.schema import Codec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenario", help="scenario TOML file (default: the paper's)")
    sc = config.load(ap.parse_args().scenario)
    n = sc.n_joints
    plant, obs = wiring.plant(sc), wiring.observer(sc)
    codec, keys = Codec(sc.run.run_id, n), Keys(sc.run.run_id, n)
    q = tuple(x + 0.1 for x in sc.initial.q)
    qd = tuple(0.3 - 0.1 * j for j in range(n))
    tau = tuple(5.0 - j for j in range(n))
    w = tuple(0.01 * (j + 1) for j in range(n))
    qdd = tuple(1.0 + j for j in range(n))
    meas = Measurement(7, 0.007, q, qd, qdd, tau)
    est = Estimate(7, w)
    meas_b, est_b = codec.encode(meas), codec.encode(est)
    act = plant.actuator
    fxo = obs.fxo
    traj = wiring.trajectory(sc)
    pieces = {
        "plant RK4 step (4 x accel)": lambda: plant.arm.step(0.1, q, qd, tau, 1e-3, 1),
        "plant accel (measured q'')": lambda: plant.arm.accel(0.1, q, qd, tau),
        "observer update (17)-(19)": lambda: fxo.update(q, qd, qdd, tau),
        f"sensor: both triggers, {n} joints": lambda: plant.sensor.check(0.1, q, qd),
        "servo torque (36)": lambda: act.torque(0.1, q, qd, w),
        "trajectory x_d(t)": lambda: traj.at(0.1),
        "encode measurement": lambda: codec.encode(meas),
        "decode measurement": lambda: codec.decode("measurement", meas_b),
        "encode estimate": lambda: codec.encode(est),
        "decode estimate": lambda: codec.decode("estimate", est_b),
        "key route lookup": lambda: keys.route(keys.measurement),
    }
    total = 0.0
    for name, fn in pieces.items():
        n = 20000
        us = min(timeit.repeat(fn, number=n, repeat=5)) / n * 1e6
        total += us
        print(f"{name:36} {us:7.2f} us")
    print(f"{'sum of the pieces':36} {total:7.2f} us per sample "
          f"(x {sc.run.samples:,} = {total * 1e-6 * sc.run.samples:.2f} s)")


if __name__ == "__main__":
    main()

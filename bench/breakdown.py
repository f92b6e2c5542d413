"""Where one lockstep sample's time goes: each piece of the reference run timed alone (us).

    python bench/breakdown.py
"""

from __future__ import annotations

import timeit

from etc_cosim import config
from etc_cosim.protocol import Estimate, Measurement
from etc_cosim.shell import wiring
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.schema import Codec


def main() -> None:
    sc = config.load()
    plant, obs = wiring.plant(sc), wiring.observer(sc)
    codec, keys = Codec("default", 2), Keys("default", 2)
    q, qd, tau, w = (0.1, 0.2), (0.3, -0.1), (5.0, 1.0), (0.01, 0.02)
    meas = Measurement(7, 0.007, q, qd, (1.0, 2.0), tau)
    est = Estimate(7, w)
    meas_b, est_b = codec.encode(meas), codec.encode(est)
    act = plant.actuator
    fxo = obs.fxo
    traj = wiring.trajectory(sc)
    pieces = {
        "plant RK4 step (4 x accel)": lambda: plant.arm.step(0.1, q, qd, tau, 1e-3, 1),
        "plant accel (measured q'')": lambda: plant.arm.accel(0.1, q, qd, tau),
        "observer update (17)-(19)": lambda: fxo.update(q, qd, (1.0, 2.0), tau),
        "sensor: both triggers, 2 joints": lambda: plant.sensor.check(0.1, q, qd),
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
    print(f"{'sum of the pieces':36} {total:7.2f} us per sample (x 40,000 = {total * 0.04:.2f} s)")


if __name__ == "__main__":
    main()

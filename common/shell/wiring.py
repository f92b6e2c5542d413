"""The one place where scenario settings become core objects and nodes.

The nodes never read the scenario: the shell builds their parts here and hands them over.
"""

from __future__ import annotations

from collections.abc import Callable

from etc_cosim.config import Scenario
from etc_cosim.controller.node import ControllerNode
from etc_cosim.core.arm import ArmModel, LinkParams, make_arm
from etc_cosim.core.laws import LawGains
from etc_cosim.core.trajectory import SumOfSines
from etc_cosim.observer.fxo import FixedTimeObserver, ObserverGains
from etc_cosim.observer.node import ObserverNode
from etc_cosim.plant.actuator import Actuator
from etc_cosim.plant.disturbance import Disturbance
from etc_cosim.plant.dynamics import TrueArm
from etc_cosim.plant.node import PlantNode
from etc_cosim.plant.sensor import Sensor
from etc_cosim.protocol import COMMAND, OBSERVER, SAMPLE, Node
from etc_cosim.wire.impair import LinkModel


def arm_params(sc: Scenario) -> LinkParams:
    a = sc.arm
    return LinkParams(m=a.m, l=a.l, r=a.r, I=a.I, g=a.g)


def arm_model(sc: Scenario) -> ArmModel:
    return make_arm(sc.arm.model, arm_params(sc))


def trajectory(sc: Scenario) -> SumOfSines:
    t = sc.trajectory
    return SumOfSines(t.offset, t.amplitude, t.omega, t.phase)


def position_gains(sc: Scenario) -> LawGains:
    c = sc.control
    return LawGains.from_paper((c.k1, c.k2, c.k3, c.k4), c.m, c.n)


def velocity_gains(sc: Scenario) -> LawGains:
    c = sc.control
    return LawGains.from_paper((c.k5, c.k6, c.k7, c.k8), c.m, c.n)


def impairments(sc: Scenario, links: tuple[str, ...]) -> dict[str, LinkModel]:
    """The models of those of `links` that the scenario impairs."""
    cfg = {SAMPLE: sc.impair.sample, COMMAND: sc.impair.command}
    return {link: LinkModel(sc.impair.seed, link, cfg[link], sc.run.period_s)
            for link in links if link in cfg and cfg[link].active}


def command_delay(sc: Scenario) -> Callable[[int, int], int] | None:
    """Whole samples a sample and its command spend on the two gated links, by (joint, seq)."""
    models = [m for m in impairments(sc, (SAMPLE, COMMAND)).values()
              if m.cfg.delay_ms or m.cfg.jitter_ms]
    if not models:
        return None
    return lambda joint, seq: sum(m.delay_ticks(joint, seq) for m in models)


def plant(sc: Scenario, lockstep: bool = True, truth: bool = False) -> PlantNode:
    d = sc.disturbance
    model = arm_model(sc)
    traj = trajectory(sc)
    dist = (Disturbance(d.c_ratio, d.g_ratio, d.force, d.force_omega, d.force_gain)
            if d.enabled else None)
    sensor = Sensor(traj, position_gains(sc), velocity_gains(sc), sc.trigger.rho_p,
                    sc.trigger.rho_nu, sc.trigger.etc)
    actuator = Actuator(model, traj, sc.run.period_s, sc.control.initial_jump)
    return PlantNode(TrueArm(model, dist), sensor, actuator, period_s=sc.run.period_s,
                     substeps=sc.run.substeps, samples=sc.run.samples, q0=sc.initial.q,
                     qd0=sc.initial.qd, lockstep=lockstep, truth=truth,
                     resend_after=sc.trigger.resend_after,
                     on_controller_loss=sc.control.on_controller_loss,
                     command_delay=command_delay(sc))


def observer(sc: Scenario) -> ObserverNode:
    o = sc.observer
    gains = ObserverGains(o.lambda1, o.lambda2, o.eps1, o.eps1p, o.eps1pp, o.eps2, o.eps2p,
                          o.eps2pp, o.gamma)
    return ObserverNode(FixedTimeObserver(arm_model(sc), gains, sc.run.period_s, o.chi1_update))


def controller(sc: Scenario, lockstep: bool = True) -> ControllerNode:
    return ControllerNode(trajectory(sc), position_gains(sc), velocity_gains(sc), sc.arm.n_joints,
                          lockstep=lockstep)


def responder(sc: Scenario, role: str, lockstep: bool = True) -> Node:
    """The observer or the controller node of a scenario."""
    return observer(sc) if role == OBSERVER else controller(sc, lockstep)

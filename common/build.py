"""The one place where scenario settings become core objects."""

from __future__ import annotations

from common.arm import ArmModel, LinkParams, make_arm
from common.config import Scenario
from common.impair import LinkModel
from common.keys import COMMAND, SAMPLE
from common.laws import LawGains
from common.trajectory import SumOfSines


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

"""The one place where scenario settings become core objects and nodes.

The nodes never read the scenario: the shell builds their parts here and hands them over.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, replace
from typing import Any

import numpy as np

from etc_cosim import network as net
from etc_cosim.config import ConfigError, Scenario, Tables
from etc_cosim.controller.node import ControllerNode
from etc_cosim.core.arm import ArmModel, JointLimits, LinkParams, TwoLinkArm
from etc_cosim.core.laws import JointLaws
from etc_cosim.core.params import per_joint
from etc_cosim.core.plugins import NU, LawContext, ObserverContext, P, Trigger, TriggerContext
from etc_cosim.core.trajectory import SumOfSines
from etc_cosim.observer.node import ObserverNode
from etc_cosim.plant import trace
from etc_cosim.plant.actuator import Actuator, TorqueLimits
from etc_cosim.plant.disturbance import Disturbance
from etc_cosim.plant.dynamics import TrueArm
from etc_cosim.plant.node import Limits, PlantNode
from etc_cosim.plant.sensor import Readout, Sensor
from etc_cosim.protocol import COMMAND, CONTROLLER, OBSERVER, PLANT, SAMPLE, Node
from etc_cosim.registry import LAWS, OBSERVERS, REGISTRIES, TRIGGERS
from etc_cosim.wire.impair import LinkModel
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.schema import MAX_ABS, Codec
from etc_cosim.wire.switch import Switch


def arm_params(sc: Scenario) -> LinkParams:
    a = sc.arm
    return LinkParams(m=a.m, l=a.l, r=a.r, I=a.I, g=a.g)


ROBOTS_EXTRA = "pip install 'etc-cosim[robots]'"


def arm_model(sc: Scenario) -> ArmModel:
    """The scenario's arm; a model that cannot be built is a ConfigError naming the setting."""
    a = sc.arm
    if a.model == "two_link":
        return TwoLinkArm(arm_params(sc))
    try:
        from etc_cosim.core import pinocchio_arm as pa
    except ImportError as exc:
        raise ConfigError(f"arm.model = {a.model!r}: needs Pinocchio ({exc.name} is not "
                          f"installed): {ROBOTS_EXTRA}") from None
    try:
        if a.model == "chain":
            model: ArmModel = pa.planar_chain(arm_params(sc))
        elif a.robot:
            model = pa.from_robot(a.robot, a.joints, a.tool_frame)
        else:
            model = pa.from_urdf(a.urdf, a.joints, a.tool_frame)
    except pa.ArmError as exc:
        raise ConfigError(str(exc)) from None
    if model.n != sc.n_joints:
        raise ConfigError(f"initial.q = {sc.initial.q!r}: needs one entry per controlled joint "
                          f"({model.n}: {', '.join(model.joint_names)})")
    return model


def arm_report(sc: Scenario, model: ArmModel) -> dict[str, Any]:
    """What the report says of the arm: its kind, origin, controlled joints and tool frame."""
    a = sc.arm
    return {"model": a.model, "robot": a.robot or None, "urdf": a.urdf or None,
            "joints": list(model.joint_names), "locked": list(getattr(model, "locked", ())),
            "tool_frame": getattr(model, "tool_frame", "")}


def package_dirs(sc: Scenario) -> tuple[str, ...]:
    """Where a URDF's package:// files resolve: arm.package_dirs, and a named robot's share."""
    if sc.arm.robot:
        from etc_cosim.core import pinocchio_arm as pa

        return (*sc.arm.package_dirs, str(pa.share_dir()))
    return sc.arm.package_dirs


def urdf_path(sc: Scenario) -> str:
    """The URDF file a urdf scenario's arm comes from (for the 3-D view)."""
    if sc.arm.model != "urdf":
        raise ValueError(f"arm.model = {sc.arm.model!r} has no URDF")
    if sc.arm.urdf:
        return sc.arm.urdf
    from etc_cosim.core import pinocchio_arm as pa

    return str(pa.robot_urdf(sc.arm.robot)[0])


def trajectory(sc: Scenario) -> SumOfSines:
    t = sc.trajectory
    return SumOfSines(t.offset, t.amplitude, t.omega, t.phase)


def joint_laws(sc: Scenario) -> tuple[JointLaws, ...]:
    """Each joint's laws, built by the law plugin `control.law` from its table."""
    c, n = sc.control, sc.n_joints
    law = LAWS.load(c.law)
    return tuple(JointLaws(*(_built(law.build, c.params, LawContext(j, loop, n), f"law {c.law!r}")
                             for loop in (P, NU)))
                 for j in range(n))


def triggers(sc: Scenario, laws: tuple[JointLaws, ...]) -> tuple[tuple[Trigger, Trigger], ...]:
    """Per joint, the policies of ETM-p and ETM-nu (`trigger.kind`, `kind_p`, `kind_nu`)."""
    t, n, h = sc.trigger, sc.n_joints, sc.run.period_s

    def one(loop: str, j: int) -> Trigger:
        kind = t.kind_of(loop)
        ctx = TriggerContext(j, loop, laws[j].of(loop), h, n)
        return _built(TRIGGERS.load(kind).build, t.params_of(loop), ctx, f"trigger {kind!r}")

    return tuple((one(P, j), one(NU, j)) for j in range(n))


def _built(build: Callable[[Any, Any], Any], params: Any, ctx: Any, what: str) -> Any:
    """A plugin's component; a plugin that fails to build is a ConfigError naming it."""
    try:
        return build(params, ctx)
    except Exception as exc:   # third-party code: whatever it raises is its refusal
        where = f" for joint {ctx.joint + 1}, loop {ctx.loop}" if hasattr(ctx, "joint") else ""
        raise ConfigError(f"{what} cannot be built{where}: {type(exc).__name__}: "
                          f"{exc}") from None


def check(sc: Scenario) -> None:
    """Build every part a run needs from the scenario, so that an arm or a plugin that cannot be
    had is refused before any process starts (a ConfigError naming it)."""
    triggers(sc, joint_laws(sc))
    observer(sc)
    torque_limits(sc, arm_model(sc))
    if sc.networked:
        network_model(sc)


def plugins_in_use(sc: Scenario) -> list[tuple[str, str]]:
    """(kind, name) of every plugin the scenario runs, in a fixed order."""
    kinds = dict.fromkeys((sc.trigger.kind_of(P), sc.trigger.kind_of(NU)))
    return [*(("trigger", k) for k in kinds), ("law", sc.control.law),
            ("observer", sc.observer.kind)]


def manifest(sc: Scenario) -> list[dict[str, str]]:
    """What identifies each plugin the scenario runs: name, distribution, version, code digest."""
    return [REGISTRIES[kind].manifest(name) for kind, name in plugins_in_use(sc)]


def report_extra(sc: Scenario, model: ArmModel) -> dict[str, Any]:
    """What the report says of a run beyond its figures: the arm, and the plugins that are not
    this distribution's own (the paper's scheme names none)."""
    extra: dict[str, Any] = {"arm": arm_report(sc, model)}
    lims = limits_report(sc, model)
    if lims:
        extra["limits"] = lims
    if sc.sensor.active:
        extra["sensor"] = _as_plain(sc.sensor)
    plugins = [m for m in manifest(sc) if m["distribution"] != "etc-cosim"]
    if plugins:
        extra["plugins"] = plugins
    return extra


def _as_plain(cfg: Any) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(cfg).items()}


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


def check_trace_budget(sc: Scenario) -> None:
    """Refuse, before anything runs, a run whose trace would not fit its memory budget."""
    need_mb = (sc.run.samples * trace.bytes_per_sample(sc.n_joints, sc.sensor.active)
               / 2**20)
    if need_mb > sc.run.max_trace_mb:
        raise ConfigError(f"run.duration_s = {sc.run.duration_s!r}: its trace of "
                          f"{sc.run.samples:,} samples would need {need_mb:,.0f} MB, more than "
                          f"run.max_trace_mb = {sc.run.max_trace_mb:g}")


# -- the network and the fleet ---------------------------------------------------------------


def arm_scenarios(sc: Scenario) -> list[Scenario]:
    """The scenario of each arm of the fleet (`arm_scenario`)."""
    return [arm_scenario(sc, a) for a in range(sc.n_arms)]


def arm_scenario(sc: Scenario, arm: int) -> Scenario:
    """The scenario of arm `arm` of the fleet: arm 0's is `sc`; with fleet.phases = "drawn",
    every other arm's trajectory and disturbance phases are uniform in [0, 2 pi), drawn from
    (fleet.seed, the arm's index) in a fixed order: trajectory phases joint by joint, then the
    disturbance's two. With fleet.stagger, its periodic trigger's first period is shifted by
    (arm N) // arms samples (N its period). With fleet.initial = "error" the arm starts with
    arm 0's initial tracking error: initial.q and initial.qd shifted by its x_d(0) - arm 0's,
    and x_d'(0)'s."""
    if not 0 <= arm < sc.n_arms:
        raise ConfigError(f"arm = {arm}: the fleet has arms 0..{sc.n_arms - 1} "
                          f"(fleet.arms = {sc.fleet.arms})")
    if arm == 0:
        return sc
    out = sc
    if sc.fleet.phases == "drawn":
        g = np.random.default_rng([sc.fleet.seed, arm])
        phase = tuple(tuple(float(g.uniform(0.0, 2 * math.pi)) for _ in row)
                      for row in sc.trajectory.phase)
        force_phase = tuple(float(g.uniform(0.0, 2 * math.pi)) for _ in range(2))
        out = replace(
            sc, trajectory=replace(sc.trajectory, phase=phase),
            disturbance=replace(sc.disturbance, force_phase=force_phase))
    periodic = sc.trigger.tables.get("periodic")
    if sc.fleet.stagger and periodic is not None:
        n = periodic.period_samples
        offset = (periodic.offset_samples + (arm * n) // sc.n_arms) % n
        tables = Tables({**sc.trigger.tables,
                         "periodic": replace(periodic, offset_samples=offset)})
        out = replace(out, trigger=replace(sc.trigger, tables=tables))
    if sc.fleet.initial == "error":
        (x0, v0, _), (x, v, _) = trajectory(sc).at(0.0), trajectory(out).at(0.0)
        init = sc.initial
        out = replace(out, initial=replace(
            init, q=tuple(q + a - b for q, a, b in zip(init.q, x, x0, strict=True)),
            qd=tuple(qd + a - b for qd, a, b in zip(init.qd, v, v0, strict=True))))
    return out


def network_links(sc: Scenario) -> tuple[str, ...]:
    """The links that cross a network component (none without one)."""
    return tuple(sc.network.links) if sc.networked else ()


def keys(sc: Scenario, arm: int = 0) -> Keys:
    """The keys of one arm: under etc/<run>/arm<i> in a fleet, etc/<run> otherwise."""
    return Keys(sc.run.run_id, sc.n_joints, arm if sc.fleet.arms >= 1 else None,
                network_links(sc))


def node_names(sc: Scenario, arm: int) -> dict[str, str]:
    """The network's node of each role of an arm (network.controllers: one host for all)."""
    ctl = "controller" if sc.network.controllers == "shared" else f"arm{arm}/controller"
    return {PLANT: f"arm{arm}/plant", CONTROLLER: ctl}


def flows(sc: Scenario) -> dict[tuple[int, str, int], net.Flow]:
    """Every flow of the network: per arm, link that crosses it and joint."""
    ends = {SAMPLE: (PLANT, CONTROLLER), COMMAND: (CONTROLLER, PLANT)}
    out = {}
    for a in range(sc.n_arms):
        names = node_names(sc, a)
        for link in sc.network.links:
            src, dst = ends[link]
            for j in range(sc.n_joints):
                out[(a, link, j)] = net.Flow(names[src], names[dst], link, arm=a, joint=j,
                                             period_s=sc.run.period_s)
    return out


def network_model(sc: Scenario, the_flows: dict | None = None) -> net.Network:
    """The scenario's network model for its flows; a setting the flows make impossible (a
    TDMA schedule without a slot for a node, identifiers beyond id_bits) names the field."""
    fl = the_flows if the_flows is not None else flows(sc)
    try:
        return net.build(sc.network.params, list(fl.values()))
    except net.ParamError as exc:
        raise ConfigError(f"network.{exc}") from None


def switch(sc: Scenario) -> Switch:
    """The network component of a networked run (one for the whole fleet)."""
    fl = flows(sc)
    return Switch(network_model(sc, fl), [keys(sc, a) for a in range(sc.n_arms)],
                  Codec(sc.run.run_id, sc.n_joints), fl, sc.run.period_s,
                  sc.network.payload_bytes, sc.network.measure_from_s)


def plant(sc: Scenario, lockstep: bool = True, truth: bool = False) -> PlantNode:
    check_trace_budget(sc)
    model = arm_model(sc)
    traj = trajectory(sc)
    dist = disturbance(sc)
    laws = joint_laws(sc)
    sensor = Sensor(traj, laws, sc.trigger.etc, triggers(sc, laws))
    n, c = sc.n_joints, sc.control
    actuator = Actuator(model, traj, sc.run.period_s, c.initial_jump,
                        per_joint(c.brake_kp, n), per_joint(c.brake_kd, n),
                        limits=torque_limits(sc, model),
                        resync_ramp_s=sc.actuator.resync_ramp_s)
    return PlantNode(TrueArm(model, dist), sensor, actuator, period_s=sc.run.period_s,
                     substeps=sc.run.substeps, samples=sc.run.samples, q0=sc.initial.q,
                     qd0=sc.initial.qd, lockstep=lockstep, truth=truth,
                     resend_after=sc.trigger.resend_after,
                     on_controller_loss=sc.control.on_controller_loss,
                     command_delay=command_delay(sc), limits=limits(sc, model),
                     outage=outage(sc), readout=readout(sc),
                     network=network_links(sc))


def readout(sc: Scenario) -> Readout | None:
    """The sensors' quantisation and noise, or None when they read exactly (the default)."""
    s, n = sc.sensor, sc.n_joints
    if not s.active:
        return None
    return Readout(s.seed, per_joint(s.q_resolution, n), per_joint(s.q_noise, n),
                   per_joint(s.qd_noise, n), per_joint(s.qdd_noise, n))


def joint_limits(sc: Scenario, model: ArmModel) -> JointLimits | None:
    """The URDF's own limits of the controlled joints, with `arm.urdf_limits`."""
    if not sc.arm.urdf_limits:
        return None
    return model.joint_limits()   # type: ignore[attr-defined]   # urdf arms only (config)


def _limit(value: float | None) -> float:
    return math.inf if value is None or value <= 0 else value


def torque_limits(sc: Scenario, model: ArmModel) -> TorqueLimits | None:
    """Per joint |tau| and |tau'| bounds: actuator.tau_max (or, where it is 0, the URDF's effort
    limit with arm.urdf_limits) and actuator.tau_rate_max; None when nothing is limited."""
    a, n = sc.actuator, sc.n_joints
    tau = [_limit(v) for v in per_joint(a.tau_max, n)]
    urdf = joint_limits(sc, model)
    if urdf is not None:
        tau = [t if t < math.inf else _limit(e) for t, e in zip(tau, urdf.effort, strict=True)]
    lim = TorqueLimits(tuple(tau), tuple(_limit(v) for v in per_joint(a.tau_rate_max, n)))
    return lim if lim.active else None


def limits_report(sc: Scenario, model: ArmModel) -> dict[str, Any]:
    """What the report says of the actuators' and joints' limits (empty: none)."""
    out: dict[str, Any] = {}
    lim = torque_limits(sc, model)
    if lim is not None:
        out["tau_max"] = [None if v == math.inf else v for v in lim.tau_max]
        out["tau_rate_max"] = [None if v == math.inf else v for v in lim.rate_max]
    if sc.actuator.resync_ramp_s:
        out["resync_ramp_s"] = sc.actuator.resync_ramp_s
    urdf = joint_limits(sc, model)
    if urdf is not None:
        out.update(source="urdf", q_min=list(urdf.lower), q_max=list(urdf.upper),
                   qd_max=list(urdf.velocity))
    return out


def outage(sc: Scenario) -> tuple[int, int] | None:
    """The scripted controller outage in samples: (first sample without it, sample it is back)."""
    away = sc.faults.controller_away_s
    return (round(away[0] / sc.run.period_s), round(away[1] / sc.run.period_s)) if away else None


def limits(sc: Scenario, model: ArmModel | None = None) -> Limits:
    """The plant's bounds: [safety], and with arm.urdf_limits each joint's range and top speed
    from the URDF (where it gives them)."""
    s = sc.safety
    base = Limits(q=s.max_abs_q, qd=s.max_abs_qd, tau=s.max_abs_tau, wire=MAX_ABS)
    urdf = joint_limits(sc, model) if model is not None else None
    if urdf is None:
        return base

    def bound(v: float | None, default: float) -> float:
        return default if v is None else v

    return replace(base, q_min=tuple(bound(v, -math.inf) for v in urdf.lower),
                   q_max=tuple(bound(v, math.inf) for v in urdf.upper),
                   qd_max=tuple(_limit(v) for v in urdf.velocity), source="the URDF's limit")


def disturbance(sc: Scenario) -> Disturbance | None:
    d = sc.disturbance
    if not d.enabled:
        return None
    return Disturbance(d.c_ratio, d.g_ratio, d.force, d.force_omega, d.force_gain,
                       d.force_axes, d.torque_axes, local=d.axes == "local", phase=d.force_phase)


def observer(sc: Scenario) -> ObserverNode:
    o = sc.observer
    ctx = ObserverContext(arm_model(sc), sc.run.period_s, sc.n_joints)
    return ObserverNode(_built(OBSERVERS.load(o.kind).build, o.params, ctx,
                               f"observer {o.kind!r}"))


def controller(sc: Scenario, lockstep: bool = True) -> ControllerNode:
    # behind a network, a dropped sample leaves a gap in its joint's sequence
    return ControllerNode(trajectory(sc), joint_laws(sc), lockstep=lockstep and not sc.networked)


def responder(sc: Scenario, role: str, lockstep: bool = True) -> Node:
    """The observer or the controller node of a scenario."""
    return observer(sc) if role == OBSERVER else controller(sc, lockstep)

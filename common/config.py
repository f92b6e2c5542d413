"""Scenario configuration: frozen dataclasses loaded in layers.

defaults (this file: the paper's Section 4) <- scenario TOML file <- `--set section.key=value`.
Unknown sections or keys, wrong types and out-of-range values raise ConfigError naming the
field and the value. Every assumption the paper leaves open is a named setting here.
"""

from __future__ import annotations

import json
import keyword
import math
import re
import tomllib
import typing
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any, ClassVar

from etc_cosim import network as net
from etc_cosim.core.params import Gain, per_joint
from etc_cosim.registry import REGISTRIES, PluginError


class ConfigError(ValueError):
    """A scenario setting is unknown, of the wrong type or out of range."""


def _check(ok: bool, name: str, value: Any, why: str) -> None:
    if not ok:
        raise ConfigError(f"{name} = {value!r}: {why}")


def _per_joint(name: str, value: tuple, n: int) -> None:
    _check(len(value) == n, name, value, f"needs one entry per joint ({n})")


@dataclass(frozen=True)
class RunConfig:
    duration_s: float = 40.0
    period_s: float = 0.001        # h: sampling period of both triggers and the servo
    substeps: int = 1              # RK4 steps of the plant per sample period
    run_id: str = "default"
    max_trace_mb: float = 2048.0   # a run whose trace would need more memory is refused

    def __post_init__(self) -> None:
        _check(0 < self.period_s <= 0.1, "run.period_s", self.period_s, "must be in (0, 0.1]")
        _check(self.duration_s >= self.period_s, "run.duration_s", self.duration_s,
               f"must be at least one period ({self.period_s:g} s)")
        _check(self.substeps >= 1, "run.substeps", self.substeps, "must be >= 1")
        _check(self.max_trace_mb > 0, "run.max_trace_mb", self.max_trace_mb, "must be > 0")
        ok = bool(self.run_id) and all(c.isalnum() or c in "-_" for c in self.run_id)
        _check(ok, "run.run_id", self.run_id, "must be non-empty letters, digits, '-' or '_'")

    @property
    def samples(self) -> int:
        return round(self.duration_s / self.period_s)


ARM_MODELS = ("two_link", "chain", "urdf")


@dataclass(frozen=True)
class ArmConfig:
    """The arm: the paper's closed form, a planar chain, or a URDF (the last two need Pinocchio).

    two_link and chain use the link parameters m, l, r, I and g (a planar arm in the x-y plane,
    gravity along -y). urdf reads `urdf` (a file) or `robot` (a name from example-robot-data);
    `joints` names the controlled joints (empty: every movable joint but the robot's gripper),
    every other joint is locked at 0. `tool_frame` is where the disturbance force acts (empty:
    the tip of a planar arm, the robot's tool frame, or a URDF's last frame). `urdf_limits`
    takes the URDF's own limits: its effort limits at the servo (`actuator.tau_max`), its joint
    position and velocity limits as safety bounds.
    """

    model: str = "two_link"
    m: tuple[float, ...] = (2.00, 0.85)
    l: tuple[float, ...] = (0.35, 0.31)
    r: tuple[float, ...] = (0.175, 0.155)   # ASSUMPTION r_i = l_i / 2 (not printed)
    I: tuple[float, ...] = (0.06125, 0.02042125)
    g: float = 9.81                          # ASSUMPTION
    urdf: str = ""
    robot: str = ""
    package_dirs: tuple[str, ...] = ()       # where package:// meshes resolve (urdf only)
    joints: tuple[str, ...] = ()
    tool_frame: str = ""
    urdf_limits: bool = False                # the URDF's effort, position, velocity limits

    def __post_init__(self) -> None:
        _check(self.model in ARM_MODELS, "arm.model", self.model,
               "expected 'two_link', 'chain' or 'urdf'")
        if self.model == "urdf":
            _check(bool(self.urdf) != bool(self.robot), "arm.urdf", self.urdf or self.robot,
                   "a urdf model needs exactly one of arm.urdf (a file) and arm.robot (a name)")
            _check(len(set(self.joints)) == len(self.joints), "arm.joints", self.joints,
                   "names a joint twice")
            return
        for name in ("urdf", "robot", "joints", "package_dirs", "urdf_limits"):
            _check(not getattr(self, name), f"arm.{name}", getattr(self, name),
                   "only for arm.model = 'urdf'")
        n = len(self.m)
        _check(n >= 1, "arm.m", self.m, "needs at least one link")
        _check(self.model != "two_link" or n == 2, "arm.m", self.m, "two_link needs 2 links")
        for name in ("m", "l", "r", "I"):
            value = getattr(self, name)
            _per_joint(f"arm.{name}", value, n)
            _check(all(v > 0 for v in value), f"arm.{name}", value, "entries must be > 0")
        _check(self.g >= 0, "arm.g", self.g, "must be >= 0")
        _check(self.tool_frame in ("", "tip"), "arm.tool_frame", self.tool_frame,
               "a planar arm has one tool frame: 'tip'")

    @property
    def planar(self) -> bool:
        return self.model != "urdf"


@dataclass(frozen=True)
class InitialConfig:
    q: tuple[float, ...] = (0.1, 0.1)
    qd: tuple[float, ...] = (0.0, 0.0)


@dataclass(frozen=True)
class TrajectoryConfig:
    """x_d,i(t) = offset_i + sum_j amplitude_ij sin(omega_ij t + phase_ij)."""

    offset: tuple[float, ...] = (0.0, 0.0)
    amplitude: tuple[tuple[float, ...], ...] = ((0.5,), (0.5,))   # ASSUMPTION x_d = 0.5 sin t
    omega: tuple[tuple[float, ...], ...] = ((1.0,), (1.0,))
    phase: tuple[tuple[float, ...], ...] = ((0.0,), (0.0,))

    def __post_init__(self) -> None:
        shape = [len(a) for a in self.amplitude]
        for name in ("omega", "phase"):
            value = getattr(self, name)
            _check([len(a) for a in value] == shape, f"trajectory.{name}", value,
                   f"must have the shape of trajectory.amplitude {shape}")


@dataclass(frozen=True)
class DisturbanceConfig:
    enabled: bool = True
    c_ratio: float = 0.2               # dC = c_ratio C
    g_ratio: float = 0.2               # dG = g_ratio G
    force: str = "products"            # ASSUMPTION: f read as products; or "differences", "none"
    force_omega: tuple[float, ...] = (0.5, 0.8)
    force_phase: tuple[float, ...] = (0.0, 0.0)   # phases of the 0.5 and 0.8 rad/s waves [rad]
    force_gain: float = 1.0
    # The paper's f(t) has two components f1, f2 (in the plane of its arm). In 3-D they act at
    # arm.tool_frame along these directions (N per unit of f_i), and optionally as torques
    # (N m per unit); axes "world" (world-aligned, the paper's) or "local" (the tool frame's).
    force_axes: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    torque_axes: tuple[tuple[float, ...], ...] = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    axes: str = "world"

    def __post_init__(self) -> None:
        _check(self.force in ("products", "differences", "none"), "disturbance.force",
               self.force, "expected 'products', 'differences' or 'none'")
        for name in ("force_omega", "force_phase"):
            _check(len(getattr(self, name)) == 2, f"disturbance.{name}", getattr(self, name),
                   "needs 2 entries")
        for name in ("force_axes", "torque_axes"):
            value = getattr(self, name)
            _check(len(value) == 2 and all(len(a) == 3 for a in value), f"disturbance.{name}",
                   value, "needs two 3-vectors, one per component of f(t)")
        _check(self.axes in ("world", "local"), "disturbance.axes", self.axes,
               "expected 'world' or 'local'")


class Tables(Mapping[str, Any]):
    """Plugin name -> its parameter record: read-only and hashable, as a frozen scenario is."""

    def __init__(self, items: Mapping[str, Any] | None = None):
        self._d = dict(items or {})

    def __getitem__(self, key: str) -> Any:
        return self._d[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._d)

    def __len__(self) -> int:
        return len(self._d)

    def __hash__(self) -> int:
        return hash(frozenset(self._d.items()))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Mapping) and self._d == dict(other)

    def __repr__(self) -> str:
        return repr(self._d)


def _with_tables(section: Any, name: str, used: dict[str, str]) -> None:
    """Check the plugins `used` (setting -> plugin name) and the tables given; give every plugin
    in use its table, from its parameter record's defaults when none was given."""
    registry = REGISTRIES[section._registry]
    tables = dict(section.tables)
    for setting, kind in used.items():
        try:
            cls = registry.load(kind)
        except PluginError as exc:
            raise ConfigError(f"{name}.{setting} = {kind!r}: {exc}") from None
        if kind not in tables:
            tables[kind] = cls.Params()
    for kind, params in tables.items():
        try:
            cls = registry.load(kind)
        except PluginError as exc:
            raise ConfigError(f"{name}.{kind}: {exc}") from None
        _check(type(params) is cls.Params, f"{name}.{kind}", params,
               f"expected the parameters of {kind!r}, {cls.Params.__qualname__}")
    object.__setattr__(section, "tables", Tables(tables))


@dataclass(frozen=True)
class ObserverConfig:
    """The disturbance observer: a plugin (`fixed_time`, the paper's (13)-(19), or `none`, the
    ablation w_hat = 0), its parameters in its own table, [observer.<kind>]."""

    kind: str = "fixed_time"
    tables: Tables = field(default_factory=Tables)

    _registry: ClassVar[str] = "observer"

    def __post_init__(self) -> None:
        _with_tables(self, "observer", {"kind": self.kind})

    @property
    def params(self) -> Any:
        return self.tables[self.kind]


LOSS_POLICIES = ("brake", "hold", "gravity")


@dataclass(frozen=True)
class ControlConfig:
    """The feedback laws: a plugin (`fixed_time`, the paper's (26) and (36), or `linear`, the
    ablation), its gains in its own table, [control.<law>]; and the servo's own settings."""

    law: str = "fixed_time"
    initial_jump: str = "none"         # ASSUMPTION: no phi_p jump fed forward at t = 0
    on_controller_loss: str = "brake"  # the servo's policy while the controller is away:
                                       # "brake" (hold q where the fault was detected),
                                       # "hold" the last commands, or "gravity" (G - w_hat only)
    brake_kp: Gain = 100.0             # the brake's PD gains [1/s^2], [1/s]: critically damped
    brake_kd: Gain = 20.0              # at 10 rad/s
    tables: Tables = field(default_factory=Tables)

    _registry: ClassVar[str] = "law"

    def __post_init__(self) -> None:
        _check(self.initial_jump in ("none", "from_zero"), "control.initial_jump",
               self.initial_jump, "expected 'none' or 'from_zero'")
        _check(self.on_controller_loss in LOSS_POLICIES, "control.on_controller_loss",
               self.on_controller_loss, "expected 'brake', 'hold' or 'gravity'")
        for name in ("brake_kp", "brake_kd"):
            value = getattr(self, name)
            _check(all(v > 0 for v in per_joint(value, 1)), f"control.{name}", value,
                   "must be > 0")
        _with_tables(self, "control", {"law": self.law})

    @property
    def params(self) -> Any:
        return self.tables[self.law]


@dataclass(frozen=True)
class TriggerConfig:
    """ETM-p and ETM-nu: which policy decides an event (a plugin), with its parameters in its own
    table, [trigger.<kind>]. `kind` sets both triggers; `kind_p` or `kind_nu`, when given,
    overrides it for one.
    """

    etc: bool = True                   # false: every sample updates both loops (no-ETC)
    kind: str = "paper"                # paper (28)/(38), periodic, relative, dynamic, deadband
    kind_p: str = ""                   # ETM-p's own kind ("": trigger.kind)
    kind_nu: str = ""                  # ETM-nu's own kind ("": trigger.kind)
    resend_after: int = 0              # beyond the paper: re-sample a joint whose command has
                                       # not arrived within this many samples (0: off)
    tables: Tables = field(default_factory=Tables)

    _registry: ClassVar[str] = "trigger"

    def __post_init__(self) -> None:
        _check(self.resend_after >= 0, "trigger.resend_after", self.resend_after, "must be >= 0")
        used = {"kind": self.kind}
        used.update({name: getattr(self, name) for name in ("kind_p", "kind_nu")
                     if getattr(self, name)})
        _with_tables(self, "trigger", used)

    def kind_of(self, loop: str) -> str:
        """The kind of ETM-p (loop "p") or ETM-nu ("nu")."""
        return getattr(self, f"kind_{loop}") or self.kind

    def params_of(self, loop: str) -> Any:
        return self.tables[self.kind_of(loop)]


# Settings that moved into a plugin's own table: (section, old key) -> the new key.
MOVED = {
    **{("trigger", k): f"trigger.paper.{k} (or trigger.dynamic.{k})" for k in ("rho_p", "rho_nu")},
    ("trigger", "period_samples"): "trigger.periodic.period_samples",
    ("trigger", "sigma"): "trigger.relative.sigma",
    ("trigger", "dynamic_lambda"): "trigger.dynamic.lambda",
    ("trigger", "dynamic_theta"): "trigger.dynamic.theta",
    **{("trigger", k): f"trigger.deadband.{k}" for k in ("delta_p", "delta_nu")},
    **{("control", k): f"control.fixed_time.{k}" for k in (*(f"k{i}" for i in range(1, 9)),
                                                           "m", "n")},
    **{("control", k): f"control.linear.{k}" for k in ("k_p", "k_nu")},
    **{("observer", k): f"observer.fixed_time.{k}"
       for k in ("lambda1", "lambda2", "eps1", "eps1p", "eps1pp", "eps2", "eps2p", "eps2pp",
                 "gamma", "chi1_update")},
    ("observer", "enabled"): 'observer.kind = "none" (false) or "fixed_time" (true)',
}


@dataclass(frozen=True)
class LinkImpairment:
    """What the network does to one link, decided per message from (seed, link, joint, seq)."""

    delay_ms: float = 0.0          # fixed latency
    jitter_ms: float = 0.0         # plus a uniform draw in [0, jitter_ms]
    loss: float = 0.0              # Bernoulli loss in the good state
    burst_p: float = 0.0           # Gilbert-Elliott: P(good -> bad) per message
    burst_r: float = 1.0           # Gilbert-Elliott: P(bad -> good) per message; bad loses all
    duplicate: float = 0.0         # probability that a delivered message arrives twice

    _relative_names: ClassVar[bool] = True    # its errors name fields without the link

    def __post_init__(self) -> None:
        for name in ("delay_ms", "jitter_ms"):
            _check(getattr(self, name) >= 0, name, getattr(self, name), "must be >= 0")
        for name in ("loss", "burst_p", "burst_r", "duplicate"):
            v = getattr(self, name)
            _check(0 <= v <= 1, name, v, "must be in [0, 1]")
        _check(self.burst_p == 0 or self.burst_r > 0, "burst_r", self.burst_r,
               "must be > 0 when burst_p > 0 (or the link never recovers)")

    @property
    def active(self) -> bool:
        return self != LinkImpairment()


@dataclass(frozen=True)
class ImpairConfig:
    seed: int = 0
    sample: LinkImpairment = field(default_factory=LinkImpairment)
    command: LinkImpairment = field(default_factory=LinkImpairment)

    @property
    def active(self) -> bool:
        return self.sample.active or self.command.active


WIRE_MAX = 1e9   # the largest magnitude a message carries (etc_cosim.wire.schema.MAX_ABS)


@dataclass(frozen=True)
class SafetyConfig:
    """The plant's own bounds: beyond one, the arm has diverged and the run ends (exit code 5)."""

    max_abs_q: float = 100.0       # rad (continuous joints may turn; 16 turns is not tracking)
    max_abs_qd: float = 1000.0     # rad/s
    max_abs_tau: float = 1e5       # N m (the from_zero first torque of the paper's arm: 385)

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            _check(0 < v <= WIRE_MAX, f"safety.{f.name}", v,
                   f"must be in (0, {WIRE_MAX:g}]: the wire carries nothing larger")


def _gain_in(name: str, value: Gain, low: float, high: float, why: str) -> None:
    """Every entry of a number-or-list setting within [low, high] (NaN never is)."""
    _check(all(low <= v <= high for v in per_joint(value, 1)), name, value, why)


@dataclass(frozen=True)
class ActuatorConfig:
    """The servo's actuators: per-joint torque and torque-rate limits, and how the velocity loop
    is brought back on track when the controller returns. Every limit is off by default.

    A limit is a number for every joint or one per joint; 0 is no limit (for that joint).
    With `arm.urdf_limits` a URDF's effort limit applies where `tau_max` is 0.
    """

    tau_max: Gain = 0.0                # |tau| [N m] the actuator can apply
    tau_rate_max: Gain = 0.0           # |tau'| [N m/s]: its change from one sample to the next
    resync_ramp_s: float = 0.0         # the returning controller's velocity jump spread over
                                       # this time (0: fed forward in one sample)

    def __post_init__(self) -> None:
        for name in ("tau_max", "tau_rate_max"):
            _gain_in(f"actuator.{name}", getattr(self, name), 0.0, WIRE_MAX,
                     f"entries must be in [0, {WIRE_MAX:g}] (0: no limit)")
        _check(0 <= self.resync_ramp_s <= 60, "actuator.resync_ramp_s", self.resync_ramp_s,
               "must be in [0, 60] s")

    @property
    def limited(self) -> bool:
        return any(v > 0 for name in ("tau_max", "tau_rate_max")
                   for v in per_joint(getattr(self, name), 1))


# The largest noise and encoder step a sensor setting takes: beyond them the reading says
# nothing of the arm's state.
SENSOR_RANGES = {"q_resolution": (1.0, "rad"), "q_noise": (1.0, "rad"),
                 "qd_noise": (10.0, "rad/s"), "qdd_noise": (1000.0, "rad/s^2")}


@dataclass(frozen=True)
class SensorConfig:
    """What the robot's sensors read: the encoder's quantisation step and Gaussian noise (a
    standard deviation) on q, q' and q'', per joint, drawn from (seed, sample, joint). Every
    reading at the robot (the triggers, the samples sent, the servo, the observer) is the
    measured one. Off by default: exact readings."""

    seed: int = 0
    q_resolution: Gain = 0.0           # rad per encoder count (0: not quantised)
    q_noise: Gain = 0.0                # rad, on q before the encoder counts it
    qd_noise: Gain = 0.0               # rad/s
    qdd_noise: Gain = 0.0              # rad/s^2, the accelerometer the observer reads

    def __post_init__(self) -> None:
        _check(self.seed >= 0, "sensor.seed", self.seed, "must be >= 0")
        for name, (high, unit) in SENSOR_RANGES.items():
            _gain_in(f"sensor.{name}", getattr(self, name), 0.0, high,
                     f"entries must be in [0, {high:g}] {unit}")

    @property
    def active(self) -> bool:
        return any(v > 0 for name in SENSOR_RANGES for v in per_joint(getattr(self, name), 1))


@dataclass(frozen=True)
class FaultsConfig:
    """Faults the scenario plays itself, the same on every transport (real ones: kill a role)."""

    controller_away_s: tuple[float, ...] = ()   # [from, to]: the plant runs without its
                                                # controller from t = from until t = to

    def __post_init__(self) -> None:
        c = self.controller_away_s
        _check(not c or (len(c) == 2 and 0 <= c[0] < c[1]), "faults.controller_away_s", c,
               "expected [] or [from, to] with 0 <= from < to")


@dataclass(frozen=True)
class SweepConfig:
    """`etc-cosim sweep`: the axes of the grid, each "KEY=V1,V2,..." or "KEY=START:STOP:COUNT"."""

    vary: tuple[str, ...] = ()


@dataclass(frozen=True)
class CompareConfig:
    """`etc-cosim compare`: the variants (axes as for sweep) and when the settling is over."""

    vary: tuple[str, ...] = ()
    settle_s: float = 10.0             # worst |e_p| is taken from this time on

    def __post_init__(self) -> None:
        _check(self.settle_s >= 0, "compare.settle_s", self.settle_s, "must be >= 0")


@dataclass(frozen=True)
class MonteCarloConfig:
    """`etc-cosim montecarlo`: how many runs, the master seed, and what each run draws."""

    runs: int = 100
    seed: int = 0
    draw: tuple[str, ...] = ()         # "KEY=DIST(ARGS)", e.g. "initial.q[0]=uniform(-0.5, 0.5)"

    def __post_init__(self) -> None:
        _check(self.runs >= 1, "montecarlo.runs", self.runs, "must be >= 1")


NETWORK_LINKS = ("sample", "command")   # the links that may cross the network model
CONTROLLER_HOSTS = ("per_arm", "shared")
FLEET_PHASES = ("drawn", "same")
FLEET_INITIAL = ("error", "given")


@dataclass(frozen=True)
class NetworkConfig:
    """The network the gated links of every arm share (docs/network.md).

    `model` is one of etc_cosim.network's models (ideal, can, ethernet, tdma); every other key
    of [network] is a setting of that model, checked by its parameter record (`params`).
    `links` cross the network (the plant and the observer share the robot); `controllers`:
    each arm's controller on a node of its own ("per_arm") or every arm's on one host
    ("shared"); `payload_bytes`: the size the model sees of every message (0: its encoded
    length on the wire); `measure_from_s`: the report's latency percentiles count the messages
    sent from this time on (0: all; a capacity study leaves out the start, where every arm
    samples at once).
    """

    model: str = "ideal"
    links: tuple[str, ...] = NETWORK_LINKS
    controllers: str = "per_arm"
    payload_bytes: int = 0
    measure_from_s: float = 0.0
    params: net.Common = field(default_factory=net.IdealParams)

    OWN: ClassVar[tuple[str, ...]] = ("model", "links", "controllers", "payload_bytes",
                                      "measure_from_s")

    def __post_init__(self) -> None:
        _check(self.model in net.MODELS, "network.model", self.model,
               f"unknown network model, expected one of {', '.join(map(repr, net.MODELS))}")
        _check(type(self.params) is net.MODELS[self.model][0], "network", self.params,
               f"expected the settings of the {self.model!r} model")
        _check(bool(self.links) and len(set(self.links)) == len(self.links)
               and all(x in NETWORK_LINKS for x in self.links), "network.links", self.links,
               f"expected some of {', '.join(map(repr, NETWORK_LINKS))}, each once (the "
               "plant-side bus, measurement and estimate, stays inside the robot)")
        _check(self.controllers in CONTROLLER_HOSTS, "network.controllers", self.controllers,
               f"expected one of {', '.join(map(repr, CONTROLLER_HOSTS))}")
        _check(self.payload_bytes >= 0, "network.payload_bytes", self.payload_bytes,
               "must be >= 0 (0: the encoded message's length)")
        _check(math.isfinite(self.measure_from_s) and self.measure_from_s >= 0,
               "network.measure_from_s", self.measure_from_s, "must be >= 0")
        _check(not (self.payload_bytes and getattr(self.params, "stuffing", "") == "exact"),
               "network.stuffing", "exact", "needs the messages' own bytes: "
               "network.payload_bytes must be 0")


@dataclass(frozen=True)
class FleetConfig:
    """Many arms on one network, one virtual clock: `arms` copies of the scenario's arm, each
    with its own plant, observer and controller. Arm 0 runs the scenario as it is; with
    `phases = "drawn"` every other arm's trajectory and disturbance phases are drawn uniformly
    in [0, 2 pi) from (`seed`, its index), so that the arms are not synchronised. `initial =
    "error"`: each arm starts as far from its own trajectory as arm 0 from its (initial.q and
    initial.qd shifted by the difference of x_d(0) and x_d'(0)); "given": at initial.q, qd.
    `stagger`: arm i's periodic triggers (trigger kind "periodic", period N) fire first at
    sample (i N) // arms after sample 0, so that periodic arms spread their traffic over the
    period instead of all sending at once (arm 0 keeps the scenario's offset).
    arms = 0: one arm and, on an ideal network, no network component at all (a plain run)."""

    arms: int = 0
    phases: str = "drawn"
    seed: int = 0
    initial: str = "error"
    stagger: bool = True

    def __post_init__(self) -> None:
        _check(0 <= self.arms <= 4096, "fleet.arms", self.arms, "must be in 0..4096")
        _check(self.phases in FLEET_PHASES, "fleet.phases", self.phases,
               f"expected one of {', '.join(map(repr, FLEET_PHASES))}")
        _check(self.initial in FLEET_INITIAL, "fleet.initial", self.initial,
               f"expected one of {', '.join(map(repr, FLEET_INITIAL))}")


@dataclass(frozen=True)
class Scenario:
    run: RunConfig = field(default_factory=RunConfig)
    arm: ArmConfig = field(default_factory=ArmConfig)
    initial: InitialConfig = field(default_factory=InitialConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    observer: ObserverConfig = field(default_factory=ObserverConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    trigger: TriggerConfig = field(default_factory=TriggerConfig)
    impair: ImpairConfig = field(default_factory=ImpairConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    actuator: ActuatorConfig = field(default_factory=ActuatorConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    faults: FaultsConfig = field(default_factory=FaultsConfig)
    sweep: SweepConfig = field(default_factory=SweepConfig)
    compare: CompareConfig = field(default_factory=CompareConfig)
    montecarlo: MonteCarloConfig = field(default_factory=MonteCarloConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    fleet: FleetConfig = field(default_factory=FleetConfig)

    def __post_init__(self) -> None:
        n = self.n_joints
        if self.networked and self.impair.active:
            link, cfg = next((lk, c) for lk, c in (("sample", self.impair.sample),
                                                   ("command", self.impair.command)) if c.active)
            name = next(f.name for f in fields(cfg) if getattr(cfg, f.name) != f.default)
            raise ConfigError(f"impair.{link}.{name} = {getattr(cfg, name)!r}: seeded "
                              "impairments act at the receiving end, outside any network "
                              "model; with network.model or fleet.arms set, use the model's "
                              "own bit errors (network.loss)")
        _check(n >= 1, "initial.q", self.initial.q, "needs one entry per controlled joint")
        if self.arm.planar or self.arm.joints:   # else initial.q defines n
            _per_joint("initial.q", self.initial.q, n)
        _per_joint("initial.qd", self.initial.qd, n)
        _per_joint("trajectory.offset", self.trajectory.offset, n)
        _per_joint("trajectory.amplitude", self.trajectory.amplitude, n)
        for section, name in (("control", "brake_kp"), ("control", "brake_kd"),
                              ("actuator", "tau_max"), ("actuator", "tau_rate_max"),
                              *(("sensor", k) for k in SENSOR_RANGES)):
            value = getattr(getattr(self, section), name)
            if not isinstance(value, float):
                _per_joint(f"{section}.{name}", value, n)
        for section in PLUGIN_SECTIONS:
            for kind, params in getattr(self, section).tables.items():
                hints = typing.get_type_hints(type(params))
                for f in fields(params):
                    value = getattr(params, f.name)
                    if hints.get(f.name) == Gain and not isinstance(value, float):
                        _per_joint(f"{section}.{kind}.{toml_key(f.name)}", value, n)

    @property
    def networked(self) -> bool:
        """Whether the run has a network component: a model other than ideal, or a fleet."""
        return self.network.model != "ideal" or self.fleet.arms >= 1

    @property
    def n_arms(self) -> int:
        return max(1, self.fleet.arms)

    @property
    def n_joints(self) -> int:
        """Joints of the planar arms' links; of a URDF, of arm.joints or else of initial.q.

        A URDF's own count is checked against this when the model is built (shell.wiring)."""
        if self.arm.planar:
            return len(self.arm.m)
        return len(self.arm.joints) if self.arm.joints else len(self.initial.q)

    def to_dict(self) -> dict[str, Any]:
        """The nested form that `from_dict` reads back and a scenario file holds: each plugin's
        table beside its section's own settings."""
        return _as_dict(self)

    def run_settings(self) -> dict[str, Any]:
        """What determines a run's result: every section but the study commands' own."""
        return {k: v for k, v in self.to_dict().items() if k not in STUDY_SECTIONS}


PLUGIN_SECTIONS = ("trigger", "control", "observer")
STUDY_SECTIONS = ("sweep", "compare", "montecarlo")


def toml_key(name: str) -> str:
    """A field's key in a scenario file: `lambda_` is `lambda`."""
    return name[:-1] if name.endswith("_") and keyword.iskeyword(name[:-1]) else name


def _as_dict(obj: Any) -> Any:
    if not is_dataclass(obj):
        return obj
    if isinstance(obj, NetworkConfig):   # the model's settings beside the section's own
        own = {k: _as_dict(getattr(obj, k)) for k in NetworkConfig.OWN}
        return {**own, **{toml_key(f.name): getattr(obj.params, f.name)
                          for f in fields(obj.params)}}
    out: dict[str, Any] = {}
    for f in fields(obj):
        value = getattr(obj, f.name)
        if f.name == "tables" and hasattr(obj, "_registry"):
            out.update({kind: _as_dict(params) for kind, params in value.items()})
        else:
            out[toml_key(f.name)] = _as_dict(value)
    return out


def load(path: str | Path | None = None, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Defaults <- TOML file <- `section.key=value` overrides.

    An override may name one entry of a list setting: `initial.q[1]=0.2`,
    `trajectory.amplitude[0][0]=0.3`; the other entries keep their value.
    """
    data: dict[str, Any] = {}
    if path is not None:
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(f"scenario file {str(path)!r}: {exc}") from exc
    for item in overrides:
        names, index, value = _parse_override(item)
        table = data
        for i, part in enumerate(names[:-1]):
            table = table.setdefault(part, {})
            if not isinstance(table, dict):
                raise ConfigError(f"{'.'.join(names[:i + 1])} = {table!r}: expected a table")
        if index:
            current = table[names[-1]] if names[-1] in table else _default(names)
            value = _with_entry(current, index, value, item.partition("=")[0].strip())
        table[names[-1]] = value
    return _build(Scenario, data, "")


def from_dict(data: dict[str, Any]) -> Scenario:
    """A scenario from the nested form of `Scenario.to_dict()` (or any part of it)."""
    return _build(Scenario, data, "")


def dumps(sc: Scenario) -> str:
    """The scenario as a TOML document that `load` reads back to an equal scenario."""
    lines: list[str] = []

    def table(name: str, d: dict[str, Any]) -> None:
        lines.append(f"[{name}]")
        subs = {k: v for k, v in d.items() if isinstance(v, dict)}
        lines.extend(f"{k} = {toml_value(v)}" for k, v in d.items() if k not in subs)
        lines.append("")
        for k, v in subs.items():
            table(f"{name}.{k if re.fullmatch(r'[A-Za-z0-9_-]+', k) else json.dumps(k)}", v)

    for name, d in sc.to_dict().items():
        table(name, d)
    return "\n".join(lines)


def toml_value(v: Any) -> str:
    """A value as TOML writes it (what `--set` and scenario files read)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    return "[" + ", ".join(toml_value(x) for x in v) + "]"


_INDEX = re.compile(r"^(\w+)((?:\[\d+\])+)$")


def _key_path(name: str) -> list[str]:
    """`a.b."c.d:E".f` -> [a, b, c.d:E, f]: a quoted part may hold dots (a plugin's module)."""
    parts, cur, quoted = [], "", False
    for ch in name:
        if ch == '"':
            quoted = not quoted
        elif ch == "." and not quoted:
            parts.append(cur.strip())
            cur = ""
        else:
            cur += ch
    return [*parts, cur.strip()]


def _parse_override(item: str) -> tuple[list[str], tuple[int, ...], Any]:
    name, sep, text = item.partition("=")
    path = _key_path(name)
    if not sep or len(path) < 2 or not all(path):
        raise ConfigError(f"--set {item!r}: expected section.key=value")
    index: tuple[int, ...] = ()
    m = _INDEX.match(path[-1])
    if m:
        path[-1] = m.group(1)
        index = tuple(int(i) for i in re.findall(r"\d+", m.group(2)))
    elif "[" in path[-1]:
        raise ConfigError(f"--set {item!r}: expected section.key[index]=value")
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = text.strip()  # a bare word is a string: --set arm.model=chain
    return path, index, value


def _default(names: list[str]) -> Any:
    """The built-in value of the setting at `names` (a plugin's from its record's defaults)."""
    node: Any = Scenario()
    for i, part in enumerate(names):
        by_key = {toml_key(f.name): f.name for f in fields(node)} if is_dataclass(node) else {}
        if isinstance(node, NetworkConfig) and part not in NetworkConfig.OWN:
            node = _as_dict(node).get(part)
            if node is None:
                raise ConfigError(f"{'.'.join(names[:i + 1])}: unknown setting")
        elif part in by_key and part != "tables":
            node = getattr(node, by_key[part])
        elif hasattr(node, "_registry") and part in REGISTRIES[node._registry].names():
            node = node.tables.get(part) or REGISTRIES[node._registry].load(part).Params()
        else:
            raise ConfigError(f"{'.'.join(names[:i + 1])}: unknown setting")
    return node


def _with_entry(current: Any, index: tuple[int, ...], value: Any, name: str) -> list:
    """A copy of the list `current` with the entry at `index` replaced by `value`."""
    def as_list(v: Any) -> Any:
        return [as_list(x) for x in v] if isinstance(v, list | tuple) else v

    out = as_list(current)
    node = out
    for depth, i in enumerate(index):
        if not isinstance(node, list):
            entry = name.split("[")[0] + "".join(f"[{j}]" for j in index[:depth])
            raise ConfigError(f"{name} = {value!r}: {entry} is not a list")
        if i >= len(node):
            raise ConfigError(f"{name} = {value!r}: index {i} out of range "
                              f"({len(node)} entries)")
        if depth == len(index) - 1:
            node[i] = value
        else:
            node = node[i]
    return out


def _build(cls: Any, data: Any, prefix: str) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix.rstrip('.') or 'scenario'} = {data!r}: expected a table")
    if cls is NetworkConfig:
        return _network(data, prefix)
    plugins = getattr(cls, "_registry", None)
    known = {toml_key(f.name): f.name for f in fields(cls) if f.name != "tables" or not plugins}
    section = prefix.rstrip(".")
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    tables: dict[str, Any] = {}
    for key, value in data.items():
        if key in known:
            name = known[key]
            tp = hints[name]
            kwargs[name] = (_build(tp, value, f"{prefix}{key}.") if is_dataclass(tp)
                            else _coerce(tp, value, f"{prefix}{key}"))
        elif plugins and isinstance(value, dict):
            tables[key] = _plugin_table(plugins, key, value, f"{prefix}{key}.")
        elif (section, key) in MOVED:
            raise ConfigError(f"{prefix}{key} = {value!r}: this setting has moved to "
                              f"{MOVED[section, key]}")
        else:
            also = f"; and a table per {plugins}, [{section}.<kind>]" if plugins else ""
            raise ConfigError(f"{prefix}{key} = {value!r}: unknown setting "
                              f"(known: {', '.join(known)}{also})")
    if plugins:
        kwargs["tables"] = tables
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"{section}: {exc}") from None
    except ConfigError as exc:
        if getattr(cls, "_relative_names", False):
            raise ConfigError(f"{prefix}{exc}") from None
        raise


def _network(data: dict[str, Any], prefix: str) -> NetworkConfig:
    """[network]: the section's own keys, and the model's settings into its parameter record
    (a ParamError of the network package becomes a ConfigError naming network.<field>)."""
    hints = typing.get_type_hints(NetworkConfig)
    own = {k: _coerce(hints[k], v, f"{prefix}{k}") for k, v in data.items()
           if k in NetworkConfig.OWN}
    model = own.get("model", "ideal")
    if model not in net.MODELS:
        NetworkConfig(model=model)   # names the field
    cls = net.MODELS[model][0]
    model_hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for key, value in data.items():
        if key in NetworkConfig.OWN:
            continue
        name = next((f.name for f in fields(cls) if toml_key(f.name) == key), key)
        if model_hints.get(name) is float and type(value) is int:
            value = float(value)     # 125000 and 125e3 are the same bit rate
        values[name] = value
    try:
        params = net.make_params(model, values)
    except net.ParamError as exc:
        raise ConfigError(f"{prefix}{exc}") from None
    except TypeError as exc:
        raise ConfigError(f"{prefix.rstrip('.')}: {exc}") from None
    return NetworkConfig(**own, params=params)


def _plugin_table(kind: str, name: str, data: dict[str, Any], prefix: str) -> Any:
    """A plugin's parameter record from its table; its own errors get the table's name."""
    try:
        params_cls = REGISTRIES[kind].load(name).Params
    except PluginError as exc:
        raise ConfigError(f"{prefix.rstrip('.')}: {exc}") from None
    try:
        return _build(params_cls, data, prefix)
    except ConfigError:
        raise
    except (ValueError, TypeError) as exc:   # the plugin's own check
        text = str(exc)
        field_named = text.split(" ", 1)[0] in {toml_key(f.name) for f in fields(params_cls)}
        raise ConfigError(f"{prefix}{text}" if field_named
                          else f"{prefix.rstrip('.')}: {text}") from None


def _coerce(tp: Any, value: Any, name: str) -> Any:
    origin = typing.get_origin(tp)
    if origin is not None and origin is not tuple:   # Gain: a number or a list of numbers
        scalar, listed = typing.get_args(tp)
        return _coerce(listed if isinstance(value, list | tuple) else scalar, value, name)
    if origin is tuple:
        inner = typing.get_args(tp)[0]
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{name} = {value!r}: expected a list")
        return tuple(_coerce(inner, v, f"{name}[{i}]") for i, v in enumerate(value))
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{name} = {value!r}: expected a number")
        if not math.isfinite(value):
            raise ConfigError(f"{name} = {value!r}: must be finite")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{name} = {value!r}: expected an integer")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{name} = {value!r}: expected true or false")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{name} = {value!r}: expected a string")
        return value
    raise ConfigError(f"{name}: unsupported type {tp}")

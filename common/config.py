"""Scenario configuration: frozen dataclasses loaded in layers.

defaults (this file: the paper's Section 4) <- scenario TOML file <- `--set section.key=value`.
Unknown sections or keys, wrong types and out-of-range values raise ConfigError naming the
field and the value. Every assumption the paper leaves open is a named setting here.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
import typing
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any, ClassVar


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
    the tip of a planar arm, the robot's tool frame, or a URDF's last frame).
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

    def __post_init__(self) -> None:
        _check(self.model in ARM_MODELS, "arm.model", self.model,
               "expected 'two_link', 'chain' or 'urdf'")
        if self.model == "urdf":
            _check(bool(self.urdf) != bool(self.robot), "arm.urdf", self.urdf or self.robot,
                   "a urdf model needs exactly one of arm.urdf (a file) and arm.robot (a name)")
            _check(len(set(self.joints)) == len(self.joints), "arm.joints", self.joints,
                   "names a joint twice")
            return
        for name in ("urdf", "robot", "joints", "package_dirs"):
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


@dataclass(frozen=True)
class ObserverConfig:
    lambda1: float = 0.01
    lambda2: float = 1.2
    eps1: float = 1.2
    eps1p: float = 1.0
    eps1pp: float = 1.0
    eps2: float = 1.0
    eps2p: float = 1.0
    eps2pp: float = 1.0
    gamma: float = 0.5
    chi1_update: str = "trapezoid"     # "euler" stalls near 1e-5 N m at h = 1 ms
    enabled: bool = True               # false: the ablation without observer, w_hat = 0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float):
                _check(value > 0, f"observer.{f.name}", value, "must be > 0")
        _check(0 < self.gamma < 1, "observer.gamma", self.gamma, "must be in (0, 1)")
        _check(self.chi1_update in ("trapezoid", "euler"), "observer.chi1_update",
               self.chi1_update, "expected 'trapezoid' or 'euler'")


Gain = float | tuple[float, ...]   # one number for every joint, or one per joint
GAINS = tuple(f"k{i}" for i in range(1, 9))
LAWS = ("fixed_time", "linear")


def per_joint(value: Gain, n: int) -> tuple[float, ...]:
    """A scalar-or-list setting as one value per joint (lengths are checked by Scenario)."""
    return (value,) * n if isinstance(value, float) else value


@dataclass(frozen=True)
class ControlConfig:
    """The gains of (26) and (36): the paper's diagonal matrices, a number or one per joint."""

    k1: Gain = 1.0
    k2: Gain = 2.5
    k3: Gain = 0.025
    k4: Gain = 1e-7
    k5: Gain = 0.0025
    k6: Gain = 0.025
    k7: Gain = 0.025
    k8: Gain = 1e-9
    m: int = 9
    n: int = 13
    initial_jump: str = "none"         # ASSUMPTION: no phi_p jump fed forward at t = 0
    on_controller_loss: str = "brake"  # the servo's policy while the controller is away:
                                       # "brake" (hold q where the fault was detected),
                                       # "hold" the last commands, or "gravity" (G - w_hat only)
    brake_kp: Gain = 100.0             # the brake's PD gains [1/s^2], [1/s]: critically damped
    brake_kd: Gain = 20.0              # at 10 rad/s
    # The ablation "linear": phi_p(e) = -k_p e and phi_nu(e) = -k_nu e through the same servo
    # and triggers (a computed-torque PD). The defaults are the secants of the paper's laws at
    # |e| = 0.1 rad (the initial error): the same effort there, weaker below it.
    law: str = "fixed_time"
    k_p: Gain = 5.59
    k_nu: Gain = 0.077

    def __post_init__(self) -> None:
        for name in (*GAINS, "k_p", "k_nu"):
            value = getattr(self, name)
            _check(all(v > 0 for v in per_joint(value, 1)), f"control.{name}", value,
                   "must be > 0")
        _check(self.law in LAWS, "control.law", self.law, "expected 'fixed_time' or 'linear'")
        _check(0 < self.m < self.n, "control.m", self.m, f"needs 0 < m < n = {self.n}")
        _check(self.initial_jump in ("none", "from_zero"), "control.initial_jump",
               self.initial_jump, "expected 'none' or 'from_zero'")
        _check(self.on_controller_loss in ("brake", "hold", "gravity"),
               "control.on_controller_loss", self.on_controller_loss,
               "expected 'brake', 'hold' or 'gravity'")
        for name in ("brake_kp", "brake_kd"):
            value = getattr(self, name)
            _check(all(v > 0 for v in per_joint(value, 1)), f"control.{name}", value,
                   "must be > 0")


TRIGGER_KINDS = ("paper", "periodic", "relative", "dynamic", "deadband")
# The parameters each kind needs, and for which loop: (setting, loops, allowed range). A number
# setting left at 0 is not set.
TRIGGER_PARAMETERS: dict[str, tuple[tuple[str, str, str], ...]] = {
    "paper": (("rho_p", "p", "(0, 1)"), ("rho_nu", "nu", "(0, 1)")),
    "periodic": (("period_samples", "p nu", ">= 1"),),
    "relative": (("sigma", "p nu", "(0, 1)"),),
    "dynamic": (("rho_p", "p", "(0, 1)"), ("rho_nu", "nu", "(0, 1)"),
                ("dynamic_lambda", "p nu", "> 0"), ("dynamic_theta", "p nu", "> 0")),
    "deadband": (("delta_p", "p", "> 0"), ("delta_nu", "nu", "> 0")),
}


@dataclass(frozen=True)
class TriggerConfig:
    """ETM-p and ETM-nu: which policy decides an event, and its parameters.

    `kind` sets both triggers; `kind_p` or `kind_nu`, when given, overrides it for one.
    """

    etc: bool = True                   # false: every sample updates both loops (no-ETC)
    kind: str = "paper"                # paper (28)/(38), periodic, relative, dynamic, deadband
    kind_p: str = ""                   # ETM-p's own kind ("": trigger.kind)
    kind_nu: str = ""                  # ETM-nu's own kind ("": trigger.kind)
    rho_p: Gain = (0.1, 0.4)           # paper, dynamic: a number for every joint, or one per joint
    rho_nu: Gain = (0.1, 0.4)
    period_samples: int = 1            # periodic: every N samples (1: every sample, no-ETC)
    sigma: Gain = 0.0                  # relative: |e - e(t_k)| >= sigma |e|, in (0, 1)
    dynamic_lambda: Gain = 0.0         # dynamic: eta' = -lambda eta + (Theta - |z|) [1/s]
    dynamic_theta: Gain = 0.0          # dynamic: fire when eta + theta (Theta - |z|) < 0 [s]
    delta_p: Gain = 0.0                # deadband: |q - q(t_k)| >= delta_p [rad]
    delta_nu: Gain = 0.0               # deadband: |q' - q'(t_k)| >= delta_nu [rad/s]
    resend_after: int = 0              # beyond the paper: re-sample a joint whose command has
                                       # not arrived within this many samples (0: off)

    def __post_init__(self) -> None:
        _check(self.resend_after >= 0, "trigger.resend_after", self.resend_after, "must be >= 0")
        kinds = ", ".join(repr(k) for k in TRIGGER_KINDS)
        _check(self.kind in TRIGGER_KINDS, "trigger.kind", self.kind, f"expected one of {kinds}")
        for name in ("kind_p", "kind_nu"):
            value = getattr(self, name)
            _check(value in ("", *TRIGGER_KINDS), f"trigger.{name}", value,
                   f"expected one of {kinds}, or \"\" for trigger.kind")
        _check(self.period_samples >= 1, "trigger.period_samples", self.period_samples,
               "must be >= 1")
        for name in ("rho_p", "rho_nu", "sigma"):
            value = getattr(self, name)
            unset_ok = name == "sigma"
            _check(all(0 < v < 1 or (unset_ok and v == 0) for v in per_joint(value, 1)),
                   f"trigger.{name}", value,
                   "entries must be in (0, 1)" + (" (0: not set)" if unset_ok else ""))
        for name in ("dynamic_lambda", "dynamic_theta", "delta_p", "delta_nu"):
            value = getattr(self, name)
            _check(all(v >= 0 for v in per_joint(value, 1)), f"trigger.{name}", value,
                   "entries must be > 0 (0: not set)")
        for loop in ("p", "nu"):
            which = f"kind_{loop}" if getattr(self, f"kind_{loop}") else "kind"
            kind = getattr(self, which)
            for name, loops, allowed in TRIGGER_PARAMETERS[kind]:
                value = getattr(self, name)
                _check(loop not in loops.split() or isinstance(value, int)
                       or all(v != 0 for v in per_joint(value, 1)), f"trigger.{name}", value,
                       f"not set, and trigger.{which} = {kind!r} needs it (entries {allowed}, "
                       "a number or one per joint)")

    def kind_of(self, loop: str) -> str:
        """The kind of ETM-p (loop "p") or ETM-nu ("nu")."""
        return getattr(self, f"kind_{loop}") or self.kind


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
    faults: FaultsConfig = field(default_factory=FaultsConfig)
    sweep: SweepConfig = field(default_factory=SweepConfig)
    compare: CompareConfig = field(default_factory=CompareConfig)
    montecarlo: MonteCarloConfig = field(default_factory=MonteCarloConfig)

    def __post_init__(self) -> None:
        n = self.n_joints
        _check(n >= 1, "initial.q", self.initial.q, "needs one entry per controlled joint")
        if self.arm.planar or self.arm.joints:   # else initial.q defines n
            _per_joint("initial.q", self.initial.q, n)
        _per_joint("initial.qd", self.initial.qd, n)
        _per_joint("trajectory.offset", self.trajectory.offset, n)
        _per_joint("trajectory.amplitude", self.trajectory.amplitude, n)
        trigger_gains = ("rho_p", "rho_nu", "sigma", "dynamic_lambda", "dynamic_theta",
                         "delta_p", "delta_nu")
        control_gains = (*GAINS, "k_p", "k_nu", "brake_kp", "brake_kd")
        for section, names in (("trigger", trigger_gains), ("control", control_gains)):
            for name in names:
                value = getattr(getattr(self, section), name)
                if not isinstance(value, float):
                    _per_joint(f"{section}.{name}", value, n)

    @property
    def n_joints(self) -> int:
        """Joints of the planar arms' links; of a URDF, of arm.joints or else of initial.q.

        A URDF's own count is checked against this when the model is built (shell.wiring)."""
        if self.arm.planar:
            return len(self.arm.m)
        return len(self.arm.joints) if self.arm.joints else len(self.initial.q)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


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
            table(f"{name}.{k}", v)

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


def _parse_override(item: str) -> tuple[list[str], tuple[int, ...], Any]:
    name, sep, text = item.partition("=")
    path = [p.strip() for p in name.split(".")]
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
    """The built-in value of the setting at `names`."""
    node: Any = Scenario()
    for i, part in enumerate(names):
        if not is_dataclass(node) or part not in {f.name for f in fields(node)}:
            raise ConfigError(f"{'.'.join(names[:i + 1])}: unknown setting")
        node = getattr(node, part)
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
    known = {f.name: f for f in fields(cls)}
    for key, value in data.items():
        if key not in known:
            raise ConfigError(f"{prefix}{key} = {value!r}: unknown setting "
                              f"(known: {', '.join(known)})")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for name in data:
        tp = hints[name]
        if is_dataclass(tp):
            kwargs[name] = _build(tp, data[name], f"{prefix}{name}.")
        else:
            kwargs[name] = _coerce(tp, data[name], f"{prefix}{name}")
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"{prefix.rstrip('.')}: {exc}") from exc
    except ConfigError as exc:
        if getattr(cls, "_relative_names", False):
            raise ConfigError(f"{prefix}{exc}") from None
        raise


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

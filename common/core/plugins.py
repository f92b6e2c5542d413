"""The contracts of the three extension points: trigger policies, control laws and disturbance
observers. The built-ins implement them exactly as a plugin does (`docs/plugins.md`).

A plugin is a class with

    Params                      a frozen dataclass: its parameters, every one with a default,
                                read from its own scenario table ([trigger.<name>],
                                [control.<name>], [observer.<name>]); it validates itself in
                                __post_init__ and raises ValueError naming the field
    build(params, ctx)          a classmethod: the component for one context (below)

and the methods of its kind; a trigger may also declare `front`, the axes `etc-cosim front` sweeps
it over (`FrontAxis`). The shell builds every component before the run, inside the role
process that runs it, the same on every transport; a component is then called by the nodes only,
on their own thread, so it must be deterministic: no clock, no global random state, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

from etc_cosim.core.arm import ArmModel, Vec
from etc_cosim.core.params import Gain, pick

P, NU = "p", "nu"     # the two loops: position (ETM-p, phi_p of (26)), velocity (ETM-nu, (36))


class Trigger(Protocol):
    """A trigger policy: at every sample, per joint and loop, whether the loop is sampled now.

    fire(e, y, z, part, force) is called by the sensor once per sample for ETM-p and once for
    ETM-nu of each joint, in sample order:

    e      the loop's error now: e_p = x - x_d (24), or e_nu = nu - alpha_nu (34)
    y      the value the loop measures: q for ETM-p, q' for ETM-nu
    z      the paper's measurement error (27)/(37): phi(e(t)) - phi(e(t_k)), t_k the last event
    part   the law's state part of the threshold (`LoopLaw.phi_and_part`)
    force  fire whatever the rule says (t = 0, ETC off, a re-sample, a resynchronisation)

    It returns True to fire. It may keep any state of its own (the value at its last event, a
    counter, an internal variable) and must update it when it fires, forced or not.
    """

    def fire(self, e: float, y: float, z: float, part: float, force: bool) -> bool: ...


class LoopLaw(Protocol):
    """One loop's feedback law for one joint: phi_p inside alpha_nu (26) or phi_nu in (36).

    phi(e)            the law's output for the error e (the controller calls it per event)
    phi_and_part(e)   phi(e) and the state part of its triggers' threshold, equal to phi(e) to
                      the last bit (the sensor calls it every sample)
    k_0               the law's floor |phi(e)| -> k_0 as e -> 0 (0 if it has none); the paper's
                      trigger adds it to its threshold
    """

    k_0: float

    def phi(self, e: float) -> float: ...

    def phi_and_part(self, e: float) -> tuple[float, float]: ...


class Observer(Protocol):
    """A disturbance observer, fed every sample in order: update(x, nu, q'', tau_(k-1)) returns
    w_hat [N m] at this sample (see `etc_cosim.observer.fxo`)."""

    def update(self, x: Vec, nu: Vec, qdd: Vec, tau_prev: Vec) -> Vec: ...


@dataclass(frozen=True)
class TriggerContext:
    """Where a trigger is built: for one joint and loop, guarding `law` (that loop's law)."""

    joint: int
    loop: str            # "p" (ETM-p) or "nu" (ETM-nu)
    law: LoopLaw
    period_s: float      # h
    n_joints: int

    def pick(self, value: Gain) -> float:
        """This joint's entry of a number-or-list parameter."""
        return pick(value, self.joint)

    def of_loop(self, for_p: Gain, for_nu: Gain) -> float:
        """This joint's entry of the parameter of this loop."""
        return pick(for_p if self.loop == P else for_nu, self.joint)


@dataclass(frozen=True)
class LawContext:
    """Where a law is built: for one joint and loop."""

    joint: int
    loop: str
    n_joints: int

    def pick(self, value: Gain) -> float:
        return pick(value, self.joint)

    def of_loop(self, for_p: Gain, for_nu: Gain) -> float:
        return pick(for_p if self.loop == P else for_nu, self.joint)


@dataclass(frozen=True)
class ObserverContext:
    """Where an observer is built: the nominal arm model, h and the number of joints."""

    model: ArmModel
    period_s: float
    n_joints: int


@dataclass(frozen=True)
class FrontAxis:
    """One axis of a trigger's front (`etc-cosim front`): the settings it is swept over.

    A trigger class may declare `front: ClassVar[tuple[FrontAxis, ...]]`; the front runs the
    product of its axes. Each value v of an axis sets every field of `fields` (keys of the
    trigger's table; by default the field called `name`) to v, or with `scale` to v times that
    field's value in the scenario (each entry of a per-joint list).
    """

    name: str                      # the axis's name in tables, figures and --axis
    values: tuple[float, ...]      # the default settings, at least two
    fields: tuple[str, ...] = ()   # the fields it sets (default: (name,))
    scale: bool = False            # v x the scenario's value, not v itself

    @property
    def sets(self) -> tuple[str, ...]:
        return self.fields or (self.name,)


@dataclass(frozen=True)
class NoParams:
    """The parameter record of a plugin without parameters."""


class Plugin(Protocol):
    """What the registry checks a plugin class for (besides its kind's methods)."""

    Params: ClassVar[type]

    @classmethod
    def build(cls, params: Any, ctx: Any) -> Any: ...


# The methods each kind's component must have, for the registry's check.
METHODS: dict[str, tuple[str, ...]] = {"trigger": ("fire",), "law": ("phi", "phi_and_part"),
                                       "observer": ("update",)}

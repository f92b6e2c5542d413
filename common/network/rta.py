"""Worst-case response times of periodic CAN frames: the analysis of Tindell, Burns and
Wellings as revised by Davis, Burns, Bril and Lukkien, "Controller Area Network (CAN)
schedulability analysis: refuted, revisited and revised", Real-Time Systems 35 (2007).

For frame m (priority: lower identifier wins), with C its longest transmission time, T its
period, J its queuing jitter, and tau_bit one bit time, all in integer picoseconds:

    B_m = max C_k over lower-priority k                   blocking, non-preemptive (0 if none)
    t_m = B_m + sum_{k in hep(m)} ceil((t_m + J_k) / T_k) C_k       level-m busy period, from C_m
    Q_m = ceil((t_m + J_m) / T_m)                           instances of m in the busy period
    w_m(q) = B_m + q C_m + sum_{k in hp(m)} ceil((w_m(q) + J_k + tau_bit) / T_k) C_k
    R_m(q) = J_m + w_m(q) - q T_m + C_m,   R_m = max over q = 0 .. Q_m - 1

The busy period is finite only if the frames of priority m and higher use less than the whole
bus; otherwise R_m is None.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from etc_cosim.network.errors import ParamError, check, is_int


@dataclass(frozen=True)
class Stream:
    """A periodic frame: identifier (lower wins), C, T, J and deadline D (default T), in ps."""

    ident: int
    C: int
    T: int
    J: int = 0
    D: int | None = None

    def __post_init__(self) -> None:
        for name, low in (("C", 1), ("T", 1), ("J", 0)):
            v = getattr(self, name)
            check(is_int(v) and v >= low, f"stream.{name}", v,
                  f"expected integer picoseconds >= {low}")


@dataclass(frozen=True)
class Response:
    """R: the worst-case response time (None: unbounded), B the blocking, busy the level-m busy
    period, Q the instances in it, q the instance that gave R."""

    R: int | None
    B: int
    busy: int | None
    Q: int
    q: int

    def meets(self, deadline: int) -> bool:
        return self.R is not None and deadline >= self.R


def _ceil(a: int, b: int) -> int:
    return -(-a // b)


def response_times(streams: list[Stream], tau_bit: int) -> list[Response]:
    """The response of every stream, in the given order."""
    check(is_int(tau_bit) and tau_bit > 0, "tau_bit", tau_bit, "expected integer ps > 0")
    idents = [s.ident for s in streams]
    if len(set(idents)) != len(idents):
        raise ParamError("streams", sorted(idents), "two streams share an identifier")
    return [_one(m, streams, tau_bit) for m in streams]


def _one(m: Stream, streams: list[Stream], tau: int) -> Response:
    hp = [s for s in streams if s.ident < m.ident]
    hep = [*hp, m]
    B = max((s.C for s in streams if s.ident > m.ident), default=0)
    if sum(Fraction(s.C, s.T) for s in hep) >= 1:
        return Response(None, B, None, 0, 0)
    t = m.C
    while True:
        nxt = B + sum(_ceil(t + s.J, s.T) * s.C for s in hep)
        if nxt == t:
            break
        t = nxt
    Q = _ceil(t + m.J, m.T)
    worst, at = -1, 0
    w = B
    for q in range(Q):
        w = max(w, B + q * m.C)   # w(q) >= w(q - 1) + C: a valid start for the iteration
        while True:
            nxt = B + q * m.C + sum(_ceil(w + s.J + tau, s.T) * s.C for s in hp)
            if nxt == w:
                break
            w = nxt
        R = m.J + w - q * m.T + m.C
        if worst < R:
            worst, at = R, q
    return Response(worst, B, t, Q, at)

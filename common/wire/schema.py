"""The wire format: versioned msgpack maps of plain float64 values; the only msgpack user.

Every payload is a map with `v` (schema version), `kind`, `run` (CRC-32 of the run id, so a
payload replayed from another run is refused even on the right key) and the fields of its
message. Decoding is strict: anything but exactly the expected map is a SchemaError with a
short reason (counted by the receiver) and a message naming the field and the value.
"""

from __future__ import annotations

import json
import math
import zlib
from collections.abc import Mapping
from typing import Any

import msgpack

from etc_cosim.protocol import (
    COMMAND,
    ESTIMATE,
    MEASUREMENT,
    NETDONE,
    NETTICK,
    NOCOMMAND,
    SAMPLE,
    TRUTH,
    Command,
    Estimate,
    Measurement,
    Message,
    NetDone,
    NetTick,
    NoCommand,
    Sample,
    Truth,
)

VERSION = 1
MAX_ABS = 1e9   # no angle, rate, torque or time of a sane run comes near; beyond it pow() overflows
KIND = {MEASUREMENT: "meas", ESTIMATE: "est", SAMPLE: "smp", COMMAND: "cmd", NOCOMMAND: "nocmd",
        TRUTH: "truth", NETDONE: "done", NETTICK: "tick"}
_FIELDS = {
    MEASUREMENT: frozenset({"v", "kind", "run", "k", "t", "q", "qd", "qdd", "tau"}),
    ESTIMATE: frozenset({"v", "kind", "run", "k", "w_hat"}),
    SAMPLE: frozenset({"v", "kind", "run", "k", "seq", "j", "t", "q", "qd", "p", "nu"}),
    COMMAND: frozenset({"v", "kind", "run", "k", "seq", "j", "phi_p", "u_nu"}),
    NOCOMMAND: frozenset({"v", "kind", "run", "k", "seq", "j"}),
    TRUTH: frozenset({"v", "kind", "run", "k", "x_d", "e_p", "e_nu", "w", "tau"}),
    NETDONE: frozenset({"v", "kind", "run", "k", "into", "stop"}),
    NETTICK: frozenset({"v", "kind", "run", "k", "expect", "dropped"}),
}
DROP_REASONS = ("overflow", "superseded", "loss")
_OPTIONAL = {COMMAND: frozenset({"phi_p", "u_nu"})}
_REQUIRED = {link: fields - _OPTIONAL.get(link, frozenset()) for link, fields in _FIELDS.items()}
LEDGER_FIELDS = {"sent", "received", "rejected", "lost", "duplicated", "resent", "deduplicated",
                 "dropped"}


class SchemaError(ValueError):
    """A payload that is not a valid message of its link; `reason` is the counter's name."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


def run_tag(run_id: str) -> int:
    return zlib.crc32(run_id.encode())


class Codec:
    """Encodes and strictly decodes the messages of one run with `n_joints` joints."""

    def __init__(self, run_id: str, n_joints: int):
        self.run = run_tag(run_id)
        self.n = n_joints
        self.max_bytes = 256 + 48 * n_joints
        self.max_tick = 256 + 2048 * n_joints     # a tick lists the round's drops
        self._pack = msgpack.Packer(use_bin_type=True).pack

    # -- encode -------------------------------------------------------------------------

    def encode(self, msg: Message) -> bytes:
        if type(msg) is NetDone:      # the network's per-sample pair first: a fleet's most
            return self._pack({"v": VERSION, "kind": "done", "run": self.run, "k": msg.k,
                               "into": msg.into, "stop": msg.stop})
        if type(msg) is NetTick:      # frequent messages after the plant's measurement
            return self._pack({"v": VERSION, "kind": "tick", "run": self.run, "k": msg.k,
                               "expect": msg.expect, "dropped": msg.dropped})
        if type(msg) is Measurement:
            return self._pack({"v": VERSION, "kind": "meas", "run": self.run, "k": msg.k,
                               "t": msg.t, "q": msg.q, "qd": msg.qd, "qdd": msg.qdd,
                               "tau": msg.tau})
        if type(msg) is Estimate:
            return self._pack({"v": VERSION, "kind": "est", "run": self.run, "k": msg.k,
                               "w_hat": msg.w_hat})
        if type(msg) is Sample:
            return self._pack({"v": VERSION, "kind": "smp", "run": self.run, "k": msg.k,
                               "seq": msg.seq, "j": msg.joint, "t": msg.t, "q": msg.q,
                               "qd": msg.qd, "p": msg.etm_p, "nu": msg.etm_nu})
        if type(msg) is Command:
            d: dict[str, Any] = {"v": VERSION, "kind": "cmd", "run": self.run, "k": msg.k,
                                 "seq": msg.seq, "j": msg.joint}
            if msg.phi_p is not None:
                d["phi_p"] = msg.phi_p
            if msg.u_nu is not None:
                d["u_nu"] = msg.u_nu
            return self._pack(d)
        if type(msg) is Truth:
            return self._pack({"v": VERSION, "kind": "truth", "run": self.run, "k": msg.k,
                               "x_d": msg.x_d, "e_p": msg.e_p, "e_nu": msg.e_nu, "w": msg.w,
                               "tau": msg.tau})
        if type(msg) is NoCommand:
            return self._pack({"v": VERSION, "kind": "nocmd", "run": self.run, "k": msg.k,
                               "seq": msg.seq, "j": msg.joint})
        raise TypeError(f"not a message: {msg!r}")

    # -- decode -------------------------------------------------------------------------

    def decode(self, link: str, payload: bytes, joint: int | None = None) -> Message:
        """The message of `link` in `payload`; `joint` is the joint its key names, if any."""
        if len(payload) > (self.max_bytes if link != NETTICK else self.max_tick):
            raise SchemaError("oversize", f"{len(payload)} bytes > {self.max_bytes}")
        try:
            d = msgpack.unpackb(payload, raw=False, use_list=False, strict_map_key=True)
        except Exception as exc:  # any byte string may arrive: never let it escape
            raise SchemaError("malformed", f"not msgpack ({type(exc).__name__})") from None
        if type(d) is not dict:
            raise SchemaError("malformed", f"expected a map, got {type(d).__name__}")
        # a networked run's two messages per arm and sample: the usual case at once (any other
        # falls through to the checks below, which name what is wrong)
        if (link in (NETDONE, NETTICK) and d.keys() == _FIELDS[link]
                and type(d["v"]) is int and d["v"] == VERSION and d["kind"] == KIND[link]
                and type(d["run"]) is int and d["run"] == self.run):
            if link == NETDONE:
                return NetDone(_int(d, "k"), _int(d, "into"), _bool(d, "stop"))
            return NetTick(_int(d, "k"), _int(d, "expect"), self._drops(d["dropped"]))
        if type(d.get("v")) is not int or d["v"] != VERSION:
            raise SchemaError("version", f"v = {d.get('v')!r}, expected {VERSION}")
        if d.get("kind") != KIND[link]:
            raise SchemaError("kind", f"kind = {d.get('kind')!r} on the {link} link")
        if type(d.get("run")) is not int or d["run"] != self.run:
            raise SchemaError("run", f"run = {d.get('run')!r}, expected {self.run}")
        keys = d.keys()
        expected = _FIELDS[link]
        if not _REQUIRED[link] <= keys or not keys <= expected:
            missing = sorted(_REQUIRED[link] - keys)
            unknown = sorted(str(k) for k in keys - expected)
            raise SchemaError("fields", f"missing {missing}, unknown {unknown}")
        k = _int(d, "k")
        if link == MEASUREMENT:
            return Measurement(k, _float(d, "t"), self._vec(d, "q"), self._vec(d, "qd"),
                               self._vec(d, "qdd"), self._vec(d, "tau"))
        if link == ESTIMATE:
            return Estimate(k, self._vec(d, "w_hat"))
        if link == TRUTH:
            return Truth(k, *(self._vec(d, f) for f in ("x_d", "e_p", "e_nu", "w", "tau")))
        if link == NETDONE:
            return NetDone(k, _int(d, "into"), _bool(d, "stop"))
        if link == NETTICK:
            return NetTick(k, _int(d, "expect"), self._drops(d["dropped"]))
        seq, j = _int(d, "seq"), _int(d, "j")
        if j >= self.n or (joint is not None and j != joint):
            raise SchemaError("joint", f"j = {j} (key joint {joint}, {self.n} joints)")
        if link == NOCOMMAND:
            return NoCommand(k, seq, j)
        if link == SAMPLE:
            return Sample(k, seq, j, _float(d, "t"), _float(d, "q"), _float(d, "qd"),
                          _bool(d, "p"), _bool(d, "nu"))
        phi_p = _float(d, "phi_p") if "phi_p" in d else None
        u_nu = _float(d, "u_nu") if "u_nu" in d else None
        if phi_p is None and u_nu is None:
            raise SchemaError("fields", "a command needs phi_p or u_nu")
        return Command(k, seq, j, phi_p, u_nu)

    def _drops(self, v: Any) -> tuple[tuple[str, int, int, str], ...]:
        """A tick's drops: (link, joint, seq, reason) each, of this run's links and joints."""
        if type(v) is not tuple:
            raise SchemaError("type", f"dropped = {v!r}: expected a list")
        for item in v:
            ok = (type(item) is tuple and len(item) == 4 and item[0] in (SAMPLE, COMMAND)
                  and type(item[1]) is int and 0 <= item[1] < self.n
                  and type(item[2]) is int and item[2] >= 0 and item[3] in DROP_REASONS)
            if not ok:
                raise SchemaError("type", f"dropped entry {item!r}: expected [link, joint, "
                                          "seq, reason]")
        return v

    def _vec(self, d: dict, name: str) -> tuple[float, ...]:
        v = d[name]
        if type(v) is not tuple or len(v) != self.n:
            raise SchemaError("joint_count", f"{name} = {v!r}: expected {self.n} floats")
        # the usual case at once: a finite sum means no inf or NaN, then min and max are exact
        if (all([type(x) is float for x in v]) and math.isfinite(sum(v))
                and min(v) >= -MAX_ABS and max(v) <= MAX_ABS):
            return v
        for x in v:  # the first offending entry names the reason
            if type(x) is not float:
                raise SchemaError("type", f"{name} = {v!r}: expected floats")
            if not math.isfinite(x):
                raise SchemaError("non_finite", f"{name} = {v!r}")
            if abs(x) > MAX_ABS:
                raise SchemaError("range", f"{name} = {v!r}: beyond +-{MAX_ABS:g}")
        return v


def _int(d: dict, name: str) -> int:
    v = d[name]
    if type(v) is not int or v < 0:
        raise SchemaError("type", f"{name} = {v!r}: expected an integer >= 0")
    return v


def _float(d: dict, name: str) -> float:
    v = d[name]
    if type(v) is not float:
        raise SchemaError("type", f"{name} = {v!r}: expected a float")
    if not math.isfinite(v):
        raise SchemaError("non_finite", f"{name} = {v!r}")
    if abs(v) > MAX_ABS:
        raise SchemaError("range", f"{name} = {v!r}: beyond +-{MAX_ABS:g}")
    return v


def _bool(d: dict, name: str) -> bool:
    v = d[name]
    if type(v) is not bool:
        raise SchemaError("type", f"{name} = {v!r}: expected true or false")
    return v


def encode_stats(node: str, ledger: dict[str, Any], extra: dict[str, Any]) -> bytes:
    """A node's counters, as served on its stats key."""
    return msgpack.packb({"v": VERSION, "node": node, "ledger": ledger, "extra": extra})


def decode_stats(payload: bytes) -> dict[str, Any]:
    try:
        d = msgpack.unpackb(payload, raw=False)
    except Exception as exc:  # any byte string may arrive: never let it escape
        raise SchemaError("malformed", f"stats are not msgpack ({type(exc).__name__})") from None
    if type(d) is not dict or d.get("v") != VERSION or set(d) != {"v", "node", "ledger", "extra"}:
        raise SchemaError("fields", "stats need v, node, ledger and extra")
    ledger = d["ledger"]
    if type(ledger) is not dict or set(ledger) != LEDGER_FIELDS:
        raise SchemaError("fields", f"a ledger needs {sorted(LEDGER_FIELDS)}")
    return d


def encode_report(report: Mapping[str, Any]) -> bytes:
    """The end-of-run report, for listeners (the monitor compares its own counts with it)."""
    return json.dumps(report).encode()


def decode_report(payload: bytes) -> dict[str, Any]:
    try:
        d = json.loads(payload)
    except ValueError:
        raise SchemaError("malformed", "the report is not JSON") from None
    if type(d) is not dict or "links" not in d:
        raise SchemaError("fields", "a report needs links")
    return d

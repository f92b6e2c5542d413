"""Network models in virtual time: ideal, CAN, switched Ethernet, TDMA.

    from etc_cosim import network as net
    params = net.make_params("can", {"bit_rate": 125e3, "stuffing": "exact"})
    flows = [net.Flow("arm0/plant", "arm0/controller", "sample", arm=0, joint=j,
                      period_s=1e-3) for j in range(2)]
    bus = net.build(params, flows)
    bus.submit(net.to_ps(0.001), flows[0], payload_bytes)
    for d in bus.deliveries_until(net.to_ps(0.002)): ...

Pure and deterministic: no clock, no I/O; times are integer picoseconds (see model.py).
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any

from etc_cosim.network.can import CanNetwork, CanParams
from etc_cosim.network.errors import ParamError
from etc_cosim.network.ethernet import EthernetNetwork, EthernetParams
from etc_cosim.network.ideal import IdealNetwork, IdealParams
from etc_cosim.network.model import (
    PS,
    Common,
    Delivery,
    Drop,
    Flow,
    Network,
    seconds,
    to_ps,
)
from etc_cosim.network.tdma import TdmaNetwork, TdmaParams

# name -> (parameter record, model)
MODELS: dict[str, tuple[type[Common], type[Network]]] = {
    "ideal": (IdealParams, IdealNetwork),
    "can": (CanParams, CanNetwork),
    "ethernet": (EthernetParams, EthernetNetwork),
    "tdma": (TdmaParams, TdmaNetwork),
}

__all__ = ["MODELS", "PS", "CanNetwork", "CanParams", "Common", "Delivery", "Drop",
           "EthernetNetwork", "EthernetParams", "Flow", "IdealNetwork", "IdealParams",
           "Network", "ParamError", "TdmaNetwork", "TdmaParams", "build", "make_params",
           "seconds", "settings", "to_ps"]


def settings(model: str) -> tuple[str, ...]:
    """The setting names of a model."""
    return tuple(f.name for f in dataclasses.fields(_params_class(model)))


def _params_class(model: str) -> type[Common]:
    if model not in MODELS:
        raise ParamError("model", model, f"unknown network model, expected one of "
                         f"{', '.join(map(repr, MODELS))}")
    return MODELS[model][0]


def make_params(model: str, values: Mapping[str, Any] | None = None) -> Common:
    """The parameter record of `model` from plain values (lists become tuples, a table of
    node -> seconds becomes pairs), validated: ParamError names the bad field and value."""
    cls = _params_class(model)
    hints = typing.get_type_hints(cls)
    names = settings(model)
    kwargs: dict[str, Any] = {}
    for key, value in (values or {}).items():
        if key not in names:
            raise ParamError(key, value, f"not a setting of the {model!r} network model "
                             f"(its settings: {', '.join(names)})")
        if "tuple" in str(hints[key]):
            if isinstance(value, Mapping):
                value = tuple(sorted(value.items()))
            elif isinstance(value, list):
                value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
        kwargs[key] = value
    return cls(**kwargs)


def build(params: Common, flows: list[Flow] | tuple[Flow, ...],
          identifiers: dict[Flow, int] | None = None) -> Network:
    """The model a parameter record names, for these flows (identifiers: explicit CAN ids or
    priorities per flow, lowest first, instead of params.priority)."""
    for _name, (cls, model) in MODELS.items():
        if type(params) is cls:
            return model(params, flows, identifiers)
    raise ParamError("params", type(params).__name__, "not a network parameter record")

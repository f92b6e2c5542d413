"""Rejections of bad settings: ParamError names the field and the value."""

from __future__ import annotations

import math
from typing import Any


class ParamError(ValueError):
    """A network setting is out of range or unknown: names the field and the value."""

    def __init__(self, field: str, value: Any, why: str):
        super().__init__(f"{field} = {value!r}: {why}")
        self.field, self.value, self.why = field, value, why


def check(ok: bool, field: str, value: Any, why: str) -> None:
    if not ok:
        raise ParamError(field, value, why)


def is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def check_rate(field: str, value: Any) -> None:
    check(is_number(value), field, value, "expected a finite number (bit/s)")
    check(value > 0, field, value, "must be > 0")


def check_seconds(field: str, value: Any) -> None:
    check(is_number(value), field, value, "expected a finite number of seconds")
    check(value >= 0, field, value, "must be >= 0")


def check_int(field: str, value: Any, low: int) -> None:
    check(is_int(value), field, value, "expected an integer")
    check(value >= low, field, value, f"must be >= {low}")

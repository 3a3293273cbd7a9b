"""The one check of a configuration number: finite, and not below zero (or above it)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from typing import Any

__all__ = ["check_fields", "check_number"]


def check_number(
    name: str,
    value: object,
    *,
    positive: bool = False,
    error: type[Exception] = ValueError,
    where: str = "",
) -> float:
    """``value`` as a float, or ``error`` naming ``name`` unless it is a finite number >= 0.

    ``positive`` asks for > 0; ``where`` goes in front of the name in the message (each layer
    raises its own error type and says whose value it is).

    Examples
    --------
    >>> check_number("margin_m", 2)
    2.0
    >>> check_number("width_m", 0.0, positive=True, where="plan: ")
    Traceback (most recent call last):
    ...
    ValueError: plan: width_m must be a finite number > 0, got 0.0
    """
    if (
        isinstance(value, int | float)
        and math.isfinite(value)
        and (value > 0.0 or (value == 0.0 and not positive))
    ):
        return float(value)
    bound = "> 0" if positive else ">= 0"
    raise error(f"{where}{name} must be a finite number {bound}, got {value!r}")


def check_fields(
    obj: Any,
    names: Iterable[str] | None = None,
    *,
    positive: bool = False,
    error: type[Exception] = ValueError,
    where: str = "",
) -> None:
    """:func:`check_number` on the fields ``names`` of ``obj`` (all its dataclass fields if None).

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass
    ... class Gains:
    ...     kp: float = 1.0
    ...     kv: float = -2.0
    >>> check_fields(Gains(), where="Gains.")
    Traceback (most recent call last):
    ...
    ValueError: Gains.kv must be a finite number >= 0, got -2.0
    """
    for name in names if names is not None else (f.name for f in dataclasses.fields(obj)):
        check_number(name, getattr(obj, name), positive=positive, error=error, where=where)

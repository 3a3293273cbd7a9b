"""The PX4 parameters the simulator exposes over the MAVLink parameter protocol.

PX4 sends parameters with *bytewise* encoding: an INT32 value travels as the float whose bytes
are the integer's bytes (MAVSDK decodes it so for a PX4 autopilot).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, TypeVar

__all__ = [
    "DEFAULTS",
    "ParamError",
    "ParamTable",
    "ParamType",
    "decode_bytewise",
    "encode_bytewise",
    "px4_field",
    "px4_values",
]

REAL32 = 9  # MAV_PARAM_TYPE_REAL32
INT32 = 6  # MAV_PARAM_TYPE_INT32
ParamType = int

# name -> (MAV_PARAM_TYPE, default)
DEFAULTS: dict[str, tuple[ParamType, float]] = {
    "MIS_TAKEOFF_ALT": (REAL32, 2.5),
    "COM_OF_LOSS_T": (REAL32, 1.0),
    "COM_OBL_RC_ACT": (INT32, 0),
    "COM_DISARM_LAND": (REAL32, 2.0),
    "COM_DISARM_PRFLT": (REAL32, 10.0),
    "COM_LOW_BAT_ACT": (INT32, 0),
    "MPC_XY_VEL_MAX": (REAL32, 12.0),
    "MPC_XY_CRUISE": (REAL32, 5.0),
    "MPC_Z_VEL_MAX_UP": (REAL32, 3.0),
    "MPC_Z_VEL_MAX_DN": (REAL32, 1.5),
    "MPC_ACC_HOR": (REAL32, 3.0),
    "MPC_ACC_HOR_MAX": (REAL32, 5.0),
    "MPC_ACC_UP_MAX": (REAL32, 4.0),
    "MPC_ACC_DOWN_MAX": (REAL32, 3.0),
    "MPC_TILTMAX_AIR": (REAL32, 45.0),
    "MPC_TKO_SPEED": (REAL32, 1.5),
    "MPC_LAND_SPEED": (REAL32, 0.7),
    "MPC_THR_HOVER": (REAL32, 0.5),
    "MPC_XY_P": (REAL32, 0.95),
    "MPC_Z_P": (REAL32, 1.0),
    "MPC_XY_VEL_P_ACC": (REAL32, 1.8),
    "MPC_Z_VEL_P_ACC": (REAL32, 4.0),
    "RTL_RETURN_ALT": (REAL32, 30.0),
    "RTL_DESCEND_ALT": (REAL32, 10.0),
    "BAT_LOW_THR": (REAL32, 0.15),
    "BAT_CRIT_THR": (REAL32, 0.07),
    "BAT_EMERGEN_THR": (REAL32, 0.05),
    "NAV_DLL_ACT": (INT32, 0),
}


class ParamError(ValueError):
    """Unknown parameter, wrong type or a value out of range."""


T = TypeVar("T")


def px4_field(name: str) -> Any:
    """A dataclass field that stands for PX4 parameter ``name``, with its default from DEFAULTS.

    The parameter's default is written once, in :data:`DEFAULTS`; the field names the parameter
    so that :func:`px4_values` can read it from a parameter table.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Cruise:
    ...     cruise_speed_m_s: float = px4_field("MPC_XY_CRUISE")
    >>> Cruise().cruise_speed_m_s
    5.0
    """
    if name not in DEFAULTS:
        raise ParamError(f"unknown parameter {name!r}")
    return field(default=float(DEFAULTS[name][1]), metadata={"px4": name})


def px4_values(cls: type[T], values: Mapping[str, float]) -> dict[str, float]:
    """The keyword arguments of ``cls``'s :func:`px4_field` fields, read from ``values``.

    Examples
    --------
    >>> from onboard_daemon.sim.control import ControlLimits
    >>> values = ParamTable.defaults().values | {"MPC_XY_VEL_MAX": 8.0}
    >>> px4_values(ControlLimits, values)["xy_vel_max_m_s"]
    8.0
    """
    return {f.name: values[f.metadata["px4"]] for f in fields(cls) if "px4" in f.metadata}  # type: ignore[arg-type]


def encode_bytewise(param_type: ParamType, value: float) -> float:
    """The float that carries ``value`` on the wire.

    Examples
    --------
    >>> decode_bytewise(INT32, encode_bytewise(INT32, 3))
    3.0
    """
    if param_type == INT32:
        (f,) = struct.unpack("<f", struct.pack("<i", int(value)))
        return float(f)
    return float(value)


def decode_bytewise(param_type: ParamType, wire: float) -> float:
    """Inverse of :func:`encode_bytewise`."""
    if param_type == INT32:
        (i,) = struct.unpack("<i", struct.pack("<f", wire))
        return float(i)
    return float(wire)


@dataclass
class ParamTable:
    """Current values, in a fixed order (the parameter index)."""

    values: dict[str, float]

    @classmethod
    def defaults(cls) -> ParamTable:
        """All parameters at their PX4 defaults."""
        return cls({name: float(v) for name, (_, v) in DEFAULTS.items()})

    @property
    def names(self) -> list[str]:
        """Parameter names by index."""
        return list(DEFAULTS)

    def type_of(self, name: str) -> ParamType:
        """MAV_PARAM_TYPE of a parameter."""
        if name not in DEFAULTS:
            raise ParamError(f"unknown parameter {name!r}")
        return DEFAULTS[name][0]

    def set(self, name: str, wire_value: float, wire_type: ParamType) -> float:
        """Set from a PARAM_SET; returns the stored value."""
        expected = self.type_of(name)
        if wire_type != expected:
            raise ParamError(f"parameter {name} has type {expected}, PARAM_SET sent {wire_type}")
        value = decode_bytewise(expected, wire_value)
        if not math.isfinite(value):
            raise ParamError(f"parameter {name}={value!r} is not finite")
        self.values[name] = value
        return value

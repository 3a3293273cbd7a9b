"""Small wire bodies the link tests build again and again."""

from __future__ import annotations

import time
from typing import Any

from shared.messages import (
    Event,
    EventLevel,
    Hello,
    LatLon,
    Mission,
    MissionLimits,
    SegmentKind,
    Telemetry,
)


def short_mission(
    version: int = 1,
    mission_id: str = "m-1",
    *,
    altitude_m: float = 20.0,
    limits: MissionLimits | None = None,
    issued_at_s: float | None = None,
    lifetime_s: float = 20.0,
) -> Mission:
    """A one-line mission of 111 m near (52, 5); stamped with a lifetime if ``issued_at_s``."""
    return Mission(
        mission_id=mission_id,
        version=version,
        turning_points=(LatLon(lat=52.0, lon=5.0), LatLon(lat=52.001, lon=5.0)),
        segment_kinds=(SegmentKind.LINE,),
        altitude_m=altitude_m,
        limits=limits or MissionLimits(v_max_m_s=5.0, a_max_m_s2=2.0),
        issued_at_s=issued_at_s,
        expires_at_s=None if issued_at_s is None else issued_at_s + lifetime_s,
    )


def hello_body(
    vehicle_id: str, token: str, held: Mission | None = None, software_version: str = "test"
) -> Hello:
    """The hello of an idle vehicle that holds ``held`` (or no mission)."""
    return Hello(
        vehicle_id=vehicle_id,
        token=token,
        software_version=software_version,
        mission_id=held.mission_id if held else None,
        mission_version=held.version if held else None,
        state="idle",
    )


def telemetry_body(vehicle_id: str, **fields: Any) -> Telemetry:
    """A telemetry frame of a vehicle hovering at (52, 5), 10 m up; ``fields`` override."""
    values: dict[str, Any] = {
        "vehicle_id": vehicle_id,
        "t_s": 1.0e9,
        "lat": 52.0,
        "lon": 5.0,
        "alt_m": 10.0,
        "velocity_ned_m_s": (0.0, 0.0, 0.0),
        "heading_deg": 0.0,
        "mode": "hold",
        "armed": True,
        "in_air": True,
        "phase": "idle",
        **fields,
    }
    return Telemetry.model_validate(values)


def event_body(
    vehicle_id: str,
    code: str,
    text: str,
    level: EventLevel = EventLevel.INFO,
    *,
    t_s: float | None = None,
    mission_id: str | None = None,
) -> Event:
    """An event of a vehicle, stamped now unless ``t_s`` is given."""
    return Event(
        vehicle_id=vehicle_id,
        t_s=time.time() if t_s is None else t_s,
        level=level,
        code=code,
        text=text,
        mission_id=mission_id,
    )

"""Small wire bodies the link tests build again and again."""

from __future__ import annotations

from shared.messages import LatLon, Mission, MissionLimits, SegmentKind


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

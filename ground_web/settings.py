"""Ground station settings: built once in ``serve.main`` (or a test) and passed down.

Every field can be set from the environment with the prefix ``FIELD_GROUND_``, for example
``FIELD_GROUND_DATA_DIR=/var/lib/field`` or
``FIELD_GROUND_VEHICLE_TOKENS='{"uav1": "long-random-secret"}'`` (or the shorter
``FIELD_GROUND_VEHICLE_TOKENS=uav1=long-random-secret,uav2=another-secret``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from ground_web.tiles.grid import template_problem
from shared.messages import StartBehaviour

__all__ = ["GroundSettings"]


class GroundSettings(BaseSettings):
    """Configuration of the ground station service.

    Examples
    --------
    >>> s = GroundSettings(data_dir=Path("/tmp/field-ground"), operator_token="x" * 32)
    >>> s.resend_interval_s
    2.0
    >>> GroundSettings(vehicle_tokens="uav1=" + "t" * 16).vehicle_tokens
    {'uav1': 'tttttttttttttttt'}
    """

    model_config = SettingsConfigDict(env_prefix="FIELD_GROUND_", frozen=True, extra="forbid")

    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=0, le=65535)
    data_dir: Path = Path("./ground-data")
    # Operator token for REST and the UI. If unset, one is generated on the first start, printed
    # once and stored hashed in the database.
    operator_token: str | None = Field(default=None, min_length=16)
    # Vehicle id -> link token. Registered (hashed) at start-up; more can be added over REST.
    vehicle_tokens: Annotated[dict[str, str], NoDecode] = Field(default_factory=dict)
    # Offline maps: the browser loads every tile from the station (/tiles/{z}/{x}/{y}), which
    # answers from an MBTiles file, then its cache, then this upstream XYZ template ({z}, {x},
    # {y} or {-y}, optional {s}). tile_url is the older name of tile_source_url.
    tile_source_url: str | None = None
    tile_url: str | None = None
    tile_source_attribution: str | None = Field(default=None, max_length=300)
    tile_source_max_zoom: int = Field(default=19, ge=0, le=24)
    # Sent to the upstream; its usage policy may ask for contact details in it.
    tile_user_agent: str | None = Field(default=None, min_length=8, max_length=300)
    tile_fetch_timeout_s: float = Field(default=10.0, gt=0, le=120)
    # After the upstream could not be reached, tiles the station lacks fail at once for this long.
    tile_source_retry_s: float = Field(default=30.0, ge=0, le=3600)
    # The tiles in the cache take at most this many MB (10**6 bytes); 0 keeps none.
    tile_cache_max_mb: float = Field(default=500.0, ge=0)
    # An MBTiles file to serve first; without it, one can be uploaded (PUT /api/tiles/mbtiles).
    tile_mbtiles_path: Path | None = None
    tile_mbtiles_max_upload_mb: float = Field(default=2000.0, gt=0)
    # Browser origins besides the station's own address that may open /ws/ui, for example
    # '["https://field.example.org"]' when a reverse proxy serves the UI under another name.
    ui_allowed_origins: Annotated[list[str], NoDecode] = Field(default_factory=list)
    # What the UI preselects for "At start". Waiting for the pilot's takeoff is the safe default
    # for a real vehicle; the demo's simulated vehicle has no pilot and sets arm_and_takeoff.
    default_start_behaviour: StartBehaviour = StartBehaviour.WAIT_FOR_PILOT
    max_upload_bytes: int = Field(default=5 * 2**20, gt=0)
    # How long a REST call waits for the vehicle's ack before answering 504 (the request stays
    # queued until its lifetime ends).
    ack_timeout_s: float = Field(default=10.0, gt=0)
    # Lifetime of a mission version / a command: unacknowledged past it, it is withdrawn, and the
    # vehicle refuses any copy that reaches it later. Keep it short: it is how long after the
    # operator's click the vehicle may still start to act on it.
    mission_ttl_s: float = Field(default=20.0, gt=0, le=600)
    command_ttl_s: float = Field(default=20.0, gt=0, le=600)
    resend_interval_s: float = Field(default=2.0, gt=0)
    hello_timeout_s: float = Field(default=10.0, gt=0)
    ui_queue_frames: int = Field(default=256, ge=1)
    telemetry_flush_interval_s: float = Field(default=1.0, gt=0)
    telemetry_flush_rows: int = Field(default=200, ge=1)
    # Vehicles silent for longer than this are shown as disconnected even if the socket is open.
    link_stale_s: float = Field(default=5.0, gt=0)
    # Planning runs in this many worker processes, each plan within this much CPU time
    # (whole seconds); a plan past it is stopped and refused with 422.
    plan_workers: int = Field(default=2, ge=1, le=16)
    plan_cpu_limit_s: int = Field(default=30, ge=1)
    # Highest altitude above home a plan may fly; plans and missions above it are refused (422).
    ceiling_m: float = Field(default=120.0, gt=0, le=1000)
    # The station's own alerts (see ground_web/alerts.py): a tracking error above this (critical
    # above three times it), a ground speed this far above the mission's limit, a battery below
    # these fractions, an ETA beyond this, a vehicle this far outside its field.
    alert_tracking_error_m: float = Field(default=5.0, gt=0)
    alert_over_speed_margin_m_s: float = Field(default=1.0, ge=0)
    alert_low_battery_fraction: float = Field(default=0.3, ge=0, le=1)
    alert_critical_battery_fraction: float = Field(default=0.15, ge=0, le=1)
    alert_eta_max_s: float = Field(default=12 * 3600.0, gt=0)
    alert_far_from_field_m: float = Field(default=1000.0, gt=0)

    @field_validator("vehicle_tokens", mode="before")
    @classmethod
    def _parse_tokens(cls, value: object) -> object:
        """Accept a JSON object or ``id=token,id=token`` text (as from the environment)."""
        if not isinstance(value, str):
            return value
        text = value.strip()
        if not text:
            return {}
        if text.startswith("{"):
            return json.loads(text)
        pairs = {}
        for item in text.split(","):
            vehicle_id, sep, token = item.strip().partition("=")
            if not sep or not vehicle_id or not token:
                raise ValueError(f"expected id=token, got {item.strip()!r}")
            pairs[vehicle_id] = token
        return pairs

    @field_validator("ui_allowed_origins", mode="before")
    @classmethod
    def _parse_origins(cls, value: object) -> object:
        """Accept a JSON list or comma-separated origins (as from the environment)."""
        if not isinstance(value, str):
            return value
        text = value.strip()
        if text.startswith("["):
            return json.loads(text)
        return [item.strip() for item in text.split(",") if item.strip()]

    @field_validator("tile_source_url", "tile_url", mode="before")
    @classmethod
    def _usable_template(cls, value: object) -> object:
        if isinstance(value, str):
            value = value.strip() or None
            problem = None if value is None else template_problem(value)
            if problem is not None:
                raise ValueError(f"the tile template {problem}")
        return value

    @model_validator(mode="after")
    def _one_tile_source(self) -> GroundSettings:
        both = self.tile_source_url is not None and self.tile_url is not None
        if both and self.tile_source_url != self.tile_url:
            raise ValueError(
                "tile_url is the older name of tile_source_url: set one of them, not both"
            )
        return self

    @field_validator("vehicle_tokens")
    @classmethod
    def _tokens_long_enough(cls, value: dict[str, str]) -> dict[str, str]:
        for vehicle_id, token in value.items():
            if len(token) < 16:
                raise ValueError(f"token of vehicle {vehicle_id!r} is shorter than 16 characters")
        return value

    @property
    def database_path(self) -> Path:
        """Where the SQLite database lives."""
        return self.data_dir / "ground.sqlite3"

    @property
    def tile_upstream(self) -> str | None:
        """The upstream XYZ template, under either of its names."""
        return self.tile_source_url or self.tile_url

    @property
    def tiles_dir(self) -> Path:
        """Where the tile cache and an uploaded MBTiles file live."""
        return self.data_dir / "tiles"

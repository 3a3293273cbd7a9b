"""Ground station settings: built once in ``serve.main`` (or a test) and passed down.

Every field can be set from the environment with the prefix ``FIELD_GROUND_``, for example
``FIELD_GROUND_DATA_DIR=/var/lib/field`` or
``FIELD_GROUND_VEHICLE_TOKENS='{"uav1": "long-random-secret"}'`` (or the shorter
``FIELD_GROUND_VEHICLE_TOKENS=uav1=long-random-secret,uav2=another-secret``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from ground_web.alerts import AlertLimits
from ground_web.energy_plan import FlightEnergy
from ground_web.tiles.grid import template_problem
from shared.energy import EnergyModel
from shared.messages import StartBehaviour

__all__ = ["DEFAULT_ENERGY", "DEFAULT_ENERGY_MARGIN_FRACTION", "GroundSettings"]

DEFAULT_ENERGY = EnergyModel(
    usable_wh=77.0, hover_w=286.4, cruise_w=292.0, cruise_speed_m_s=8.0, reserve_fraction=0.25
)
"""The project simulator's vehicle (``onboard_daemon/sim``, airframe ``light``) as the reference.

* Pack: 5 Ah, 4S. Its open-circuit voltage falls linearly with charge from 4 x 4.2 V to
  4 x 3.5 V, 15.4 V on average: ``usable_wh = 5 Ah x 15.4 V = 77 Wh``. The simulator reports
  the remaining *charge*; with one nominal voltage for both the pack and the powers, a predicted
  fraction ``energy_wh / usable_wh`` is exactly the charge fraction, whatever the voltage.
* Current: ``idle 0.6 A + 18 A x r^1.5`` with ``r`` the thrust over hover thrust. At hover
  ``r = 1``: 18.6 A x 15.4 V = 286.4 W.
* Cruise at 8 m/s (the plans' default ``v_max``): the drag is ``(0.08 /s + 0.015 /m x v) v``
  = 1.6 m/s^2, so ``r = sqrt(1 + (1.6 / 9.80665)^2) = 1.0132``, 0.6 + 18 x 1.0199 = 18.96 A,
  x 15.4 V = 292.0 W.
* Reserve: a quarter of the pack at every landing, five points above the daemon's low-battery
  return (``FIELD_DAEMON_LOW_BATTERY_FRACTION``, 0.2), so that a sortie that drains a little
  faster than predicted still lands before the daemon's low-battery action starts.

Sorties are planned to leave ``DEFAULT_ENERGY_MARGIN_FRACTION`` of the pack on top of the
reserve: the daemon ends a sortie early once the energy left falls to the flight home, the
reserve and its own margin (``FIELD_DAEMON_ENERGY_MARGIN_FRACTION``, 0.02), and the model,
which knows calm air only, predicts less than the simulator draws in wind and for the tracker's
corrections (``benchmarks/energy.py --fly``).
"""
DEFAULT_ENERGY_MARGIN_FRACTION = 0.05
_ALERTS = AlertLimits()
"""The alert thresholds a station has when its settings name none."""


def _json_or_text(value: object, json_start: str, parse: Callable[[str], object]) -> object:
    """Text (as from the environment) as JSON if it starts with ``json_start``, else ``parse``d.

    Examples
    --------
    >>> _json_or_text(" [1] ", "[", _comma_items), _json_or_text("a, b", "[", _comma_items)
    ([1], ['a', 'b'])
    """
    if not isinstance(value, str):
        return value
    text = value.strip()
    if text.startswith(json_start):
        return json.loads(text)
    return parse(text)


def _comma_items(text: str) -> list[str]:
    return [item.strip() for item in text.split(",") if item.strip()]


def _token_pairs(text: str) -> dict[str, str]:
    pairs: dict[str, str] = {}
    if not text:
        return pairs
    for item in text.split(","):
        vehicle_id, sep, token = item.strip().partition("=")
        if not sep or not vehicle_id or not token:
            raise ValueError(f"expected id=token, got {item.strip()!r}")
        pairs[vehicle_id] = token
    return pairs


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
    # these fractions, an ETA beyond this, a vehicle this far outside its field. The defaults
    # are AlertLimits' own.
    alert_tracking_error_m: float = Field(default=_ALERTS.tracking_error_m, gt=0)
    alert_over_speed_margin_m_s: float = Field(default=_ALERTS.over_speed_margin_m_s, ge=0)
    alert_low_battery_fraction: float = Field(default=_ALERTS.low_battery_fraction, ge=0, le=1)
    alert_critical_battery_fraction: float = Field(
        default=_ALERTS.critical_battery_fraction, ge=0, le=1
    )
    alert_eta_max_s: float = Field(default=_ALERTS.eta_max_s, gt=0)
    alert_far_from_field_m: float = Field(default=_ALERTS.far_from_field_m, gt=0)
    # The vehicle's energy model for the plans' battery sorties (DEFAULT_ENERGY says where the
    # defaults come from). Power form: energy_hover_w, and energy_cruise_w at
    # energy_cruise_speed_m_s; or endurance form: energy_hover_endurance_s and
    # energy_cruise_endurance_s (flight times on a full pack), not both. energy_reserve_fraction
    # of the pack is kept at every landing, and sorties are planned to leave
    # energy_margin_fraction more. The take-off climbs at energy_climb_m_s, the landing descends
    # at energy_descent_m_s.
    energy_usable_wh: float = Field(default=DEFAULT_ENERGY.usable_wh, gt=0, le=100_000)
    energy_hover_w: float = Field(default=DEFAULT_ENERGY.hover_w, gt=0, le=1_000_000)
    energy_cruise_w: float = Field(default=DEFAULT_ENERGY.cruise_w, gt=0, le=1_000_000)
    energy_cruise_speed_m_s: float = Field(default=DEFAULT_ENERGY.cruise_speed_m_s, gt=0, le=30)
    energy_hover_endurance_s: float | None = Field(default=None, gt=0)
    energy_cruise_endurance_s: float | None = Field(default=None, gt=0)
    energy_reserve_fraction: float = Field(default=DEFAULT_ENERGY.reserve_fraction, ge=0, lt=1)
    energy_margin_fraction: float = Field(default=DEFAULT_ENERGY_MARGIN_FRACTION, ge=0, lt=1)
    energy_climb_m_s: float = Field(default=1.5, gt=0, le=20)
    energy_descent_m_s: float = Field(default=0.7, gt=0, le=20)

    @field_validator("vehicle_tokens", mode="before")
    @classmethod
    def _parse_tokens(cls, value: object) -> object:
        """Accept a JSON object or ``id=token,id=token`` text (as from the environment)."""
        return _json_or_text(value, "{", _token_pairs)

    @field_validator("ui_allowed_origins", mode="before")
    @classmethod
    def _parse_origins(cls, value: object) -> object:
        """Accept a JSON list or comma-separated origins (as from the environment)."""
        return _json_or_text(value, "[", _comma_items)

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

    @model_validator(mode="after")
    def _one_energy_form(self) -> GroundSettings:
        endurance = {
            name
            for name in ("energy_hover_endurance_s", "energy_cruise_endurance_s")
            if getattr(self, name) is not None
        }
        if len(endurance) == 1:
            (given,) = endurance
            raise ValueError(
                f"{given} is given without its pair: the endurance form of the energy model"
                " needs both energy_hover_endurance_s and energy_cruise_endurance_s"
            )
        power = {"energy_hover_w", "energy_cruise_w"} & self.model_fields_set
        if endurance and power:
            raise ValueError(
                f"give the energy model in one form: {sorted(power)} (power) or"
                f" {sorted(endurance)} (endurance), not both"
            )
        if self.energy_reserve_fraction + self.energy_margin_fraction >= 1.0:
            raise ValueError(
                f"energy_reserve_fraction {self.energy_reserve_fraction:g} and"
                f" energy_margin_fraction {self.energy_margin_fraction:g} leave nothing of the"
                " pack to fly on: together they must stay below 1"
            )
        return self

    @field_validator("vehicle_tokens")
    @classmethod
    def _tokens_long_enough(cls, value: dict[str, str]) -> dict[str, str]:
        for vehicle_id, token in value.items():
            if len(token) < 16:
                raise ValueError(f"token of vehicle {vehicle_id!r} is shorter than 16 characters")
        return value

    def energy_model(self) -> EnergyModel:
        """The vehicle's energy model, from whichever form the settings give.

        Examples
        --------
        >>> GroundSettings().energy_model() == DEFAULT_ENERGY
        True
        >>> s = GroundSettings(energy_hover_endurance_s=1200, energy_cruise_endurance_s=1100)
        >>> round(s.energy_model().hover_w, 1), round(s.energy_model().cruise_w, 1)
        (231.0, 252.0)
        """
        hover_s, cruise_s = self.energy_hover_endurance_s, self.energy_cruise_endurance_s
        if hover_s is not None and cruise_s is not None:
            return EnergyModel.from_endurance(
                usable_wh=self.energy_usable_wh,
                hover_endurance_s=hover_s,
                cruise_endurance_s=cruise_s,
                cruise_speed_m_s=self.energy_cruise_speed_m_s,
                reserve_fraction=self.energy_reserve_fraction,
            )
        return EnergyModel(
            usable_wh=self.energy_usable_wh,
            hover_w=self.energy_hover_w,
            cruise_w=self.energy_cruise_w,
            cruise_speed_m_s=self.energy_cruise_speed_m_s,
            reserve_fraction=self.energy_reserve_fraction,
        )

    def flight_energy(self) -> FlightEnergy:
        """The energy model with the take-off and landing rates, for the planner."""
        return FlightEnergy(
            self.energy_model(),
            climb_m_s=self.energy_climb_m_s,
            descent_m_s=self.energy_descent_m_s,
            margin_fraction=self.energy_margin_fraction,
        )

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

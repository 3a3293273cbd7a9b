"""Daemon configuration: environment variables ``FIELD_DAEMON_*`` over an optional TOML file.

Precedence, highest first: keyword arguments, environment, the TOML file given with
``--config FILE``, the defaults below. Built once in :func:`onboard_daemon.daemon.main` and passed
down; nothing reads the environment at import time.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from pydantic import Field, SecretStr, ValidationError, field_validator, model_validator
from pydantic_settings import (
    BaseSettings,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
    TomlConfigSettingsSource,
)

from onboard_daemon.core.energy_guard import EnergyPolicy
from onboard_daemon.core.safety import LinkLossAction, PlausibilityLimits
from onboard_daemon.core.tracker import TrackerGains, TrackerKind
from shared.messages import EndBehaviour, describe_errors

__all__ = ["DaemonSettings", "EndAction", "LinkLossAction", "SettingsError", "load_settings"]

ENV_PREFIX = "FIELD_DAEMON_"
_GAINS = TrackerGains()


class SettingsError(ValueError):
    """The configuration is unreadable or a value is out of range; the message names it."""


# The settings take the core's and the messages' enums, so that a value means the same
# everywhere: a failsafe end action (low battery) is an end behaviour of a mission.
EndAction = EndBehaviour


class DaemonSettings(BaseSettings):
    """Everything the daemon needs to know before it starts."""

    model_config = SettingsConfigDict(
        env_prefix=ENV_PREFIX, extra="forbid", frozen=True, validate_default=True
    )

    # Links
    vehicle_url: str = Field(
        "udpin://0.0.0.0:14540",
        description="MAVSDK connection URL, e.g. udpin://0.0.0.0:14540 or serial:///dev/serial0:921600",
    )
    ground_url: str = Field("ws://127.0.0.1:8000/ws/vehicle", description="ws:// or wss:// URL")
    ground_ca_file: Path | None = Field(
        None,
        description="PEM CA (or self-signed certificate) the wss:// ground station must present; "
        "only it is trusted. Unset: the system's CAs",
    )
    vehicle_id: str = Field("uav-1", min_length=1, max_length=64)
    vehicle_token: SecretStr = Field(
        SecretStr(""), description="vehicle token the ground station checks"
    )
    connect_timeout_s: float = Field(30.0, gt=0)
    reconnect_initial_s: float = Field(0.5, gt=0)
    reconnect_max_s: float = Field(10.0, gt=0)
    telemetry_rate_hz: float = Field(10.0, gt=0, le=50)
    telemetry_queue_size: int = Field(20, ge=1, le=10_000)

    # Control
    loop_rate_hz: float = Field(50.0, ge=10, le=250)
    position_rate_hz: float = Field(50.0, ge=30, le=250)
    tracker: TrackerKind = TrackerKind.IMPROVED
    thrust_weight: float = Field(1.61, gt=1.0, le=10.0)
    max_acceleration_m_s2: float = Field(
        6.0, gt=0, le=30, description="hard clamp on the commanded horizontal acceleration"
    )
    max_vertical_acceleration_m_s2: float = Field(3.0, gt=0, le=20)
    # The vehicle as the improved tracker models it (deploy/raspberry-pi.md: calibration).
    vehicle_drag_per_s: float = Field(
        0.0,
        ge=0,
        le=5,
        description="linear drag per unit mass (1/s) for the drag feed-forward; 0 leaves all"
        " drag to the disturbance observer",
    )
    vehicle_response_lag_s: float = Field(
        0.1,
        ge=0,
        le=1,
        description="first-order lag (s) of the vehicle's acceleration response to a setpoint",
    )
    # The trackers' feedback gains and the improved tracker's observer (TrackerGains says what
    # the defaults were chosen on); an airframe that responds faster can take stiffer ones.
    tracker_kp_per_s2: float = Field(_GAINS.kp_per_s2, gt=0, le=20)
    tracker_kv_per_s: float = Field(_GAINS.kv_per_s, gt=0, le=20)
    tracker_observer_rad_s: float = Field(_GAINS.observer_rad_s, ge=0, le=20)
    # How fast the improved tracker takes its velocity's slow part from the position (0: off).
    tracker_velocity_blend_rad_s: float = Field(_GAINS.velocity_blend_rad_s, ge=0, le=20)
    tracker_speed_margin_m_s: float = Field(
        0.2,
        ge=0,
        le=1,
        description="the improved tracker's speed cap holds this much under the mission's v_max,"
        " for the error of the speed it reads (the GNSS speed's noise and delay, the estimate's"
        " bias); on PX4 SITL under a v_max of 5, 0.1 and 0.15 let the true speed reach 5.02"
        " and 5.04 m/s in some flights, 0.2 held it at 4.92 at most; 0 caps at v_max itself",
    )
    cruise_margin_m_s: float = Field(
        0.15,
        ge=0,
        le=1,
        description="the path is flown this much under the mission's v_max (at most 3 %"
        " of it; a stop-free path keeps its shape and is flown slower in time) so that the"
        " tracker's overshoot stays under v_max; 0 flies at v_max",
    )

    # Safety
    setpoint_timeout_s: float = Field(0.2, gt=0, le=5)
    telemetry_timeout_s: float = Field(0.3, gt=0, le=5)
    watchdog_period_s: float = Field(0.02, gt=0, le=0.5)
    link_loss_action: LinkLossAction = LinkLossAction.CONTINUE
    link_loss_timeout_s: float = Field(30.0, gt=0)
    low_battery_fraction: float = Field(0.2, ge=0, le=1)
    low_battery_action: EndAction = EndAction.RETURN
    # The energy guard of missions with an energy budget (onboard_daemon/core/energy_guard.py).
    land_speed_m_s: float = Field(
        0.7,
        gt=0,
        le=10,
        description="PX4's landing descent rate (MPC_LAND_SPEED): the energy guard costs the"
        " descent home at it",
    )
    energy_margin_fraction: float = Field(
        0.02,
        ge=0,
        le=0.5,
        description="share of the usable energy kept on top of the flight home and the reserve",
    )
    energy_confirm_s: float = Field(
        2.0, ge=0, le=60, description="how long the energy must stay low before a sortie ends"
    )
    # Photos (onboard_daemon/core/photos.py): the camera triggered at the mission's photo points.
    camera_timeout_s: float = Field(
        2.0,
        gt=0,
        le=60,
        description="a photo not confirmed by the camera's capture report within this long is an"
        " error event, camera.not_answering (once per sortie)",
    )
    camera_trigger_lead_s: float = Field(
        0.0,
        ge=0,
        le=1,
        description="the camera's delay from the trigger to the exposure: photos are triggered"
        " this much earlier, on the vehicle's estimate carried forward at its velocity",
    )
    # Request lifetimes (onboard_daemon.core.freshness): how far the ground station's clock may
    # differ from the vehicle's, and the oldest request acted on whatever its expiry says.
    max_clock_skew_s: float = Field(5.0, ge=0, le=120)
    max_request_age_s: float = Field(300.0, gt=0, le=3600)
    # Plausibility guards (onboard_daemon/core/safety.py): beyond them the vehicle holds.
    ceiling_m: float = Field(
        120.0,
        gt=0,
        le=1000,
        description="highest mission altitude above home: missions above are refused, a measured"
        " height more than guard_ceiling_tolerance_m above it holds",
    )
    guard_ceiling_tolerance_m: float = Field(3.0, gt=0, le=100)
    guard_max_distance_from_field_m: float = Field(
        1000.0,
        gt=0,
        le=100_000,
        description="missions (and resumes) from farther from the field are refused; an estimate"
        " farther in flight holds",
    )
    guard_position_jump_m: float = Field(
        10.0, gt=0, le=10_000, description="position change beyond velocity x time step: a jump"
    )
    guard_velocity_jump_m_s: float = Field(5.0, gt=0, le=100)
    guard_speed_margin_m_s: float = Field(
        3.0, gt=0, le=30, description="measured speed over the mission's v_max by more holds"
    )
    guard_max_tracking_error_m: float = Field(10.0, gt=0, le=1000)

    # Persistence
    state_dir: Path = Path("/var/lib/field-daemon")
    state_save_period_s: float = Field(1.0, gt=0)

    @field_validator("ground_url")
    @classmethod
    def _ground_scheme(cls, value: str) -> str:
        if not value.startswith(("ws://", "wss://")):
            raise ValueError(f"ground_url must start with ws:// or wss://, got {value!r}")
        return value

    @model_validator(mode="after")
    def _ca_needs_wss(self) -> DaemonSettings:
        if self.ground_ca_file is not None:
            if not self.ground_url.startswith("wss://"):
                raise ValueError(
                    f"ground_ca_file is set but ground_url {self.ground_url!r} is not wss://"
                )
            if not self.ground_ca_file.is_file():
                raise ValueError(f"ground_ca_file {str(self.ground_ca_file)!r} is not a file")
        return self

    @field_validator("vehicle_url")
    @classmethod
    def _vehicle_scheme(cls, value: str) -> str:
        schemes = (
            "udpin://",
            "udpout://",
            "udp://",
            "tcpin://",
            "tcpout://",
            "tcp://",
            "serial://",
        )
        if not value.startswith(schemes):
            raise ValueError(f"vehicle_url must start with one of {schemes}, got {value!r}")
        return value

    @model_validator(mode="after")
    def _consistent(self) -> DaemonSettings:
        if self.reconnect_max_s < self.reconnect_initial_s:
            raise ValueError(
                f"reconnect_max_s ({self.reconnect_max_s}) is below "
                f"reconnect_initial_s ({self.reconnect_initial_s})"
            )
        if self.watchdog_period_s >= self.setpoint_timeout_s:
            raise ValueError(
                f"watchdog_period_s ({self.watchdog_period_s}) must be shorter than "
                f"setpoint_timeout_s ({self.setpoint_timeout_s})"
            )
        return self

    @property
    def loop_period_s(self) -> float:
        return 1.0 / self.loop_rate_hz

    def energy_policy(self) -> EnergyPolicy:
        """The energy guard's policy for the executor."""
        return EnergyPolicy(
            descent_m_s=self.land_speed_m_s,
            margin_fraction=self.energy_margin_fraction,
            confirm_s=self.energy_confirm_s,
        )

    def plausibility_limits(self) -> PlausibilityLimits:
        """The executor's plausibility guards from these settings.

        Examples
        --------
        >>> load_settings(ceiling_m=60.0, state_dir="/tmp/x").plausibility_limits().ceiling_m
        60.0
        """
        return PlausibilityLimits(
            position_jump_m=self.guard_position_jump_m,
            velocity_jump_m_s=self.guard_velocity_jump_m_s,
            max_distance_from_field_m=self.guard_max_distance_from_field_m,
            speed_margin_m_s=self.guard_speed_margin_m_s,
            max_tracking_error_m=self.guard_max_tracking_error_m,
            ceiling_m=self.ceiling_m,
            ceiling_tolerance_m=self.guard_ceiling_tolerance_m,
        )


def _describe(error: ValidationError, origin: str) -> str:
    errors = error.errors()
    parts = describe_errors(
        errors, lambda loc: ".".join(loc) or "settings", plain_types=(), limit=len(errors)
    )
    return f"invalid daemon settings from {origin}: " + "; ".join(parts)


def load_settings(config_file: Path | None = None, **overrides: Any) -> DaemonSettings:
    """Build the settings from keyword overrides, ``FIELD_DAEMON_*`` variables and a TOML file.

    Raises
    ------
    SettingsError
        The file is missing or not TOML, or a value is invalid (the message names the field).

    Examples
    --------
    >>> load_settings(vehicle_id="uav-7", state_dir="/tmp/x").vehicle_id
    'uav-7'
    """
    origin = "the environment"
    cls: type[DaemonSettings] = DaemonSettings
    if config_file is not None:
        path = Path(config_file)
        try:
            tomllib.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise SettingsError(f"cannot read config file {path}: {exc.strerror}") from exc
        except tomllib.TOMLDecodeError as exc:
            raise SettingsError(f"config file {path} is not valid TOML: {exc}") from exc
        origin = f"the environment and {path}"

        class _WithFile(DaemonSettings):
            @classmethod
            def settings_customise_sources(
                cls,
                settings_cls: type[BaseSettings],
                init_settings: PydanticBaseSettingsSource,
                env_settings: PydanticBaseSettingsSource,
                dotenv_settings: PydanticBaseSettingsSource,
                file_secret_settings: PydanticBaseSettingsSource,
            ) -> tuple[PydanticBaseSettingsSource, ...]:
                toml = TomlConfigSettingsSource(settings_cls, toml_file=path)
                return (init_settings, env_settings, toml)

        cls = _WithFile
    try:
        return cls(**overrides)
    except ValidationError as exc:
        raise SettingsError(_describe(exc, origin)) from exc

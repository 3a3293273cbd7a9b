"""The simulated MAVLink camera (Camera Protocol v2): discovery, settings, single captures.

A separate component of the vehicle's system (``MAV_COMP_ID_CAMERA`` = 100), as a camera on
the companion computer is: its own ``HEARTBEAT`` (``MAV_TYPE_CAMERA``) at 1 Hz, and answers to
the commands addressed to it. It reports each image with the vehicle's true position and
attitude at the step the command is applied, so geotags can be checked against ground truth.

What MAVSDK's Camera plugin (``camera_impl.cpp``) does with it: a heartbeat from a new
component makes it a potential camera and MAVSDK requests ``CAMERA_INFORMATION``
(``MAV_CMD_REQUEST_MESSAGE``); the camera is listed once that arrives. Every 5 s it requests
``CAMERA_CAPTURE_STATUS``, ``STORAGE_INFORMATION``, ``CAMERA_SETTINGS`` and
``VIDEO_STREAM_STATUS``, every 20 s ``VIDEO_STREAM_INFORMATION``. ``take_photo`` is
``MAV_CMD_IMAGE_START_CAPTURE`` (param3 = 1 image); the command succeeds with its ack and the
photo arrives as ``CAMERA_IMAGE_CAPTURED``, which MAVSDK passes on only if its ``image_index``
is above the last one it saw (a gap makes it request the missing indices again).

No I/O and no clock: the owner passes the truth and the time, and moves the bytes.
"""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from onboard_daemon.sim.physics import Vec3
from onboard_daemon.sim.telemetry import quaternion
from shared.camera import Camera
from shared.geo import LocalFrame

__all__ = [
    "CAMERA_COMPONENT_ID",
    "CameraReplies",
    "CaptureTruth",
    "SimCamera",
    "image_captured",
]

Message = Any  # a pymavlink MAVLink_message

CAMERA_COMPONENT_ID = mavlink.MAV_COMP_ID_CAMERA
HEARTBEAT_INTERVAL_S = 1.0
STORAGE_TOTAL_MIB = 64.0 * 1024.0  # a 64 GB card
IMAGE_SIZE_MIB = 8.0  # one JPEG, for the storage figures
_FIRMWARE_VERSION = (0 << 24) | (1 << 16)  # v0.1.0: major << 24 | minor << 16 | patch << 8

# Messages the camera answers MAV_CMD_REQUEST_MESSAGE for; the legacy request commands that
# older ground stations send for the same messages.
_CAMERA_MESSAGES = frozenset(
    {
        mavlink.MAVLINK_MSG_ID_CAMERA_INFORMATION,
        mavlink.MAVLINK_MSG_ID_CAMERA_SETTINGS,
        mavlink.MAVLINK_MSG_ID_STORAGE_INFORMATION,
        mavlink.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS,
        mavlink.MAVLINK_MSG_ID_CAMERA_IMAGE_CAPTURED,
    }
)
_LEGACY_REQUESTS = {
    mavlink.MAV_CMD_REQUEST_CAMERA_INFORMATION: mavlink.MAVLINK_MSG_ID_CAMERA_INFORMATION,
    mavlink.MAV_CMD_REQUEST_CAMERA_SETTINGS: mavlink.MAVLINK_MSG_ID_CAMERA_SETTINGS,
    mavlink.MAV_CMD_REQUEST_STORAGE_INFORMATION: mavlink.MAVLINK_MSG_ID_STORAGE_INFORMATION,
    mavlink.MAV_CMD_REQUEST_CAMERA_CAPTURE_STATUS: mavlink.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS,
}
_CAMERA_COMMANDS = frozenset(
    {
        *_LEGACY_REQUESTS,
        mavlink.MAV_CMD_IMAGE_START_CAPTURE,
        mavlink.MAV_CMD_IMAGE_STOP_CAPTURE,
        mavlink.MAV_CMD_SET_CAMERA_MODE,
    }
)


def _whole(param: float, default: int = -1) -> int:
    """A command's float parameter as an integer; unused ones are NaN (MAVSDK sends those)."""
    return int(param) if math.isfinite(param) else default


@dataclass(frozen=True, slots=True)
class CaptureTruth:
    """Where the vehicle truly is when the shutter fires (``t_s`` is simulation time)."""

    t_s: float
    position_ned_m: Vec3
    attitude_rad: Vec3


@dataclass(frozen=True, slots=True)
class CameraReplies:
    """What one incoming message makes the camera send.

    ``replies`` go back to the sender's link (acks and requested messages); ``broadcast`` goes
    to every link (a capture is news for every ground station, as PX4 streams it).
    """

    replies: tuple[Message, ...] = ()
    broadcast: tuple[Message, ...] = ()


def image_captured(
    mav: Any,
    frame: LocalFrame,
    truth: CaptureTruth,
    index: int,
    *,
    utc_origin_us: int,
    file_url: str = "",
) -> Message:
    """``CAMERA_IMAGE_CAPTURED`` for image ``index`` taken at ``truth``.

    Latitude and longitude in 1e-7 degrees, ``alt`` above mean sea level and ``relative_alt``
    above home in millimetres, ``q`` the attitude (w, x, y, z) from NED to the body frame (the
    camera is fixed to the airframe), ``time_utc`` = ``utc_origin_us`` + simulation time.

    Examples
    --------
    >>> from shared.geo import GeoPoint
    >>> mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=CAMERA_COMPONENT_ID)
    >>> frame = LocalFrame(GeoPoint(47.397742, 8.545594, 488.0))
    >>> truth = CaptureTruth(12.5, (10.0, 0.0, -20.0), (0.0, 0.0, 0.0))
    >>> m = image_captured(mav, frame, truth, 0, utc_origin_us=1_700_000_000_000_000)
    >>> m.lat, m.lon, m.alt, m.relative_alt  # 10 m north is 0.0000899 degrees of latitude
    (473978319, 85455940, 508000, 20000)
    >>> m.image_index, m.capture_result, m.time_utc - 1_700_000_000_000_000, list(m.q)
    (0, 1, 12500000, [1.0, 0.0, 0.0, 0.0])
    """
    geo = frame.point_from_ned(*truth.position_ned_m)
    return mav.camera_image_captured_encode(
        round(truth.t_s * 1000.0) & 0xFFFFFFFF,
        utc_origin_us + round(truth.t_s * 1e6),
        0,  # camera_id: deprecated; 0 for a camera with its own component id
        round(geo.lat_deg * 1e7),
        round(geo.lon_deg * 1e7),
        round(geo.alt_m * 1000.0),
        round(-truth.position_ned_m[2] * 1000.0),
        list(quaternion(*truth.attitude_rad)),
        index,
        1,
        file_url.encode()[:205],
    )


@dataclass(eq=False)
class SimCamera:
    """A camera component on a MAVLink link (see the module docstring).

    :meth:`step` returns the heartbeat when due; :meth:`handle` takes one decoded message
    with the truth at that moment and whether the camera answers captures (the ``camera``
    control operation), and returns what to send.
    """

    spec: Camera
    frame: LocalFrame
    _: KW_ONLY
    system_id: int = 1
    component_id: int = CAMERA_COMPONENT_ID
    utc_origin_us: int = 0
    mav: mavlink.MAVLink = field(init=False, repr=False)
    captures: list[Message] = field(init=False, repr=False, default_factory=list)
    _next_heartbeat_s: float = field(init=False, repr=False, default=0.0)
    _last_capture_t_s: float | None = field(init=False, repr=False, default=None)

    def __post_init__(self) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=self.system_id, srcComponent=self.component_id)

    # ------------------------------------------------------------------ streams
    def step(self, t_s: float) -> list[Message]:
        """The messages due at ``t_s`` (a heartbeat every second)."""
        if t_s + 1e-9 < self._next_heartbeat_s:
            return []
        self._next_heartbeat_s = max(self._next_heartbeat_s + HEARTBEAT_INTERVAL_S, t_s)
        return [
            self.mav.heartbeat_encode(
                mavlink.MAV_TYPE_CAMERA,
                mavlink.MAV_AUTOPILOT_INVALID,  # not a flight controller
                0,
                0,
                mavlink.MAV_STATE_ACTIVE,
            )
        ]

    # ------------------------------------------------------------------ incoming
    def handle(self, msg: Message, truth: CaptureTruth, *, answering: bool = True) -> CameraReplies:
        """Answer one message if it is a command for this camera; ignore everything else."""
        if msg.get_type() not in ("COMMAND_LONG", "COMMAND_INT"):
            return CameraReplies()
        if msg.target_system not in (0, self.system_id) or not self._addressed(msg):
            return CameraReplies()
        cmd = int(msg.command)
        if cmd == mavlink.MAV_CMD_IMAGE_START_CAPTURE:
            return self._start_capture(msg, truth) if answering else CameraReplies()
        if cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            return self._request(msg, _whole(msg.param1), _whole(msg.param2), truth.t_s)
        if cmd in _LEGACY_REQUESTS:
            return self._request(msg, _LEGACY_REQUESTS[cmd], 0, truth.t_s)
        if cmd == mavlink.MAV_CMD_IMAGE_STOP_CAPTURE:
            return CameraReplies((self._ack(msg, mavlink.MAV_RESULT_ACCEPTED),))
        if cmd == mavlink.MAV_CMD_SET_CAMERA_MODE:
            ok = _whole(msg.param2) == mavlink.CAMERA_MODE_IMAGE  # a photo camera: no video mode
            result = mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_UNSUPPORTED
            return CameraReplies((self._ack(msg, result),))
        return CameraReplies((self._ack(msg, mavlink.MAV_RESULT_UNSUPPORTED),))

    def _addressed(self, msg: Message) -> bool:
        """Commands to this component; broadcasts only when they are about cameras, so the
        camera never answers for the autopilot (which PX4 does not either)."""
        target = int(msg.target_component)
        if target == self.component_id:
            return True
        if target != 0:
            return False
        cmd = int(msg.command)
        if cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            return _whole(msg.param1) in _CAMERA_MESSAGES
        return cmd in _CAMERA_COMMANDS

    def _ack(self, msg: Message, result: int) -> Message:
        return self.mav.command_ack_encode(
            msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )

    def _start_capture(self, msg: Message, truth: CaptureTruth) -> CameraReplies:
        # param2 interval, param3 count: only single shots (count 1), what take_photo sends;
        # an interval series (start_photo_interval) is not simulated.
        if _whole(msg.param3) != 1:
            return CameraReplies((self._ack(msg, mavlink.MAV_RESULT_UNSUPPORTED),))
        busy_s = self.spec.min_trigger_interval_s
        last = self._last_capture_t_s
        if busy_s is not None and last is not None and truth.t_s - last < busy_s - 1e-9:
            # Still storing the previous image, as a camera at its shortest interval is.
            return CameraReplies((self._ack(msg, mavlink.MAV_RESULT_TEMPORARILY_REJECTED),))
        index = len(self.captures)
        captured = image_captured(
            self.mav,
            self.frame,
            truth,
            index,
            utc_origin_us=self.utc_origin_us,
            file_url=f"file:///sim/DCIM/IMG_{index:05d}.JPG",
        )
        self.captures.append(captured)
        self._last_capture_t_s = truth.t_s
        # The ack first, then the image: MAVSDK's camera server orders them so.
        ack = self._ack(msg, mavlink.MAV_RESULT_ACCEPTED)
        return CameraReplies((ack,), (captured, self._capture_status(truth.t_s)))

    def _request(self, msg: Message, msg_id: int, param2: int, t_s: float) -> CameraReplies:
        reply = self._build(msg_id, param2, t_s)
        if reply is None:
            unknown = msg_id not in _CAMERA_MESSAGES
            result = mavlink.MAV_RESULT_UNSUPPORTED if unknown else mavlink.MAV_RESULT_DENIED
            return CameraReplies((self._ack(msg, result),))
        # The ack comes first, then the message, as PX4 and MAVSDK's camera server send them.
        return CameraReplies((self._ack(msg, mavlink.MAV_RESULT_ACCEPTED), reply))

    # ------------------------------------------------------------------ messages
    def _build(self, msg_id: int, param2: int, t_s: float) -> Message | None:
        boot_ms = round(t_s * 1000.0) & 0xFFFFFFFF
        if msg_id == mavlink.MAVLINK_MSG_ID_CAMERA_INFORMATION:
            return self._information(boot_ms)
        if msg_id == mavlink.MAVLINK_MSG_ID_CAMERA_SETTINGS:
            # Image mode; zoom and focus NaN: the camera has neither.
            nan = float("nan")
            return self.mav.camera_settings_encode(boot_ms, mavlink.CAMERA_MODE_IMAGE, nan, nan)
        if msg_id == mavlink.MAVLINK_MSG_ID_STORAGE_INFORMATION:
            used = len(self.captures) * IMAGE_SIZE_MIB
            return self.mav.storage_information_encode(
                boot_ms,
                1,
                1,
                mavlink.STORAGE_STATUS_READY,
                STORAGE_TOTAL_MIB,
                used,
                STORAGE_TOTAL_MIB - used,
                90.0,
                60.0,
                mavlink.STORAGE_TYPE_SD,
                b"sim",
                mavlink.STORAGE_USAGE_FLAG_SET | mavlink.STORAGE_USAGE_FLAG_PHOTO,
            )
        if msg_id == mavlink.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS:
            return self._capture_status(t_s)
        if msg_id == mavlink.MAVLINK_MSG_ID_CAMERA_IMAGE_CAPTURED:
            # param2 is the index MAVSDK asks for again when it missed one.
            return self.captures[param2] if 0 <= param2 < len(self.captures) else None
        return None

    def _information(self, boot_ms: int) -> Message:
        spec = self.spec
        return self.mav.camera_information_encode(
            boot_ms,
            list(b"onboard_daemon.sim".ljust(32, b"\0")),
            list(spec.name.encode()[:32].ljust(32, b"\0")),
            _FIRMWARE_VERSION,
            spec.focal_length_mm,
            spec.sensor_width_mm,
            spec.sensor_height_mm,
            spec.image_width_px,
            spec.image_height_px,
            0,
            mavlink.CAMERA_CAP_FLAGS_CAPTURE_IMAGE,
            0,
            b"",  # no camera definition file: MAVSDK then lists the camera without settings
        )

    def _capture_status(self, t_s: float) -> Message:
        used = len(self.captures) * IMAGE_SIZE_MIB
        return self.mav.camera_capture_status_encode(
            round(t_s * 1000.0) & 0xFFFFFFFF,
            0,  # image_status: idle (a single shot is done when it is reported)
            0,  # video_status: idle
            0.0,
            0,
            STORAGE_TOTAL_MIB - used,
            len(self.captures),
        )

    def status(self, t_s: float, *, answering: bool) -> dict[str, Any]:
        """Plain-JSON state for the control endpoint's reply."""
        return {
            "component_id": self.component_id,
            "model": self.spec.name,
            "answer": answering,
            "images": len(self.captures),
            "time_utc_us": self.utc_origin_us + round(t_s * 1e6),
        }

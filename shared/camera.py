"""Survey cameras: from a camera, a height and the overlaps to line spacing and trigger distance.

A nadir camera at height ``h`` above flat ground sees a footprint of
``image_px * gsd`` per axis, with the ground sampling distance ``gsd = h * sensor_mm /
(focal_mm * image_px)``. Survey planners (QGroundControl's Survey, Mission Planner's grid) then
space the lines at the footprint across the line times ``1 - side_overlap`` and trigger every
footprint along the line times ``1 - front_overlap``. *Landscape* mounts the image's width across
the flight line, *portrait* along it.

Two limits cap the speed along the line: motion blur (the ground moves ``v * exposure`` during the
exposure; kept under half a pixel) and the camera's shortest interval between two captures (one
trigger distance per interval at the most).

Examples
--------
>>> p4 = PRESETS["dji-phantom-4-rtk"]
>>> s = survey(p4, altitude_m=100.0, front_overlap=0.8, side_overlap=0.7)
>>> round(s.gsd_m * 100, 2), round(s.line_spacing_m, 1), round(s.trigger_distance_m, 1)
(2.74, 45.0, 20.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from shared.checks import check_number

__all__ = [
    "BLUR_LIMIT_PX",
    "PRESETS",
    "Camera",
    "Orientation",
    "Survey",
    "altitude_for_gsd_m",
    "gsd_m",
    "survey",
]

BLUR_LIMIT_PX = 0.5
"""Largest ground motion during one exposure, in pixels, that the speed cap allows."""


class Orientation(StrEnum):
    """How the camera is mounted relative to the flight line."""

    LANDSCAPE = "landscape"
    PORTRAIT = "portrait"


def _positive(owner: str, **values: float) -> None:
    for name, value in values.items():
        check_number(name, value, positive=True, where=f"{owner}: ")


@dataclass(frozen=True, slots=True)
class Camera:
    """A camera's geometry and timing, as its data sheet gives them.

    ``min_trigger_interval_s``: the shortest time between two captures (None: not limited).
    ``exposure_s``: the exposure time the crew flies with (None: unknown, no blur limit).
    """

    name: str
    sensor_width_mm: float
    sensor_height_mm: float
    image_width_px: int
    image_height_px: int
    focal_length_mm: float
    orientation: Orientation = Orientation.LANDSCAPE
    min_trigger_interval_s: float | None = None
    exposure_s: float | None = None

    def __post_init__(self) -> None:
        where = f"camera {self.name!r}"
        if not self.name.strip():
            raise ValueError("camera: the name is empty")
        _positive(
            where,
            sensor_width_mm=self.sensor_width_mm,
            sensor_height_mm=self.sensor_height_mm,
            image_width_px=self.image_width_px,
            image_height_px=self.image_height_px,
            focal_length_mm=self.focal_length_mm,
        )
        for name in ("image_width_px", "image_height_px"):
            if not isinstance(getattr(self, name), int):
                raise ValueError(f"{where}: {name} must be a whole number of pixels")
        if self.min_trigger_interval_s is not None:
            _positive(where, min_trigger_interval_s=self.min_trigger_interval_s)
        if self.exposure_s is not None:
            _positive(where, exposure_s=self.exposure_s)

    def pixel_pitch_mm(self) -> float:
        """The larger of the two pixel sizes on the sensor (pixels are square on survey cameras;
        if not, the coarser axis sets the ground resolution)."""
        return max(
            self.sensor_width_mm / self.image_width_px,
            self.sensor_height_mm / self.image_height_px,
        )


def gsd_m(camera: Camera, altitude_m: float) -> float:
    """Ground sampling distance (metres per pixel) at a height above flat ground.

    Examples
    --------
    >>> round(gsd_m(PRESETS["micasense-rededge-mx"], 120.0) * 100, 2)  # data sheet: 8 cm
    8.33
    """
    _positive("gsd", altitude_m=altitude_m)
    return altitude_m * camera.pixel_pitch_mm() / camera.focal_length_mm


def altitude_for_gsd_m(camera: Camera, gsd_target_m: float) -> float:
    """The height above ground that gives a ground sampling distance.

    Examples
    --------
    >>> round(altitude_for_gsd_m(PRESETS["dji-phantom-4-rtk"], 0.02), 1)  # 2 cm/px
    73.0
    """
    _positive("gsd", gsd_m=gsd_target_m)
    return gsd_target_m * camera.focal_length_mm / camera.pixel_pitch_mm()


@dataclass(frozen=True, slots=True)
class Survey:
    """What a camera, a height and two overlaps give a coverage plan."""

    altitude_m: float
    gsd_m: float
    footprint_across_m: float
    footprint_along_m: float
    line_spacing_m: float
    trigger_distance_m: float
    v_max_m_s: float
    """The speed cap from motion blur and the trigger interval (``inf``: neither applies)."""


def survey(
    camera: Camera,
    altitude_m: float,
    front_overlap: float,
    side_overlap: float,
    exposure_s: float | None = None,
) -> Survey:
    """Line spacing, trigger distance and speed cap for a camera at a height.

    ``exposure_s`` overrides the camera's own. Overlaps are fractions in [0, 1).

    Examples
    --------
    >>> p1 = PRESETS["dji-zenmuse-p1-35mm"]
    >>> s = survey(p1, altitude_m=80.0, front_overlap=0.75, side_overlap=0.65, exposure_s=1 / 1000)
    >>> round(s.gsd_m * 100, 2), round(s.footprint_across_m, 1), round(s.footprint_along_m, 1)
    (1.0, 82.1, 54.9)
    >>> round(s.line_spacing_m, 1), round(s.trigger_distance_m, 1), round(s.v_max_m_s, 1)
    (28.7, 13.7, 5.0)
    """
    for name, value in (("front_overlap", front_overlap), ("side_overlap", side_overlap)):
        if not (isinstance(value, int | float) and 0.0 <= value < 1.0):
            raise ValueError(f"survey: {name} must be a fraction in [0, 1), got {value!r}")
    gsd = gsd_m(camera, altitude_m)
    scale = altitude_m / camera.focal_length_mm  # similar triangles: sensor mm to ground m
    width_m, height_m = camera.sensor_width_mm * scale, camera.sensor_height_mm * scale
    if camera.orientation is Orientation.LANDSCAPE:
        across_m, along_m = width_m, height_m
    else:
        across_m, along_m = height_m, width_m
    trigger_m = along_m * (1.0 - front_overlap)
    exposure = camera.exposure_s if exposure_s is None else exposure_s
    caps = [math.inf]
    if exposure is not None:
        _positive("survey", exposure_s=exposure)
        caps.append(BLUR_LIMIT_PX * gsd / exposure)
    if camera.min_trigger_interval_s is not None:
        caps.append(trigger_m / camera.min_trigger_interval_s)
    return Survey(
        altitude_m=altitude_m,
        gsd_m=gsd,
        footprint_across_m=across_m,
        footprint_along_m=along_m,
        line_spacing_m=across_m * (1.0 - side_overlap),
        trigger_distance_m=trigger_m,
        v_max_m_s=min(caps),
    )


# Data-sheet figures of common survey cameras (the manufacturers' published specifications).
PRESETS: dict[str, Camera] = {
    camera.name: camera
    for camera in (
        # DJI Phantom 4 RTK: 1" CMOS, 8.8 mm lens (24 mm equivalent); DJI gives GSD = H / 36.5 cm.
        Camera("dji-phantom-4-rtk", 13.2, 8.8, 5472, 3648, 8.8, min_trigger_interval_s=2.0),
        # DJI Mavic 3 Enterprise wide camera: 4/3 CMOS, 12.29 mm (24 mm equivalent).
        Camera("dji-mavic-3e", 17.3, 13.0, 5280, 3956, 12.29, min_trigger_interval_s=0.7),
        # DJI Zenmuse P1 with the DL 35 mm lens: full frame, 0.7 s shortest interval.
        Camera("dji-zenmuse-p1-35mm", 35.9, 24.0, 8192, 5460, 35.0, min_trigger_interval_s=0.7),
        # Sony a6000 (ILCE-6000) with a 16 mm lens, QGroundControl's preset.
        Camera("sony-a6000-16mm", 23.5, 15.6, 6000, 4000, 16.0),
        # MicaSense RedEdge-MX multispectral: one capture a second; 8 cm/px at 120 m.
        Camera("micasense-rededge-mx", 4.8, 3.6, 1280, 960, 5.4, min_trigger_interval_s=1.0),
    )
}

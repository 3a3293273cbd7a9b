"""``python -m ground_web plan FENCE_FILE --width-m 4 ...``: plan a coverage path for a fence file.

Prints a short summary, or with ``--json`` one JSON object (turning points in flight order,
segments, metrics, direction). With ``--camera`` the camera's survey sets the working width (and
caps the speed), and the plan lists the photos' trigger points (``camera`` in the JSON). Exit
status: 0 planned, 1 the fence or the parameters cannot be planned (one line on stderr, no
traceback), 2 bad usage.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, get_args

from ground_web.camera_plan import CameraRequest, find_camera
from ground_web.coverage import CoverageError, CoverageMode
from ground_web.fences import Fence, FenceError, FenceLimits, load_fence
from ground_web.planning import (
    DEFAULT_A_MAX_M_S2,
    DEFAULT_FLIGHT_STYLE,
    DEFAULT_V_MAX_M_S,
    GeoPlan,
    PlanRequest,
    flight_warnings,
    plan_camera_fence,
    plan_fence,
)
from shared.camera import PRESETS
from shared.geo import GeoError, GeoPoint
from shared.messages import FlightStyle

__all__ = ["build_parser", "main", "summary_lines"]


def _pair(text: str) -> tuple[float, float]:
    parts = text.replace(" ", "").split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected two numbers 'A,B', got {text!r}")
    try:
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two numbers 'A,B', got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return a, b


def build_parser() -> argparse.ArgumentParser:
    """The ``plan`` argument parser."""
    parser = argparse.ArgumentParser(
        prog="python -m ground_web plan",
        description="Plan a complete-coverage path over a field boundary file "
        "(GeoJSON, KML/KMZ, CSV, QGC .plan, ISOXML, GML, WKT).",
    )
    parser.add_argument("fence_file", type=Path, help="field boundary file")
    parser.add_argument(
        "--width-m", type=float, help="working width d_r, metres (or let --camera set it)"
    )
    way = parser.add_mutually_exclusive_group()
    way.add_argument(
        "--bearing-deg", type=float, help="line direction, degrees clockwise from north"
    )
    way.add_argument(
        "--direction",
        type=_pair,
        metavar="X,Y",
        help="line direction as the vector w (east, north)",
    )
    way.add_argument(
        "--auto", action="store_true", help="direction with the least flight time (the default)"
    )
    parser.add_argument("--start", type=_pair, metavar="LAT,LON", help="UAV position")
    parser.add_argument(
        "--margin-m", type=float, default=0.0, help="clearance from fence and holes"
    )
    parser.add_argument("--mode", choices=get_args(CoverageMode), default="default")
    parser.add_argument(
        "--flight",
        choices=[style.value for style in FlightStyle],
        default=DEFAULT_FLIGHT_STYLE.value,
        help="stop-free (default): each line at cruise speed, turns at speed beyond the line"
        " ends; rest-to-rest: stop at every turning point (the paper's)",
    )
    parser.add_argument(
        "--turn-margin-m",
        type=float,
        default=0.0,
        metavar="M",
        help="stop-free: how far beyond the fence the turns may reach, holes excluded (default 0)",
    )
    parser.add_argument(
        "--headland-passes",
        type=int,
        default=0,
        metavar="N",
        help="laps along the fence and around holes, flown before the lines (default 0)",
    )
    parser.add_argument(
        "--v-max", type=float, default=DEFAULT_V_MAX_M_S, help="m/s, for the flight time"
    )
    parser.add_argument(
        "--a-max", type=float, default=DEFAULT_A_MAX_M_S2, help="m/s^2, for the flight time"
    )
    parser.add_argument(
        "--feature", help="which polygon of a file holding several (name or #index)"
    )
    parser.add_argument(
        "--simplify-m", type=float, default=0.0, help="drop near-collinear fence vertices (metres)"
    )
    parser.add_argument("--json", action="store_true", help="print the plan as one JSON object")
    camera = parser.add_argument_group(
        "camera", "plan from a survey camera instead of a working width"
    )
    camera.add_argument(
        "--camera",
        metavar="NAME|FILE",
        help="a preset (" + ", ".join(sorted(PRESETS)) + ") or a JSON file describing one",
    )
    height = camera.add_mutually_exclusive_group()
    height.add_argument("--gsd-cm", type=float, help="ground sampling distance to fly at, cm/px")
    height.add_argument("--altitude-m", type=float, help="height above ground to fly at")
    camera.add_argument(
        "--front-overlap", type=float, default=0.75, help="fraction, along the line (0.75)"
    )
    camera.add_argument(
        "--side-overlap", type=float, default=0.65, help="fraction, between lines (0.65)"
    )
    camera.add_argument("--exposure-s", type=float, help="exposure time, for the blur speed cap")
    return parser


def _camera_request(args: argparse.Namespace) -> CameraRequest:
    """The camera request of the arguments; ``ValueError`` with what is wrong."""
    spec: str = args.camera
    if not spec.strip().startswith("{") and spec not in PRESETS and Path(spec).suffix == ".json":
        try:
            spec = Path(spec).read_text(encoding="utf-8")
        except OSError as exc:
            raise ValueError(f"cannot read camera file {args.camera}: {exc.strerror}") from None
    return CameraRequest(
        find_camera(spec, where=f"--camera {args.camera}"),
        altitude_m=args.altitude_m,
        gsd_m=None if args.gsd_cm is None else args.gsd_cm / 100.0,
        front_overlap=args.front_overlap,
        side_overlap=args.side_overlap,
        exposure_s=args.exposure_s,
    )


def _minutes(seconds: float) -> str:
    whole = round(seconds)
    return f"{whole // 60} min {whole % 60:02d} s"


def summary_lines(fence: Fence, plan: GeoPlan, camera: dict[str, Any] | None = None) -> list[str]:
    """Human-readable summary of a plan (and of its photos, with ``camera``)."""
    m = plan.plan.metrics
    name = fence.name or "(unnamed)"
    lines = [
        f"fence      {name} ({fence.source_format}), {m.area_ha:.2f} ha, "
        f"{fence.vertex_count()} vertices, {len(fence.holes)} holes",
        f"direction  bearing {plan.plan.direction_bearing_deg:.1f} deg, "
        f"line spacing {plan.plan.spacing_m:.2f} m",
        f"path       {m.lines} lines ({m.line_length_m:.0f} m), "
        f"{m.segments - m.lines} connections ({m.connection_length_m:.0f} m), "
        f"{len(plan.turning_points)} turning points",
        f"coverage   {100 * m.coverage_fraction:.1f} % (d x d footprint), "
        f"{100 * m.coverage_fraction_swath:.1f} % (flat-ended swath)",
    ]
    figures = plan.to_json_dict()["metrics"]
    time_s, rate = figures["flight_time_s"], figures["rate_ha_h"]
    if time_s is not None and rate is not None:
        lines.append(f"time       {_minutes(time_s)} ({time_s:.1f} s), {rate:.2f} ha/h")
    if plan.flight is not None:
        turns = plan.flight.style.value
        if plan.flight.style is FlightStyle.STOP_FREE:
            turns += f", turns inside the fence + {plan.flight.turn_margin_m:g} m"
            if plan.flight.slowed_points:
                turns += f" ({plan.flight.slowed_points} line ends slowed to fit)"
        lines.append(
            f"flight     {turns}; {100 * plan.flight.cruise_fraction:.0f} % of the lines at"
            " cruise speed"
        )
    first = plan.turning_points[0]
    lines.append(f"start      {first.lat_deg:.7f}, {first.lon_deg:.7f}")
    if camera is not None:
        lines += [
            f"camera     {camera['camera']['name']} at {camera['altitude_m']:.1f} m: "
            f"{camera['gsd_cm']:.2f} cm/px, footprint {camera['footprint_across_m']:.1f} x "
            f"{camera['footprint_along_m']:.1f} m, overlap {100 * camera['front_overlap']:.0f} % "
            f"front / {100 * camera['side_overlap']:.0f} % side",
            f"photos     {camera['trigger_count']} on the lines, every "
            f"{camera['trigger_distance_m']:.1f} m on a line; the images cover "
            f"{100 * camera['footprint_coverage']:.2f} % of the field",
            f"speed      {camera['flight_v_max_m_s']:.2f} m/s at the most",
        ]
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``plan`` command; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    if (args.width_m is None) == (args.camera is None):
        parser.error("give --width-m or --camera (the camera's survey sets the width), not both")
    if args.camera is None and any(
        getattr(args, a) is not None for a in ("gsd_cm", "altitude_m", "exposure_s")
    ):
        parser.error("--gsd-cm, --altitude-m and --exposure-s need --camera")
    path: Path = args.fence_file
    try:
        data = path.read_bytes()
    except OSError as exc:
        print(f"error: cannot read {path}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    try:
        if len(data) > FenceLimits().max_bytes:
            raise FenceError(f"{path.name}: {len(data)} bytes is over the fence file limit")
        fence = load_fence(data, path.name, feature=args.feature, simplify_m=args.simplify_m)
        start = GeoPoint(*args.start) if args.start is not None else None
        camera = None if args.camera is None else _camera_request(args)
        figures = None if camera is None else camera.survey()
        request = PlanRequest(
            width_m=args.width_m if figures is None else figures.line_spacing_m,
            bearing_deg=args.bearing_deg,
            direction_xy=args.direction,
            auto=args.auto,
            margin_m=args.margin_m,
            mode=args.mode,
            start=start,
            v_max_m_s=args.v_max,
            a_max_m_s2=args.a_max,
            headland_passes=args.headland_passes,
            camera=camera,
            flight_style=FlightStyle(args.flight),
            turn_margin_m=args.turn_margin_m,
        )
        photos = None
        if camera is None:
            plan = plan_fence(fence, request)
        else:
            plan, _, photos = plan_camera_fence(fence, request)
            for warning in photos.pop("warnings"):
                print(f"warning: {warning}", file=sys.stderr)
    except (FenceError, CoverageError, GeoError, ValueError) as exc:
        message = " ".join(str(exc).split())
        print(f"error: {message}", file=sys.stderr)
        return 1
    for warning in (*fence.warnings, *plan.plan.warnings, *flight_warnings(plan.flight)):
        print(f"warning: {' '.join(warning.split())}", file=sys.stderr)
    text = None
    if args.json:
        extra = {} if photos is None else {"camera": photos}
        text = json.dumps({**plan.to_json_dict(), **extra}, allow_nan=False)
    try:
        print(text if text is not None else "\n".join(summary_lines(fence, plan, photos)))
        sys.stdout.flush()
    except BrokenPipeError:
        # The reader went away (``| head``): say nothing more, like other command-line tools.
        devnull = open(os.devnull, "w")  # noqa: SIM115 - stays open for the interpreter's exit
        os.dup2(devnull.fileno(), sys.stdout.fileno())
        return 1
    return 0

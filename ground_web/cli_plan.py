"""``python -m ground_web plan FENCE_FILE --width-m 4 ...``: plan a coverage path for a fence file.

Prints a short summary, or with ``--json`` one JSON object (turning points in flight order,
segments, metrics, direction). Exit status: 0 planned, 1 the fence or the parameters cannot be
planned (one line on stderr, no traceback), 2 bad usage.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from ground_web.coverage import CoverageError
from ground_web.fences import Fence, FenceError, FenceLimits, load_fence
from ground_web.planning import (
    DEFAULT_A_MAX_M_S2,
    DEFAULT_V_MAX_M_S,
    GeoPlan,
    PlanRequest,
    plan_fence,
)
from shared.geo import GeoError, GeoPoint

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
    parser.add_argument("--width-m", type=float, required=True, help="working width d_r, metres")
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
    parser.add_argument("--mode", choices=("default", "paper"), default="default")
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
    return parser


def _minutes(seconds: float) -> str:
    whole = round(seconds)
    return f"{whole // 60} min {whole % 60:02d} s"


def summary_lines(fence: Fence, plan: GeoPlan) -> list[str]:
    """Human-readable summary of a plan."""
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
    if m.flight_time_s is not None and m.rate_ha_h is not None:
        lines.append(
            f"time       {_minutes(m.flight_time_s)} ({m.flight_time_s:.1f} s), "
            f"{m.rate_ha_h:.2f} ha/h"
        )
    first = plan.turning_points[0]
    lines.append(f"start      {first.lat_deg:.7f}, {first.lon_deg:.7f}")
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``plan`` command; returns the exit status."""
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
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
        request = PlanRequest(
            width_m=args.width_m,
            bearing_deg=args.bearing_deg,
            direction_xy=args.direction,
            auto=args.auto,
            margin_m=args.margin_m,
            mode=args.mode,
            start=start,
            v_max_m_s=args.v_max,
            a_max_m_s2=args.a_max,
            headland_passes=args.headland_passes,
        )
        plan = plan_fence(fence, request)
    except (FenceError, CoverageError, GeoError) as exc:
        message = " ".join(str(exc).split())
        print(f"error: {message}", file=sys.stderr)
        return 1
    for warning in (*fence.warnings, *plan.plan.warnings):
        print(f"warning: {' '.join(warning.split())}", file=sys.stderr)
    text = json.dumps(plan.to_json_dict(), allow_nan=False) if args.json else None
    try:
        print(text if text is not None else "\n".join(summary_lines(fence, plan)))
        sys.stdout.flush()
    except BrokenPipeError:
        # The reader went away (``| head``): say nothing more, like other command-line tools.
        devnull = open(os.devnull, "w")  # noqa: SIM115 - stays open for the interpreter's exit
        os.dup2(devnull.fileno(), sys.stdout.fileno())
        return 1
    return 0

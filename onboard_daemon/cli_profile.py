"""``python -m onboard_daemon profile``: plan one segment profile and print it (Fig. 3 with --plot).

The segment runs from 0 to ``--length-m`` on one axis. Without ``--p0/--v0/--a0`` it is the paper's
rest-to-rest profile; with them the vehicle is at ``p0`` moving with ``v0``, ``a0`` and the profile
is the shortest minimum-jerk move to rest at the end within the limits.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from shared.trajectory import (
    ChainedSegment,
    Limits,
    LineSegment,
    MovingStartSegment,
    Segment,
    TailSegment,
    TrajectoryError,
    moving_start_segment,
    rest_to_rest_profile,
)

__all__ = ["main", "plot_profile"]

MAX_SAMPLES = 1_000_000


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise _UsageError(message)


def number(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def _parser() -> _Parser:
    parser = _Parser(
        prog="python -m onboard_daemon profile",
        description="Plan one segment profile (paper Section 4.1) and print it.",
    )
    parser.add_argument("--length-m", type=number, required=True, help="segment length, metres")
    parser.add_argument("--v-max", type=number, required=True, help="speed limit, m/s")
    parser.add_argument("--a-max", type=number, required=True, help="acceleration limit, m/s^2")
    parser.add_argument("--p0", type=number, default=None, help="start position on the segment, m")
    parser.add_argument("--v0", type=number, default=None, help="start velocity, m/s")
    parser.add_argument("--a0", type=number, default=None, help="start acceleration, m/s^2")
    parser.add_argument(
        "--samples", type=number, metavar="DT", help="also print samples every DT s"
    )
    parser.add_argument("--plot", metavar="FILE.png", help="draw p, v, a against time (Fig. 3)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    return parser


def _moving_summary(segment: Segment) -> tuple[str, float, float, float]:
    """``kind``, time in minimum-jerk pieces, cruise time and peak jerk of a moving start."""
    if isinstance(segment, LineSegment):  # a start at rest: the paper's profile
        p = segment.profile
        return p.kind.value, p.t_s_s, p.cruise_s, p.peak_jerk_m_s3
    if isinstance(segment, MovingStartSegment):
        return "min_jerk", segment.duration_s, 0.0, segment.peak_jerk_m_s3
    assert isinstance(segment, ChainedSegment)  # a ramp, then the paper's tail or line
    ramp, rest = segment.pieces[0], segment.pieces[-1]
    assert isinstance(ramp, MovingStartSegment)
    if isinstance(rest, TailSegment):
        line, t_s = rest.line, rest.line.profile.t_s_s / 2.0
    elif isinstance(rest, LineSegment):
        line, t_s = rest, rest.profile.t_s_s
    else:
        return "piecewise", ramp.duration_s, 0.0, ramp.peak_jerk_m_s3
    jerk = max(ramp.peak_jerk_m_s3, line.profile.peak_jerk_m_s3)
    return "piecewise", ramp.duration_s + t_s, line.profile.cruise_s, jerk


def _plan(args: argparse.Namespace, limits: Limits) -> tuple[Segment, dict[str, Any]]:
    moving = any(x is not None for x in (args.p0, args.v0, args.a0))
    if not moving:
        profile = rest_to_rest_profile(args.length_m, limits)
        segment: Segment = LineSegment.rest_to_rest((0.0, 0.0), (args.length_m, 0.0), limits)
        return segment, {
            "kind": profile.kind.value,
            "length_m": profile.length_m,
            "s_th_m": profile.s_th_m,
            "t_s_s": profile.t_s_s,
            "cruise_s": profile.cruise_s,
            "duration_s": profile.duration_s,
            "peak_velocity_m_s": profile.peak_velocity_m_s,
            "peak_acceleration_m_s2": profile.peak_acceleration_m_s2,
            "peak_jerk_m_s3": profile.peak_jerk_m_s3,
        }
    p0, v0, a0 = (0.0 if x is None else x for x in (args.p0, args.v0, args.a0))
    segment = moving_start_segment((p0, 0.0), (v0, 0.0), (a0, 0.0), (args.length_m, 0.0), limits)
    s_th = rest_to_rest_profile(0.0, limits).s_th_m
    kind, t_s, cruise, jerk = _moving_summary(segment)
    info: dict[str, Any] = {
        "kind": kind,
        "length_m": abs(args.length_m - p0),
        "s_th_m": s_th,
        "t_s_s": t_s,
        "cruise_s": cruise,
        "duration_s": segment.duration_s,
        "peak_velocity_m_s": segment.peak_velocity_m_s,
        "peak_acceleration_m_s2": segment.peak_acceleration_m_s2,
        "peak_jerk_m_s3": jerk,
        "start": {"p_m": p0, "v_m_s": v0, "a_m_s2": a0},
    }
    if isinstance(segment, MovingStartSegment | ChainedSegment):
        info["within_limits"] = segment.within_limits
    return segment, info


def _samples(segment: Segment, dt_s: float) -> dict[str, list[float]]:
    count = math.floor(segment.duration_s / dt_s + 1e-9) + 1
    times = [k * dt_s for k in range(count)]
    if times[-1] < segment.duration_s:
        times.append(segment.duration_s)  # always end on the end state
    out: dict[str, list[float]] = {"t_s": [], "p_m": [], "v_m_s": [], "a_m_s2": [], "j_m_s3": []}
    for t in times:
        s = segment.sample(t)
        out["t_s"].append(t)
        out["p_m"].append(s.position_xy_m[0])
        out["v_m_s"].append(s.velocity_xy_m_s[0])
        out["a_m_s2"].append(s.acceleration_xy_m_s2[0])
        out["j_m_s3"].append(s.jerk_xy_m_s3[0])
    return out


def plot_profile(
    path: str,
    data: dict[str, list[float]],
    title: str,
    marks_s: Sequence[float] = (),
) -> None:
    """Position, velocity and acceleration over time (``data`` as sampled here) into ``path``.

    ``marks_s`` are times drawn as dashed lines (where the profile's periods meet).
    """
    # Imported here: only a plot needs matplotlib, and it is slow to import.
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=120)
    ax.plot(data["t_s"], data["p_m"], color="tab:blue", label="position (m)")
    ax.plot(data["t_s"], data["v_m_s"], color="tab:green", label="velocity (m/s)")
    ax.plot(data["t_s"], data["a_m_s2"], color="tab:red", label="acceleration (m/s²)")
    for t_s in marks_s:
        ax.axvline(t_s, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel("time (s)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _plot(path: str, data: dict[str, list[float]], info: dict[str, Any], limits: Limits) -> None:
    plot_profile(
        path,
        data,
        f"{info['kind']} profile, {info['length_m']:.1f} m, v_max {limits.v_max_m_s:g} m/s, "
        f"a_max {limits.a_max_m_s2:g} m/s²: s_th {info['s_th_m']:.2f} m, "
        f"total {info['duration_s']:.3f} s",
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status (0 ok, 2 bad arguments, 1 cannot write)."""
    try:
        args = _parser().parse_args(list(sys.argv[1:] if argv is None else argv))
        limits = Limits(args.v_max, args.a_max)
        segment, info = _plan(args, limits)
        data: dict[str, list[float]] | None = None
        if args.samples is not None or args.plot:
            dt = args.samples if args.samples is not None else max(segment.duration_s / 500, 1e-3)
            if not dt > 0.0:
                raise _UsageError(f"--samples must be > 0, got {args.samples}")
            if segment.duration_s / dt > MAX_SAMPLES:
                raise _UsageError(
                    f"--samples {dt} gives more than {MAX_SAMPLES} samples over "
                    f"{segment.duration_s:.3f} s"
                )
            data = _samples(segment, dt)
    except (_UsageError, TrajectoryError) as exc:
        print(f"profile: error: {exc}", file=sys.stderr)
        return 2
    if args.plot and data is not None:
        try:
            _plot(args.plot, data, info, limits)
        except OSError as exc:
            print(f"profile: error: cannot write {args.plot}: {exc}", file=sys.stderr)
            return 1
    if args.samples is not None and data is not None:
        info.update({k: data[k] for k in ("t_s", "p_m", "v_m_s", "a_m_s2")})
    if args.json:
        print(json.dumps(info))
    else:
        for key, value in info.items():
            if isinstance(value, list):
                print(f"{key}: {' '.join(f'{x:.6g}' for x in value)}")
            elif isinstance(value, float):
                print(f"{key}: {value:.6g}")
            else:
                print(f"{key}: {value}")
    return 0

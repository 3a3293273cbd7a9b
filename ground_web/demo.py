"""``python -m ground_web demo``: the whole system on this machine with a real field preloaded.

Starts the simulated vehicle, the onboard daemon and the ground station (see
:mod:`ground_web.demo_stack`), uploads a real field, plans it from the vehicle's position, prints
the URL and the operator token, and stops everything on Ctrl-C or SIGTERM. ``--headless`` flies
the plan to the end (arm, take off, cover, land) and prints the flight report; it exits 0 only
if the mission completed (see :data:`EXIT_CODES`).

Each run starts from a clean vehicle: a mission the daemon kept from an earlier run (it waits
for ``resume`` after a restart) is aborted first, so the ground station closes that flight.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from ground_web.demo_stack import (
    DEFAULT_FEATURE,
    DEFAULT_FIELD,
    ROOT,
    DemoError,
    Stack,
    StackConfig,
    arrival_s,
    home_beside,
    path_deviation_m,
    truth_coverage,
)
from ground_web.fences import Fence, load_fence
from ground_web.planning import DEFAULT_FLIGHT_STYLE
from ground_web.track_coverage import read_truth_log
from shared.messages import MISSION_COMPLETED, FlightStyle, Phase

__all__ = ["EXIT_CODES", "FlightReport", "ProgressBar", "TimeLimitError", "fly_to_end", "main"]

#: What the exit status of ``demo --headless`` means (the interactive demo exits 0 when stopped).
EXIT_CODES = {
    0: "the mission completed",
    1: "the mission ended without completing, or a part of the demo failed",
    2: "bad arguments or an unreadable field",
    3: "the flight did not end within the time limit (--timeout-s)",
    130: "stopped by Ctrl-C (SIGINT) before the mission completed",
    143: "stopped by SIGTERM before the mission completed",
}
#: The simulated vehicle has no pilot to take off: the demo arms and takes off by itself.
DEMO_START_BEHAVIOUR = "arm_and_takeoff"
#: Phases in which the vehicle waits for someone; a demo flight that stays in one is stuck.
_WAITING_PHASES = (Phase.IDLE, Phase.WAITING_FOR_PILOT)
_STUCK_AFTER_S = 60.0


class TimeLimitError(DemoError):
    """The headless flight did not end within its time limit."""


class _StoppedError(Exception):
    """SIGINT or SIGTERM arrived; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class ProgressBar:
    """One progress line for the headless flight.

    On a terminal the line is redrawn in place (carriage return); into a file or a pipe a new
    line is written only when the progress crosses the next tenth, or the phase changes.
    """

    WIDTH = 24

    def __init__(self, out: TextIO, *, tty: bool | None = None) -> None:
        self.out = out
        self.tty = out.isatty() if tty is None else tty
        self._last_text = ""
        self._last_decile = -1
        self._last_phase = ""
        self._open = False

    def text(self, phase: str, fraction: float, segment: str) -> str:
        fraction = min(1.0, max(0.0, fraction))
        filled = round(fraction * self.WIDTH)
        bar = "#" * filled + "-" * (self.WIDTH - filled)
        return f"  [{bar}] {100 * fraction:5.1f} %  {phase:<17}  segment {segment}"

    def update(self, phase: str, fraction: float, segment: str) -> None:
        text = self.text(phase, fraction, segment)
        if self.tty:
            if text != self._last_text:
                # Pad over a longer previous line.
                self.out.write("\r" + text.ljust(len(self._last_text)))
                self.out.flush()
                self._open = True
        else:
            decile = int(min(1.0, max(0.0, fraction)) * 10)
            if decile != self._last_decile or phase != self._last_phase:
                self.out.write(text + "\n")
                self.out.flush()
            self._last_decile, self._last_phase = decile, phase
        self._last_text = text

    def close(self) -> None:
        """End the redrawn line, so what follows starts on a line of its own."""
        if self._open:
            self.out.write("\n")
            self.out.flush()
            self._open = False


def segment_text(index: int, count: int) -> str:
    """The segment counter as the UI shows it: the segment flown, 1-based, never past the count.

    Examples
    --------
    >>> segment_text(0, 26), segment_text(26, 26), segment_text(0, 0)
    ('1/26', '26/26', '-')
    """
    return "-" if count <= 0 else f"{min(index + 1, count)}/{count}"


@dataclass(frozen=True)
class FlightReport:
    """What ``--headless`` prints: measured on the simulator's ground truth where it can be."""

    completed: bool
    end_reason: str | None
    duration_s: float
    area_ha: float
    rate_ha_h: float
    coverage_fraction: float
    mean_deviation_m: float
    max_deviation_m: float
    mean_tracking_error_m: float | None
    max_tracking_error_m: float | None
    planned_time_s: float | None
    versions: int

    def lines(self) -> list[str]:
        def fmt(value: float | None, unit: str, digits: int = 2) -> str:
            return (
                "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}f} {unit}"
            )

        return [
            f"mission completed:    {'yes' if self.completed else 'NO'} ({self.end_reason})",
            f"flight time:          {fmt(self.duration_s, 's', 1)}"
            f" (plan predicted {fmt(self.planned_time_s, 's', 1)})",
            f"field area:           {fmt(self.area_ha, 'ha', 3)}",
            f"working rate:         {fmt(self.rate_ha_h, 'ha/h')}",
            f"coverage (flown):     {self.coverage_fraction * 100:.1f} % of the field",
            f"path deviation:       mean {fmt(self.mean_deviation_m, 'm')},"
            f" max {fmt(self.max_deviation_m, 'm')} (ground truth vs planned path)",
            f"tracking error:       mean {fmt(self.mean_tracking_error_m, 'm')},"
            f" max {fmt(self.max_tracking_error_m, 'm')} (estimate vs reference)",
            f"mission versions:     {self.versions}",
        ]


def fly_to_end(
    stack: Stack,
    fence: Fence,
    plan: Mapping[str, Any],
    *,
    width_m: float,
    altitude_m: float,
    timeout_s: float,
    progress: ProgressBar | None = None,
) -> FlightReport:
    """Send ``plan`` to the vehicle (arm, take off, fly, land) and wait for the flight to end.

    Raises :class:`TimeLimitError` after ``timeout_s``, and :class:`DemoError` when the vehicle
    stays in a waiting phase (nothing would start it) or a process exits.
    """
    vehicle_id = stack.config.vehicle_id
    started = stack.send_mission(plan["id"], start_behaviour=DEMO_START_BEHAVIOUR)
    flight_id = started["flight_id"]
    deadline = time.monotonic() + timeout_s
    waiting_since = time.monotonic()
    flight: dict[str, Any] = {}
    bar = ProgressBar(sys.stdout) if progress is None else progress
    try:
        while True:
            stack.check_alive()
            flight = stack.request("GET", f"/api/flights/{flight_id}")
            if flight.get("ended_at") is not None:
                break
            view = stack.request("GET", f"/api/vehicles/{vehicle_id}")
            telemetry = view.get("telemetry") or {}
            phase = str(telemetry.get("phase", "?"))
            bar.update(
                phase,
                float(telemetry.get("progress_fraction") or 0.0),
                segment_text(
                    int(telemetry.get("segment_index") or 0),
                    int(telemetry.get("segment_count") or 0),
                ),
            )
            now = time.monotonic()
            if phase not in _WAITING_PHASES:
                waiting_since = now
            elif now - waiting_since > _STUCK_AFTER_S:
                raise DemoError(
                    f"flight {flight_id}: the vehicle stayed in phase {phase!r} for"
                    f" {_STUCK_AFTER_S:.0f} s after the mission was sent; nothing will start it"
                    f" (daemon log: {stack.logs / 'daemon.log'})"
                )
            if now > deadline:
                raise TimeLimitError(
                    f"flight {flight_id} did not end within the time limit of {timeout_s:.0f} s"
                    f" (phase {phase}, {100 * (telemetry.get('progress_fraction') or 0):.0f} %"
                    " flown); raise it with --timeout-s"
                )
            time.sleep(1.0)
    finally:
        bar.close()
    stats = flight.get("stats", {})
    reason = flight.get("end_reason")
    events = [e.get("code") for e in flight.get("events", [])]
    # Only the completion event says the last segment was flown ("done" also follows an abort).
    completed = MISSION_COMPLETED in events or reason == MISSION_COMPLETED
    truth = read_truth_log(stack.truth_log)
    coverage = truth_coverage(fence, truth, width_m, altitude_m)
    # Coverage runs from the arrival at the first turning point to the arrival at the last.
    t_first_s = arrival_s(fence, truth, plan["turning_points"][0], 0.0)
    t_last_s = arrival_s(fence, truth, plan["turning_points"][-1], t_first_s)
    mean_dev, max_dev = path_deviation_m(
        fence, truth, plan, altitude_m, (t_first_s + 0.5, t_last_s)
    )
    duration = float(stats.get("duration_s") or 0.0)
    area_ha = fence.area_ha()
    return FlightReport(
        completed=completed,
        end_reason=reason,
        duration_s=duration,
        area_ha=area_ha,
        rate_ha_h=area_ha / (duration / 3600.0) if duration > 0 else math.nan,
        coverage_fraction=coverage,
        mean_deviation_m=mean_dev,
        max_deviation_m=max_dev,
        mean_tracking_error_m=stats.get("mean_error_m"),
        max_tracking_error_m=stats.get("max_error_m"),
        planned_time_s=plan.get("metrics", {}).get("flight_time_s"),
        versions=len(flight.get("versions") or [1]),
    )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m ground_web demo",
        description="Ground station + onboard daemon + simulated vehicle on this machine, "
        "with a real field preloaded. Ctrl-C stops everything.",
    )
    parser.add_argument(
        "--headless",
        action="store_true",
        help="fly the preloaded plan to the end, print the report, exit",
    )
    parser.add_argument("--port", type=int, default=8000, help="HTTP port (default 8000)")
    parser.add_argument("--data-dir", type=Path, default=ROOT / "data" / "demo")
    parser.add_argument("--field", type=Path, default=DEFAULT_FIELD, help="fence file")
    parser.add_argument("--feature", default=DEFAULT_FEATURE, help="feature in the fence file")
    parser.add_argument("--width-m", type=float, default=12.0)
    parser.add_argument("--bearing-deg", default="auto", help="compass bearing or 'auto'")
    parser.add_argument("--v-max", type=float, default=6.0, help="m/s")
    parser.add_argument("--a-max", type=float, default=3.0, help="m/s^2")
    parser.add_argument("--altitude-m", type=float, default=15.0)
    parser.add_argument(
        "--flight", choices=[style.value for style in FlightStyle],
        default=DEFAULT_FLIGHT_STYLE.value, help="how the plan is flown (default stop-free)",
    )  # fmt: skip
    parser.add_argument(
        "--turn-margin-m", type=float, default=0.0,
        help="stop-free: how far beyond the fence the turns may reach (default 0)",
    )  # fmt: skip
    parser.add_argument("--beaufort", type=int, default=3, help="wind (Beaufort number)")
    parser.add_argument(
        "--gnss", choices=["rtk", "standard"], default="rtk",
        help="simulated position estimate: RTK fix (2 cm) or standard GNSS (0.3 m slow bias)",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--timeout-s", type=float, default=None,
        help="headless flight limit (default: twice the predicted flight time + 300 s)",
    )  # fmt: skip
    return parser  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        fence = load_fence(args.field.read_bytes(), args.field.name, feature=args.feature or None)
    except (OSError, ValueError) as exc:
        print(f"demo: cannot load {args.field}: {exc}", file=sys.stderr)
        return 2
    bearing: float | str = args.bearing_deg
    if bearing != "auto":
        try:
            bearing = float(bearing)
        except ValueError:
            print(
                f"demo: --bearing-deg must be a number or 'auto', got {bearing!r}", file=sys.stderr
            )
            return 2
    stack = Stack(
        StackConfig(
            data_dir=args.data_dir,
            http_port=args.port,
            beaufort=args.beaufort,
            seed=args.seed,
            extra_sim_args=("--gnss", args.gnss),
            # The UI preselects what the demo's pilotless vehicle needs to start.
            extra_ground_env={"FIELD_GROUND_DEFAULT_START_BEHAVIOUR": DEMO_START_BEHAVIOUR},
        )
    )
    signal.signal(signal.SIGTERM, _raise_stopped)
    signal.signal(signal.SIGINT, _raise_stopped)
    try:
        with stack.running(home_beside(fence)):
            uploaded = stack.upload_fence(args.field, args.feature or None)
            stack.wait_vehicle()
            clear_unfinished_mission(stack)
            plan = stack.request(
                "POST",
                "/api/plans",
                json={
                    "fence_id": uploaded["id"],
                    "width_m": args.width_m,
                    "bearing_deg": bearing,
                    "v_max_m_s": args.v_max,
                    "a_max_m_s2": args.a_max,
                    "altitude_m": args.altitude_m,
                    "flight_style": args.flight,
                    "turn_margin_m": args.turn_margin_m,
                    "vehicle_id": stack.config.vehicle_id,
                },
            )
            metrics = plan["metrics"]
            predicted_s = float(metrics.get("flight_time_s") or 0.0)
            print(f"ground station:  {stack.url}")
            print(f"operator token:  {stack.operator_token}")
            print(
                f"field:           {uploaded.get('name')} ({metrics['area_ha']:.2f} ha),"
                f" {metrics['lines']} lines at {args.width_m:g} m,"
                f" predicted {predicted_s:.0f} s"
                f" ({metrics.get('rate_ha_h') or 0:.2f} ha/h)"
            )
            print(f"logs:            {stack.logs}", flush=True)
            if args.headless:
                timeout_s = (
                    args.timeout_s if args.timeout_s is not None else 2 * predicted_s + 300.0
                )
                report = fly_to_end(
                    stack, fence, plan, width_m=args.width_m, altitude_m=args.altitude_m,
                    timeout_s=timeout_s,
                )  # fmt: skip
                print("\n".join(report.lines()), flush=True)
                return 0 if report.completed else 1
            print(
                f"open the URL in a browser: the Plan view shows this plan; send it to"
                f" {stack.config.vehicle_id} with Send to vehicle. Ctrl-C stops the demo",
                flush=True,
            )
            while True:
                stack.check_alive()
                time.sleep(1.0)
    except _StoppedError as stopped:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the children are stopped by now
        if not args.headless:
            print("\nstopped", flush=True)
            return 0
        print(
            f"\ndemo: stopped by {stopped} before the mission completed", file=sys.stderr,
            flush=True,
        )  # fmt: skip
        return 128 + stopped.signum
    except TimeLimitError as exc:
        print(f"demo: {exc}", file=sys.stderr)
        return 3
    except DemoError as exc:
        print(f"demo: {exc}", file=sys.stderr)
        return 1


def _raise_stopped(signum: int, _frame: object) -> None:
    # A second signal while the children are being stopped must not cut the clean-up short.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise _StoppedError(signum)


def clear_unfinished_mission(stack: Stack, timeout_s: float = 15.0) -> bool:
    """Abort a mission the vehicle kept from an earlier run, so this run starts clean.

    A restarted daemon restores its unfinished mission and waits for ``resume`` (it reports it
    in phase ``idle``). A demo run means a fresh flight: the old mission is discarded with an
    abort while the vehicle is on the ground, and the ground station closes its flight. Returns
    whether there was one.
    """
    vehicle_id = stack.config.vehicle_id
    path = f"/api/vehicles/{vehicle_id}"
    telemetry = stack.request("GET", path).get("telemetry") or {}
    held = telemetry.get("mission_id")
    if not held or telemetry.get("phase") != Phase.IDLE or telemetry.get("in_air"):
        return False
    print(
        f"vehicle:         {vehicle_id} kept mission {held} v{telemetry.get('mission_version')}"
        " unfinished from an earlier run; aborting it so this run starts clean",
        flush=True,
    )
    stack.request("POST", f"{path}/commands", json={"kind": "abort"})
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and stack.request("GET", path).get("flight_id"):
        stack.check_alive()
        time.sleep(0.5)
    return True

"""Photos in the mission executor: triggering each photo point once, the camera's answers.

:class:`ExecutorPhotos` adds to each tick in coverage the photos due where the vehicle is
(:mod:`onboard_daemon.core.photos`: on the vehicle's projected position, not on the reference),
which go out in :attr:`ExecutorOutput.photo_requests`; the captures the adapter reports become
``camera.captured`` events, and a photo not confirmed within ``camera_timeout_s`` raises
``camera.not_answering`` (an error, once per sortie). Photos never change what is flown.

Which photos are still to take (``_photo_next``) is saved with the progress and only moves
forward: a segment started from a resume point skips the photos behind it (they were taken, or
lie behind where the mission goes on), and a re-flown part takes none again
(:mod:`onboard_daemon.core.executor_legs` does both where legs start).

Every step here runs under :meth:`ExecutorPhotos._photo_guard`: whatever a photo step raises
becomes one ``camera.error`` event, and the tick flies on as if there were no photos.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence

from onboard_daemon.core.executor_io import VehicleSnapshot
from onboard_daemon.core.executor_legs import ExecutorLegs
from onboard_daemon.core.legs import Leg
from onboard_daemon.core.mission import MissionPlan
from onboard_daemon.core.photos import photo_reach, reached_photos
from shared.messages import (
    CAMERA_CAPTURED,
    CAMERA_ERROR,
    CAMERA_NOT_ANSWERING,
    Capture,
    EventLevel,
)

__all__ = ["ExecutorPhotos"]

#: The estimate's age counted at most this much when it is carried forward to the trigger.
_MAX_ESTIMATE_AGE_S = 0.1
#: Photos on segments this many before the leg's are given up (never searched again).
_SEARCH_BACK_SEGMENTS = 2


class ExecutorPhotos(ExecutorLegs):
    """Triggers the plan's photos and watches the camera (see :mod:`executor_photos`)."""

    @contextlib.contextmanager
    def _photo_guard(self) -> Iterator[None]:
        """Photos never change what is flown: a failure is an event, never out of the tick."""
        try:
            yield
        except Exception as exc:  # any bug in the photo path, by design
            if not self._photo_fault_reported:
                self._photo_fault_reported = True
                self._event(
                    EventLevel.ERROR,
                    CAMERA_ERROR,
                    f"photo step failed ({type(exc).__name__}: {exc}); flying on",
                )

    def _track_photos(self, plan: MissionPlan, leg: Leg, vehicle: VehicleSnapshot) -> None:
        with self._photo_guard():
            self._track_photos_now(plan, leg, vehicle)

    def _track_photos_now(self, plan: MissionPlan, leg: Leg, vehicle: VehicleSnapshot) -> None:
        photos = plan.mission.photos
        first = self._photo_next
        if first >= len(photos) or photos[first].segment > leg.segment_index:
            return
        from_segment = max(photos[first].segment, leg.segment_index - _SEARCH_BACK_SEGMENTS)
        reach = photo_reach(
            plan,
            from_segment,
            leg.segment_index,
            self._projected_xy_m(vehicle),
            self.config.resume_tolerance_m,
        )
        if reach is not None:
            self._request_photos(range(first, reached_photos(photos, first, reach)))

    def _photos_at_end(self, plan: MissionPlan, vehicle: VehicleSnapshot) -> None:
        with self._photo_guard():
            self._photos_at_end_now(plan, vehicle)

    def _photos_at_end_now(self, plan: MissionPlan, vehicle: VehicleSnapshot) -> None:
        """The flight of the path stops at the resume point (the mission is flown, a sortie
        ended): the photos before it that the vehicle is within the tolerance of are due now;
        the others are not flown (a resume skips them)."""
        photos = plan.mission.photos
        first = self._photo_next
        end = self._resume
        upto = reached_photos(photos, first, end)
        x, y = self._projected_xy_m(vehicle)
        near = first
        for i in range(first, upto):
            px, py = plan.point_at(photos[i].segment, photos[i].along_m)
            if math.hypot(x - px, y - py) <= self.config.resume_tolerance_m:
                near = i + 1
        self._request_photos(range(first, near))

    def _projected_xy_m(self, vehicle: VehicleSnapshot) -> tuple[float, float]:
        """Where the vehicle is when a photo triggered now is taken: the estimate carried
        forward by its age and the camera's delay."""
        age_s = min(max(self._now_s - vehicle.t_s, 0.0), _MAX_ESTIMATE_AGE_S)
        lead_s = age_s + self.config.photo_lead_s
        (n, e, _), (vn, ve, _) = vehicle.position_ned_m, vehicle.velocity_ned_m_s
        return (n + vn * lead_s, e + ve * lead_s)

    def _request_photos(self, due: range) -> None:
        if not due:
            return
        self._photo_next = due.stop
        self._pending.photo_requests.extend(due)
        self._camera = self._camera.requested(due, self._now_s)
        self._pending.persist = True  # a restart must not take them again

    def _take_captures(self, captures: Sequence[Capture]) -> None:
        with self._photo_guard():
            self._take_captures_now(captures)

    def _take_captures_now(self, captures: Sequence[Capture]) -> None:
        for capture in captures:
            self._camera = self._camera.captured(capture.index)
            state = "taken" if capture.success else "FAILED"
            self._event(
                EventLevel.INFO if capture.success else EventLevel.WARNING,
                CAMERA_CAPTURED,
                f"photo {capture.index} {state} at {capture.lat:.7f}, {capture.lon:.7f},"
                f" {capture.alt_m:.1f} m",
                capture=capture,
            )

    def _watch_camera(self) -> None:
        with self._photo_guard():
            self._watch_camera_now()

    def _watch_camera_now(self) -> None:
        timeout_s = self.config.camera_timeout_s
        self._camera, report = self._camera.check(self._now_s, timeout_s=timeout_s)
        if report:
            self._event(
                EventLevel.ERROR,
                CAMERA_NOT_ANSWERING,
                f"the camera did not confirm a photo within {timeout_s:.1f} s: the inspection"
                " has a gap from here (reported once this sortie)",
            )

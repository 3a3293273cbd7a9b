"""Segment trajectories: the paper's rest-to-rest profiles, moving starts, chained missions, turns,
and the stop-free path of a whole mission.

Two-dimensional and frame-agnostic: ``(x, y)`` metres in whatever horizontal frame the caller uses.
"""

from shared.trajectory.base import Limits, Segment, TrajectoryError, TrajectorySample
from shared.trajectory.composite import ChainedSegment, TailSegment
from shared.trajectory.cruise import CruiseSegment
from shared.trajectory.minjerk import (
    MinJerkAxis,
    ProfileKind,
    RestToRestProfile,
    rest_to_rest_duration_s,
    rest_to_rest_profile,
    stopping_distance_m,
    threshold_length_m,
)
from shared.trajectory.mission import MissionSample, MissionTrajectory
from shared.trajectory.moving import MovingStartSegment, moving_start_segment, planar_peaks
from shared.trajectory.segments import LineSegment
from shared.trajectory.stop_free import StopFreePath, stop_free_path, velocity_reversal_bound_s
from shared.trajectory.turn import (
    TURN_JERK_M_S3,
    TurnSegment,
    plan_turn,
    turn_overshoot_m,
)

__all__ = [
    "TURN_JERK_M_S3",
    "ChainedSegment",
    "CruiseSegment",
    "Limits",
    "LineSegment",
    "MinJerkAxis",
    "MissionSample",
    "MissionTrajectory",
    "MovingStartSegment",
    "ProfileKind",
    "RestToRestProfile",
    "Segment",
    "StopFreePath",
    "TailSegment",
    "TrajectoryError",
    "TrajectorySample",
    "TurnSegment",
    "moving_start_segment",
    "plan_turn",
    "planar_peaks",
    "rest_to_rest_duration_s",
    "rest_to_rest_profile",
    "stop_free_path",
    "stopping_distance_m",
    "threshold_length_m",
    "turn_overshoot_m",
    "velocity_reversal_bound_s",
]

"""The wind estimate from the tracker's disturbance observer: d = k w inverted, and when not."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from onboard_daemon.core.plant import Plant, PlantParams
from onboard_daemon.core.tracker import (
    Reference,
    TrackerGains,
    TrackerKind,
    make_tracker,
)
from onboard_daemon.core.wind_estimate import (
    MIN_DRAG_PER_S,
    WIND_TIME_CONSTANT_S,
    WindEstimate,
    WindFilter,
    estimate_wind,
    wind_of,
)
from shared.messages import MAX_WIND_M_S

IMPROVED = TrackerKind.IMPROVED
SETTLED_S = 10.0


def test_a_known_disturbance_and_drag_give_the_wind_and_where_it_comes_from() -> None:
    # Drag 0.153 /s (the demo vehicle), a push of 0.3366 north and 0.3366 east: 2.2 m/s each way,
    # a 3.11 m/s wind blowing towards the north-east, so from the south-west.
    wind = estimate_wind(IMPROVED, (0.3366, 0.3366, 0.0), 0.153, observed_s=5.0, tracking=True)
    assert wind is not None
    assert wind.wind_ned_m_s == pytest.approx((2.2, 2.2))
    assert wind.speed_m_s == pytest.approx(3.111, abs=1e-3)
    assert wind.from_deg == pytest.approx(225.0)


@pytest.mark.parametrize(
    ("wind_ne", "from_deg"),
    [((0.0, 5.0), 270.0), ((-5.0, 0.0), 0.0), ((0.0, -5.0), 90.0), ((5.0, 0.0), 180.0)],
)
def test_the_direction_is_where_the_wind_blows_from(
    wind_ne: tuple[float, float], from_deg: float
) -> None:
    assert WindEstimate(wind_ne).from_deg == pytest.approx(from_deg)


@pytest.mark.parametrize(
    ("kind", "drag", "observed_s", "tracking", "why"),
    [
        (TrackerKind.PAPER, 0.3, SETTLED_S, True, "the paper's tracker has no observer"),
        (IMPROVED, None, SETTLED_S, True, "drag unknown"),
        (IMPROVED, 0.0, SETTLED_S, True, "no drag configured"),
        (IMPROVED, MIN_DRAG_PER_S / 2, SETTLED_S, True, "drag too small to divide by"),
        (IMPROVED, math.nan, SETTLED_S, True, "drag not a number"),
        (IMPROVED, 0.3, SETTLED_S, False, "not flying the tracker's setpoints"),
        (IMPROVED, 0.3, 2.9, True, "the observer has not settled (3 s at 2 rad/s)"),
        (IMPROVED, 0.3, math.nan, True, "settling time not a number"),
    ],
    ids=lambda v: v if isinstance(v, str) else None,
)
def test_no_estimate_when_it_cannot_be_made(
    kind: TrackerKind, drag: float | None, observed_s: float, tracking: bool, why: str
) -> None:
    wind = estimate_wind(kind, (0.6, 0.0, 0.0), drag, observed_s=observed_s, tracking=tracking)
    assert wind is None, why


def test_an_estimate_faster_than_the_message_allows_is_none() -> None:
    # An observer at its clamp (6 m/s^2) over a small drag: 60 m/s is a fault, not a wind.
    assert estimate_wind(IMPROVED, (6.0, 0.0, 0.0), 0.1, observed_s=9.0, tracking=True) is None
    assert estimate_wind(IMPROVED, (math.inf, 0.0), 0.3, observed_s=9.0, tracking=True) is None


@given(
    north=st.floats(-30.0, 30.0),
    east=st.floats(-30.0, 30.0),
    drag=st.floats(MIN_DRAG_PER_S, 2.0),
)
def test_the_estimate_inverts_d_equals_k_w(north: float, east: float, drag: float) -> None:
    disturbance = (drag * north, drag * east, 0.0)
    wind = estimate_wind(IMPROVED, disturbance, drag, observed_s=SETTLED_S, tracking=True)
    assert wind is not None
    assert wind.wind_ned_m_s == pytest.approx((north, east), rel=1e-9, abs=1e-9)
    assert wind.speed_m_s <= MAX_WIND_M_S
    if wind.speed_m_s > 1e-6:
        assert wind.from_deg is not None and 0.0 <= wind.from_deg < 360.0
        # "From" points against the air's motion.
        rad = math.radians(wind.from_deg)
        assert -math.cos(rad) * wind.speed_m_s == pytest.approx(north, abs=1e-6)
        assert -math.sin(rad) * wind.speed_m_s == pytest.approx(east, abs=1e-6)


def test_the_tracker_s_observer_settles_on_the_wind_of_a_hovering_vehicle() -> None:
    # The observer itself, on the reduced vehicle model: drag matched, a steady 3 m/s wind.
    drag = 0.5
    plant = Plant(PlantParams(drag_per_s=drag, wind_ned_m_s=(-1.8, 2.4, 0.0)))
    tracker = make_tracker(IMPROVED, TrackerGains(drag_per_s=drag))
    hover = Reference((0.0, 0.0, -10.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for k in range(500):  # 10 s at 50 Hz
        if k == 100:
            assert wind_of(tracker, tracking=True) is None  # 2 s: not settled yet
        out = tracker.update(hover, plant.measure(), 0.02)
        plant.step(out.acceleration_ned_m_s2, 0.02)
    assert tracker.observed_s == pytest.approx(10.0)
    wind = wind_of(tracker, tracking=True)
    assert wind is not None
    assert wind.wind_ned_m_s == pytest.approx((-1.8, 2.4), abs=0.01)
    assert wind.from_deg == pytest.approx(math.degrees(math.atan2(-2.4, 1.8)) % 360.0, abs=0.5)
    tracker.reset()  # at a turning point: the estimate and its settling are kept
    assert wind_of(tracker, tracking=True) is not None
    tracker.reset(keep_disturbance=False)  # a new offboard session: settle again
    assert tracker.observed_s == 0.0 and wind_of(tracker, tracking=True) is None


def test_the_filter_starts_at_the_first_estimate_averages_then_follows_its_time_constant() -> None:
    f = WindFilter()
    assert f.estimate is None and f.time_constant_s == WIND_TIME_CONSTANT_S
    f = f.update(WindEstimate((1.0, -1.0)), 0.02)
    assert f.wind_ned_m_s == (1.0, -1.0)  # no ramp up from zero
    f = f.update(WindEstimate((3.0, 1.0)), 0.02)
    assert f.wind_ned_m_s == pytest.approx((2.0, 0.0))  # the mean so far: the first one fades
    for _ in range(98):
        f = f.update(WindEstimate((3.0, 1.0)), 0.02)
    assert f.wind_ned_m_s == pytest.approx((2.98, 0.98))  # 1 of 100 at the first value
    # Once a time constant has passed it is the low-pass: one time constant after a step, 63 %.
    f = WindFilter(wind_ned_m_s=(1.0, -1.0), averaged_s=60.0)
    for _ in range(250):  # 5 s of 50 Hz ticks
        f = f.update(WindEstimate((3.0, 1.0)), 0.02)
    gain = 1.0 - math.exp(-1.0)
    assert f.wind_ned_m_s == pytest.approx((1.0 + 2.0 * gain, -1.0 + 2.0 * gain))
    held = f
    for bad_dt in (None, 0.0, -1.0, math.nan, math.inf):
        assert f.update(WindEstimate((9.0, 9.0)), bad_dt) is held, bad_dt
    assert f.update(None, 0.02).estimate is None  # unknown now: the readout forgets
    with pytest.raises(ValueError, match="time_constant_s"):
        WindFilter(time_constant_s=0.0)


def test_the_filter_averages_noise_to_the_mean() -> None:
    # Alternating +-1 m/s around (2, -2): the 5 s low-pass leaves a ripple of about 0.004 m/s.
    f = WindFilter().update(WindEstimate((2.0, -2.0)), 0.02)
    for k in range(2000):
        s = 1.0 if k % 2 else -1.0
        f = f.update(WindEstimate((2.0 + s, -2.0 - s)), 0.02)
    assert f.wind_ned_m_s == pytest.approx((2.0, -2.0), abs=0.01)

"""NED <-> controller-frame conversions, checked by integrating motion in both frames."""
import math

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from ddr_pursuit.bridge.mavlink.frames import (
    global_to_ned,
    ned_to_global,
    ned_to_plane,
    plane_to_ned,
    theta_to_yaw_ned,
    wrap_pi,
    yaw_from_quaternion,
    yaw_ned_to_theta,
)

angles = st.floats(-10.0, 10.0, allow_nan=False)


def test_north_facing_rover_has_theta_pi_over_2():
    assert yaw_ned_to_theta(0.0) == pytest.approx(math.pi / 2)     # NED yaw 0 = north
    assert yaw_ned_to_theta(math.pi / 2) == pytest.approx(0.0)     # east = controller +x
    assert ned_to_plane(3.0, 4.0) == (4.0, 3.0)                    # north 3, east 4


@given(theta=angles, v=st.floats(-2.0, 2.0), omega=st.floats(-2.0, 2.0))
@settings(max_examples=100, deadline=None)
def test_integrated_motion_agrees_in_both_frames(theta, v, omega):
    # Integrate the same unicycle in the controller frame and in NED (yaw rate = -omega):
    # the NED track mapped back must coincide with the controller-frame track.
    dt, n = 0.01, 100
    x = y = 0.0
    th = theta
    north = east = 0.0
    yaw = theta_to_yaw_ned(theta)
    for _ in range(n):
        x += v * math.cos(th) * dt
        y += v * math.sin(th) * dt
        th += omega * dt
        north += v * math.cos(yaw) * dt   # NED: yaw clockwise from north
        east += v * math.sin(yaw) * dt
        yaw += -omega * dt
    px, py = ned_to_plane(north, east)
    assert px == pytest.approx(x, abs=1e-9)
    assert py == pytest.approx(y, abs=1e-9)
    assert wrap_pi(yaw_ned_to_theta(yaw) - th) == pytest.approx(0.0, abs=1e-9)


@given(a=st.one_of(angles, st.sampled_from([math.nextafter(-math.pi, -4.0), -math.pi, math.pi,
                                            math.nextafter(math.pi, 4.0), -3 * math.pi, 3 * math.pi])))
@example(a=math.nextafter(-math.pi, -4.0))  # (a + pi) % 2 pi rounded up to 2 pi: wrap_pi gave +pi
@settings(max_examples=100, deadline=None)
def test_wrap_pi_stays_in_its_half_open_range(a):
    assert -math.pi <= wrap_pi(a) < math.pi
    assert math.cos(wrap_pi(a)) == pytest.approx(math.cos(a), abs=1e-12)


@given(a=angles)
@settings(max_examples=100, deadline=None)
def test_yaw_theta_roundtrip_and_wrap_range(a):
    t = yaw_ned_to_theta(a)
    assert -math.pi <= t < math.pi
    assert wrap_pi(theta_to_yaw_ned(t) - a) == pytest.approx(0.0, abs=1e-12)


def test_plane_ned_are_inverse():
    assert plane_to_ned(*ned_to_plane(1.5, -2.5)) == (1.5, -2.5)


@given(yaw=st.floats(-3.1, 3.1))
@settings(max_examples=50, deadline=None)
def test_quaternion_yaw(yaw):
    w, z = math.cos(yaw / 2), math.sin(yaw / 2)
    assert yaw_from_quaternion(w, 0.0, 0.0, z) == pytest.approx(yaw, abs=1e-12)


@given(n=st.floats(-3000, 3000), e=st.floats(-3000, 3000))
@settings(max_examples=100, deadline=None)
def test_global_projection_roundtrip_to_a_centimetre(n, e):
    lat0, lon0 = -353632620, 1491652370
    lat, lon = ned_to_global(n, e, lat0, lon0)
    n2, e2 = global_to_ned(lat, lon, lat0, lon0)
    assert n2 == pytest.approx(n, abs=0.01)   # 1e-7 deg ~ 1.1 cm rounding
    assert e2 == pytest.approx(e, abs=0.01)

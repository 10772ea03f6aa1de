"""The rigid body, the mixer and the ground, checked against physics computed independently."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.pose import rotation_from_euler
from sitl.vehicle.dynamics import (Multirotor, euler_from_quaternion, quaternion_from_euler,
                                   rotation_from_quaternion)
from sitl.vehicle.params import GRAVITY_MPS2, VehicleParams

DT = 0.005
STILL = [0.0, 0.0, 0.0]
angles = st.floats(-math.pi * 0.999, math.pi * 0.999)


def airborne(params: VehicleParams, altitude_m: float = 10.0) -> Multirotor:
    body = Multirotor(params)
    body.p = [0.0, 0.0, -altitude_m]
    body.on_ground = False
    return body


def torques(body: Multirotor, motors: list[float]) -> tuple[float, float, float, float]:
    """Collective thrust and body torques of four motor thrusts, from the X geometry."""
    d = body.params.arm_length_m / math.sqrt(2)
    k = body.params.yaw_moment_per_thrust_m
    positions = [(d, d), (-d, -d), (d, -d), (-d, d)]  # (forward, right) of motors 1..4
    spin = [1, 1, -1, -1]                             # CCW motors 1, 2 push the body CW
    tx = sum(-y * t for (x, y), t in zip(positions, motors))
    ty = sum(x * t for (x, y), t in zip(positions, motors))
    tz = sum(s * k * t for s, t in zip(spin, motors))
    return sum(motors), tx, ty, tz


@settings(deadline=None)  # a loaded shared machine must not fail a pure-math property
@given(angles, st.floats(-1.5, 1.5), angles)
def test_quaternion_round_trip_and_rotation_match_the_shared_pose_convention(roll, pitch, yaw):
    q = quaternion_from_euler(roll, pitch, yaw)
    r2, p2, y2 = euler_from_quaternion(*q)
    assert math.isclose(r2, roll, abs_tol=1e-9) and math.isclose(p2, pitch, abs_tol=1e-9)
    assert math.isclose(y2, yaw, abs_tol=1e-9)
    expected = rotation_from_euler(roll, pitch, yaw)
    assert np.allclose(np.array(rotation_from_quaternion(q)).reshape(3, 3), expected, atol=1e-12)


def test_hover_thrust_balances_gravity_and_free_fall_accelerates_at_g():
    params = VehicleParams(drag_linear_ns_per_m=0.0, drag_quadratic_ns2_per_m2=0.0)
    body = airborne(params)
    hover = params.mass_kg * GRAVITY_MPS2 / 4
    body.motors = [hover] * 4
    for _ in range(200):
        body.step(DT, [hover] * 4, STILL, 0.5)
    assert max(abs(v) for v in body.v) < 1e-9 and abs(body.p[2] + 10.0) < 1e-9
    body = airborne(params)
    for _ in range(200):  # 1 s with motors off
        body.step(DT, [0.0] * 4, STILL, 0.5)
    assert math.isclose(body.v[2], GRAVITY_MPS2 * 1.0, rel_tol=1e-9)


def test_drag_pulls_towards_the_wind_velocity():
    params = VehicleParams()
    body = airborne(params)
    hover = params.mass_kg * GRAVITY_MPS2 / 4
    body.motors = [hover] * 4
    for _ in range(8000):  # 40 s in a 4 m/s easterly wind: several drag time constants
        body.step(DT, [hover] * 4, [0.0, 4.0, 0.0], 0.5)
    assert 3.9 < body.v[1] <= 4.0 and abs(body.v[0]) < 1e-9


@settings(max_examples=200, deadline=None)

def _push_of_first_step(params: VehicleParams, wind: list[float]) -> float:
    """The horizontal force [N] the wind puts on a hovering body at rest, from its first step."""
    body = airborne(params)
    hover = params.mass_kg * GRAVITY_MPS2 / 4
    body.motors = [hover] * 4
    body.step(DT, [hover] * 4, wind, 0.5)
    return body.v[1] * params.mass_kg / DT


def test_a_damping_over_the_ground_flies_as_before_in_still_air_and_the_wind_pushes_as_air():
    sih = VehicleParams.for_autopilot("px4")
    assert sih.drag_over_ground and sih.drag_linear_ns_per_m == 1.0
    bodies = [airborne(sih), airborne(replace(sih, drag_over_ground=False))]
    for body in bodies:
        body.v = [1.2, -0.7, 0.3]
        body.motors = [3.0, 2.0, 2.5, 2.2]
        for _ in range(400):  # 2 s of an uneven thrust: moving, turning, damped
            body.step(DT, [3.0, 2.0, 2.5, 2.2], STILL, 0.5)
    assert bodies[0].p == bodies[1].p and bodies[0].v == bodies[1].v  # bit for bit
    # In a 3 m/s wind: the 450-class airframe's drag, 0.15 * 3 + 0.02 * 9 = 0.63 N, not SIH's
    # 3 N (its damping of the ground velocity is not a drag through the air).
    assert math.isclose(_push_of_first_step(sih, [0.0, 3.0, 0.0]), 0.63, rel_tol=1e-9)
    airspeed = replace(sih, drag_over_ground=False)
    assert math.isclose(_push_of_first_step(airspeed, [0.0, 3.0, 0.0]), 3.0, rel_tol=1e-9)


def test_a_damping_over_the_ground_still_settles_at_the_wind_speed_less_the_damping():
    sih = VehicleParams.for_autopilot("px4")
    body = airborne(sih)
    hover = sih.mass_kg * GRAVITY_MPS2 / 4
    body.motors = [hover] * 4
    for _ in range(8000):  # 40 s drifting in a 3 m/s easterly
        body.step(DT, [hover] * 4, [0.0, 3.0, 0.0], 0.5)
    # Balance: SIH's 1.0 v = the airframe's drag at the airspeed 3 - v, less its (opposite)
    # drag at the ground speed v: 0.15 (3 - v) + 0.02 (3 - v)^2 + 0.15 v + 0.02 v^2.
    v = body.v[1]
    balance = 0.15 * (3 - v) + 0.02 * (3 - v) ** 2 + 0.15 * v + 0.02 * v * v - 1.0 * v
    assert 0.4 < v < 0.6 and abs(balance) < 1e-6
@given(st.floats(0.3, 0.7), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3),
       st.floats(-0.05, 0.05))
def test_mixer_reproduces_thrust_and_torques_within_capacity(frac, tx, ty, tz):
    body = Multirotor(VehicleParams())
    thrust = frac * 4 * body.params.max_motor_thrust_n
    got = torques(body, body.mix(thrust, tx, ty, tz))
    assert np.allclose(got, (thrust, tx, ty, tz), atol=1e-9)


def test_mixer_gives_up_yaw_before_roll_and_pitch_when_saturated():
    body = Multirotor(VehicleParams())
    thrust = 0.9 * 4 * body.params.max_motor_thrust_n
    motors = body.mix(thrust, 0.4, 0.0, 2.0)  # far more yaw than the motors can give
    assert all(0.0 <= m <= body.params.max_motor_thrust_n for m in motors)
    total, tx, ty, tz = torques(body, motors)
    assert math.isclose(tx, 0.4, rel_tol=1e-9) and abs(ty) < 1e-9
    assert 0 <= tz < 2.0


def test_torque_signs_follow_frd_roll_right_pitch_up_yaw_clockwise():
    params = VehicleParams()
    hover = params.mass_kg * GRAVITY_MPS2
    for axis, torque in ((0, (0.2, 0, 0)), (1, (0, 0.2, 0)), (2, (0, 0, 0.05))):
        body = airborne(params)
        cmds = body.mix(hover, *torque)
        for _ in range(40):
            body.step(DT, cmds, STILL, 1.0)
        assert body.w[axis] > 0.1
        assert euler_from_quaternion(*body.q)[axis] > 0.0


def test_ground_carries_a_resting_vehicle_and_records_touchdown_speed():
    params = VehicleParams()
    body = Multirotor(params)
    idle = 0.05 * params.max_motor_thrust_n
    for _ in range(100):
        body.step(DT, [idle] * 4, [3.0, 0.0, 0.0], 1.0)  # wind does not slide it either
    assert body.on_ground and body.p == [0.0, 0.0, 0.0] and body.v == [0.0, 0.0, 0.0]
    body = airborne(params, altitude_m=1.0)
    while not body.on_ground:
        body.step(DT, [0.0] * 4, STILL, 1.0)
    assert body.p[2] == 0.0
    assert math.isclose(body.touchdown_speed_mps, math.sqrt(2 * GRAVITY_MPS2 * 1.0), rel_tol=0.05)


def test_full_thrust_lifts_off_the_ground():
    params = VehicleParams()
    body = Multirotor(params)
    full = params.max_motor_thrust_n
    for _ in range(100):
        body.step(DT, [full] * 4, STILL, 0.2)
    assert not body.on_ground and body.p[2] < -0.1


def test_motor_lag_is_first_order():
    params = VehicleParams()
    body = airborne(params)
    alpha = 1.0 - math.exp(-DT / params.motor_time_constant_s)
    steps = round(params.motor_time_constant_s / DT)
    for _ in range(steps):
        body.step(DT, [1.0] * 4, STILL, alpha)
    assert math.isclose(body.motors[0], 1.0 - math.exp(-1.0), rel_tol=1e-6)

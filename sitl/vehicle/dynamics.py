"""6-DOF rigid-body quadrotor (X layout) in plain Python floats.

State (world NED, body FRD): position ``p`` [m], velocity ``v`` [m/s], attitude quaternion
``q`` = (w, x, y, z) rotating body vectors into the world, body rates ``w`` [rad/s] and the four
motor thrusts [N]. Forces: motor thrust along -z body, gravity, linear + quadratic drag on the
air-relative velocity (or, for a damping fitted to a simulator without air, on the ground
velocity with the wind's push added: ``VehicleParams.drag_over_ground``). Ground contact at
down = 0: the vehicle rests there (no bounce) until its thrust lifts it off. Integration:
semi-implicit Euler at the caller's fixed step.

Motor layout as PX4's quad X: 1 front-right and 2 rear-left spin CCW, 3 front-left and
4 rear-right spin CW.
"""

from __future__ import annotations

import math

from sitl.vehicle.params import GRAVITY_MPS2, VehicleParams


def euler_from_quaternion(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """ZYX Euler angles (roll, pitch, yaw) of a unit quaternion."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    pitch = math.asin(-1.0 if s < -1.0 else 1.0 if s > 1.0 else s)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> list[float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


def _drag(ax: float, ay: float, az: float, linear: float,
          quadratic: float) -> tuple[float, float, float]:
    """Linear + quadratic drag [N] against a velocity (ax, ay, az) through the air."""
    k = linear + quadratic * math.sqrt(ax * ax + ay * ay + az * az)
    return -k * ax, -k * ay, -k * az


def rotation_from_quaternion(q: list[float]) -> tuple[float, ...]:
    """R_WB as a flat row-major 9-tuple."""
    w, x, y, z = q
    return (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))


class Multirotor:
    """The rigid body, its motors and the ground. ``step`` advances by ``dt_s``."""

    def __init__(self, params: VehicleParams) -> None:
        self.params = params
        self._d = params.arm_length_m / math.sqrt(2.0)
        self._k = params.yaw_moment_per_thrust_m
        self._t_max = params.max_motor_thrust_n
        self.reset(0.0, 0.0, 0.0)

    def reset(self, north_m: float, east_m: float, yaw_rad: float) -> None:
        """At rest on the ground at (north, east), level, facing ``yaw_rad``, motors stopped."""
        self.p = [north_m, east_m, 0.0]
        self.v = [0.0, 0.0, 0.0]
        self.q = quaternion_from_euler(0.0, 0.0, yaw_rad)
        self.w = [0.0, 0.0, 0.0]
        self.motors = [0.0, 0.0, 0.0, 0.0]
        self.on_ground = True
        self.touchdown_speed_mps = 0.0

    def mix(self, thrust_n: float, tx: float, ty: float, tz: float) -> list[float]:
        """Motor thrusts for a collective thrust and body torques; roll/pitch win over yaw."""
        t4 = thrust_n * 0.25
        rx = tx / (4.0 * self._d)
        ry = ty / (4.0 * self._d)
        base = (t4 - rx + ry, t4 + rx - ry, t4 + rx + ry, t4 - rx - ry)
        yaw = tz / (4.0 * self._k)
        t_max = self._t_max
        # Yaw adds to motors 1, 2 and subtracts from 3, 4: shrink it to the headroom left.
        if yaw > 0:
            room = min(t_max - base[0], t_max - base[1], base[2], base[3])
        else:
            room = min(base[0], base[1], t_max - base[2], t_max - base[3])
        room = room if room > 0.0 else 0.0
        if abs(yaw) > room:
            yaw = room if yaw > 0 else -room
        cmds = [base[0] + yaw, base[1] + yaw, base[2] - yaw, base[3] - yaw]
        return [0.0 if c < 0.0 else t_max if c > t_max else c for c in cmds]

    def _drag_force(self, vx: float, vy: float, vz: float,
                    wind: list[float]) -> tuple[float, float, float]:
        """The air's force [N] on the airframe moving at ``v`` in ``wind`` (world NED)."""
        par = self.params
        if not par.drag_over_ground:
            return _drag(vx - wind[0], vy - wind[1], vz - wind[2], par.drag_linear_ns_per_m,
                         par.drag_quadratic_ns2_per_m2)
        fx, fy, fz = _drag(vx, vy, vz, par.drag_linear_ns_per_m, par.drag_quadratic_ns2_per_m2)
        if wind[0] or wind[1] or wind[2]:
            lin, quad = par.air_drag_linear_ns_per_m, par.air_drag_quadratic_ns2_per_m2
            still = _drag(vx, vy, vz, lin, quad)
            moving = _drag(vx - wind[0], vy - wind[1], vz - wind[2], lin, quad)
            fx, fy, fz = (fx + moving[0] - still[0], fy + moving[1] - still[1],
                          fz + moving[2] - still[2])
        return fx, fy, fz

    def step(self, dt: float, motor_cmds: list[float], wind: list[float], alpha: float) -> None:
        """Advance by ``dt``; ``alpha`` = 1 - exp(-dt / motor time constant)."""
        m = self.motors
        for i in range(4):
            m[i] += (motor_cmds[i] - m[i]) * alpha
        m1, m2, m3, m4 = m
        d, k = self._d, self._k
        thrust = m1 + m2 + m3 + m4
        tx = d * (-m1 + m2 + m3 - m4)
        ty = d * (m1 - m2 + m3 - m4)
        tz = k * (m1 + m2 - m3 - m4)

        par = self.params
        qw, qx, qy, qz = self.q
        # Third column of R_WB: the body z axis in the world.
        bzx = 2 * (qx * qz + qw * qy)
        bzy = 2 * (qy * qz - qw * qx)
        bzz = 1 - 2 * (qx * qx + qy * qy)
        vx, vy, vz = self.v
        fx, fy, fz = self._drag_force(vx, vy, vz, wind)
        inv_m = 1.0 / par.mass_kg
        acc_x = (-thrust * bzx + fx) * inv_m
        acc_y = (-thrust * bzy + fy) * inv_m
        acc_z = (-thrust * bzz + fz) * inv_m + GRAVITY_MPS2

        if self.on_ground:
            if acc_z < 0.0:
                self.on_ground = False  # thrust exceeds weight: lift off
            else:
                # Resting: the ground carries the weight, friction holds it, it sits level.
                self.v = [0.0, 0.0, 0.0]
                self.w = [0.0, 0.0, 0.0]
                roll, pitch, yaw = euler_from_quaternion(qw, qx, qy, qz)
                if roll or pitch:
                    self.q = quaternion_from_euler(0.0, 0.0, yaw)
                return
        vx += acc_x * dt
        vy += acc_y * dt
        vz += acc_z * dt
        p = self.p
        px, py, pz = p[0] + vx * dt, p[1] + vy * dt, p[2] + vz * dt
        if pz >= 0.0:
            self.touchdown_speed_mps = vz
            pz = 0.0
            vx = vy = vz = 0.0
            self.on_ground = True
        self.p = [px, py, pz]
        self.v = [vx, vy, vz]

        wx, wy, wz = self.w
        ixx, iyy, izz = par.inertia_xx_kgm2, par.inertia_yy_kgm2, par.inertia_zz_kgm2
        c = par.angular_damping_nms
        # Euler's equations, diagonal inertia: I w' = tau - w x (I w) - damping.
        wx += (tx - (izz - iyy) * wy * wz - c * wx) / ixx * dt
        wy += (ty - (ixx - izz) * wz * wx - c * wy) / iyy * dt
        wz += (tz - (iyy - ixx) * wx * wy - c * wz) / izz * dt
        self.w = [wx, wy, wz]
        h = 0.5 * dt
        nw = qw - h * (qx * wx + qy * wy + qz * wz)
        nx = qx + h * (qw * wx + qy * wz - qz * wy)
        ny = qy + h * (qw * wy - qx * wz + qz * wx)
        nz = qz + h * (qw * wz + qx * wy - qy * wx)
        n = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        self.q = [nw * n, nx * n, ny * n, nz * n]

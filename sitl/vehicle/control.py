"""PX4-like cascaded multicopter control: position -> velocity -> thrust vector/attitude -> rates.

Per axis, a setpoint gives a position (with optional velocity feed-forward) or a velocity; an
axis with neither holds zero velocity. Velocity limits (MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP/DN or a
mode's own, e.g. MPC_TKO_SPEED) clamp the position loop's output and velocity setpoints alike;
the tilt limit (MPC_TILTMAX_AIR) bounds the thrust vector as PX4 does, keeping vertical thrust
first. Auto modes also limit the velocity setpoint's rate of change (acceleration limits).
The attitude error is the geometric SO(3) error; yaw comes from an absolute yaw (slewed at
``yaw_slew_rad_s``) or a yaw rate that is integrated into the yaw setpoint, as PX4 does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.pose import wrap_angle
from sitl.vehicle.params import GRAVITY_MPS2, VehicleParams


@dataclass(slots=True)
class Setpoint:
    """What the flight mode asks of the controller (world NED, radians)."""

    pos: tuple[float | None, float | None, float | None] = (None, None, None)
    vel: tuple[float | None, float | None, float | None] = (None, None, None)
    yaw: float | None = None
    yaw_rate: float | None = None
    acc_ff: tuple[float, float] = (0.0, 0.0)  # horizontal acceleration feed-forward (ArduCopter)
    xy_pos_gain: float | None = None  # instead of the parameters' (ArduCopter's GUIDED path)
    xy_vel_max: float = math.inf
    up_max: float = math.inf
    down_max: float = math.inf
    yaw_slew_rad_s: float = math.inf
    # Auto modes ramp the velocity setpoint (PX4: MPC_ACC_HOR, MPC_ACC_UP_MAX, MPC_ACC_DOWN_MAX);
    # offboard setpoints pass unsmoothed, as in PX4.
    acc_hor_max: float = math.inf
    acc_up_max: float = math.inf
    acc_down_max: float = math.inf


class Controller:
    def __init__(self, params: VehicleParams) -> None:
        self.configure(params)
        self.reset(0.0)

    def configure(self, params: VehicleParams) -> None:
        """Use new limits and gains from the next update on."""
        self.params = params
        self._thrust_max = 4.0 * params.max_motor_thrust_n
        self._tan_tilt = math.tan(params.tilt_max_rad)

    def reset(self, yaw_rad: float) -> None:
        """Forget integrators; the velocity setpoint starts from rest."""
        self.yaw_sp = yaw_rad
        self._int = [0.0, 0.0, 0.0]
        self.vel_sp = [0.0, 0.0, 0.0]
        self.climb_intent_mps = 0.0

    def _ramp(self, vsp: list[float], sp: Setpoint, dt: float) -> None:
        """Limit how fast the velocity setpoint may change (in place)."""
        prev = self.vel_sp
        dx, dy = vsp[0] - prev[0], vsp[1] - prev[1]
        step = sp.acc_hor_max * dt
        h = math.hypot(dx, dy)
        if h > step:
            vsp[0] = prev[0] + dx * step / h
            vsp[1] = prev[1] + dy * step / h
        dz = vsp[2] - prev[2]
        up, down = sp.acc_up_max * dt, sp.acc_down_max * dt
        # Speeding up towards the ground or braking a climb is a downward acceleration.
        vsp[2] = prev[2] + (-up if dz < -up else down if dz > down else dz)

    def update(self, dt: float, sp: Setpoint, pos: list[float], vel: list[float],
               q: list[float], w: list[float]) -> tuple[float, float, float, float]:
        """Collective thrust [N] and body torques [N m] for this step."""
        par = self.params
        # --- position -> velocity setpoint ---
        xy_gain = par.xy_pos_gain if sp.xy_pos_gain is None else sp.xy_pos_gain
        gains = (xy_gain, xy_gain, par.z_pos_gain)
        vsp = [0.0, 0.0, 0.0]
        for i in range(3):
            target = sp.pos[i]
            ff = sp.vel[i]
            if target is not None:
                vsp[i] = gains[i] * (target - pos[i]) + (ff if ff is not None else 0.0)
            elif ff is not None:
                vsp[i] = ff
        xy_max = min(par.xy_vel_max_mps, sp.xy_vel_max)
        h = math.hypot(vsp[0], vsp[1])
        if h > xy_max:
            vsp[0] *= xy_max / h
            vsp[1] *= xy_max / h
        up = min(par.z_vel_max_up_mps, sp.up_max)
        down = min(par.z_vel_max_down_mps, sp.down_max)
        vsp[2] = -up if vsp[2] < -up else down if vsp[2] > down else vsp[2]
        self.climb_intent_mps = -vsp[2]  # before ramping: what the mode asks for
        if sp.acc_hor_max < math.inf or sp.acc_up_max < math.inf or sp.acc_down_max < math.inf:
            self._ramp(vsp, sp, dt)
        self.vel_sp = vsp

        # --- velocity -> acceleration (PI) -> specific-force vector ---
        it = self._int
        ex, ey, ez = vsp[0] - vel[0], vsp[1] - vel[1], vsp[2] - vel[2]
        ax = par.xy_vel_gain * ex + it[0] + sp.acc_ff[0]
        ay = par.xy_vel_gain * ey + it[1] + sp.acc_ff[1]
        az = par.z_vel_gain * ez + it[2]
        fz = az - GRAVITY_MPS2
        f_max = self._thrust_max / par.mass_kg
        f_min = par.thrust_min_fraction * f_max
        saturated = False
        if fz > -f_min:
            fz, saturated = -f_min, True
        elif fz < -f_max:
            fz, saturated = -f_max, True
        fh_max = min(-fz * self._tan_tilt, math.sqrt(max(f_max * f_max - fz * fz, 0.0)))
        fh = math.hypot(ax, ay)
        if fh > fh_max:
            ax *= fh_max / fh
            ay *= fh_max / fh
            saturated = True
        if not saturated:  # anti-windup: integrate only while the output is unclamped
            it[0] += par.xy_vel_integral * ex * dt
            it[1] += par.xy_vel_integral * ey * dt
            it[2] += par.z_vel_integral * ez * dt

        # --- yaw setpoint ---
        yaw_ff = 0.0
        if sp.yaw is not None:
            err = wrap_angle(sp.yaw - self.yaw_sp)
            step = sp.yaw_slew_rad_s * dt
            move = err if abs(err) <= step else math.copysign(step, err)
            self.yaw_sp = wrap_angle(self.yaw_sp + move)
        elif sp.yaw_rate is not None:
            lim = par.yaw_rate_max_rad_s
            yaw_ff = -lim if sp.yaw_rate < -lim else lim if sp.yaw_rate > lim else sp.yaw_rate
            self.yaw_sp = wrap_angle(self.yaw_sp + yaw_ff * dt)

        # --- desired attitude from thrust direction and yaw ---
        norm = math.sqrt(ax * ax + ay * ay + fz * fz)
        zx, zy, zz = -ax / norm, -ay / norm, -fz / norm
        cy, sy = math.cos(self.yaw_sp), math.sin(self.yaw_sp)
        # y_b = z_b x x_c with x_c = (cy, sy, 0); x_b = y_b x z_b
        yx, yy, yz = -zz * sy, zz * cy, zx * sy - zy * cy
        n = math.sqrt(yx * yx + yy * yy + yz * yz)
        yx, yy, yz = yx / n, yy / n, yz / n
        xx, xy, xz = yy * zz - yz * zy, yz * zx - yx * zz, yx * zy - yy * zx

        qw, qx, qy, qz = q
        r00, r01, r02 = (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz),
                         2 * (qx * qz + qw * qy))
        r10, r11, r12 = (2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz),
                         2 * (qy * qz - qw * qx))
        r20, r21, r22 = (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx),
                         1 - 2 * (qx * qx + qy * qy))
        # E = R_d^T R; columns of R_d are x_b, y_b, z_b. e_R = vee(E - E^T) / 2.
        e21 = zx * r01 + zy * r11 + zz * r21
        e12 = yx * r02 + yy * r12 + yz * r22
        e02 = xx * r02 + xy * r12 + xz * r22
        e20 = zx * r00 + zy * r10 + zz * r20
        e10 = yx * r00 + yy * r10 + yz * r20
        e01 = xx * r01 + xy * r11 + xz * r21
        er_x, er_y, er_z = 0.5 * (e21 - e12), 0.5 * (e02 - e20), 0.5 * (e10 - e01)

        # --- attitude -> rates -> torques ---
        rp_max, y_max = par.roll_pitch_rate_max_rad_s, par.yaw_rate_max_rad_s
        p_sp = -par.roll_pitch_att_gain * er_x
        q_sp = -par.roll_pitch_att_gain * er_y
        r_sp = -par.yaw_att_gain * er_z + yaw_ff * r22
        p_sp = -rp_max if p_sp < -rp_max else rp_max if p_sp > rp_max else p_sp
        q_sp = -rp_max if q_sp < -rp_max else rp_max if q_sp > rp_max else q_sp
        r_sp = -y_max if r_sp < -y_max else y_max if r_sp > y_max else r_sp
        tx = par.inertia_xx_kgm2 * par.roll_pitch_rate_gain * (p_sp - w[0])
        ty = par.inertia_yy_kgm2 * par.roll_pitch_rate_gain * (q_sp - w[1])
        tz = par.inertia_zz_kgm2 * par.yaw_rate_gain * (r_sp - w[2])
        # Collective thrust: the specific force projected on the current body z axis.
        thrust = -par.mass_kg * (ax * r02 + ay * r12 + fz * r22)
        return (thrust if thrust > 0.0 else 0.0), tx, ty, tz

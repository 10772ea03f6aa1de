"""The vehicle's MAVLink 2 endpoint (pymavlink, common dialect); pymavlink stays in this module.

``poll`` drains every datagram waiting on the link and acts on it; ``send_due`` sends the
telemetry whose time has come in simulated time (``time_boot_ms`` is simulated time). Streams
start at the rates of :mod:`sitl.vehicle.streams` (PX4 v1.16's offboard link by default; the
ArduPilot personality streams only HEARTBEAT until SET_MESSAGE_INTERVAL or REQUEST_DATA_STREAM
asks). Malformed, unknown and unhandled messages are counted in ``stats`` and otherwise ignored.

The endpoint reads the vehicle through a small surface: ``time_s``, ``commander``, ``params``,
``personality``, ``param_table``, ``rangefinder_params``, ``home``, ``estimated_position_ned``,
``estimated_velocity_ned``, ``attitude_quaternion``, ``attitude_euler``, ``body_rates``,
``range_m``, ``on_ground``, ``set_param``, ``broadcast_heartbeat``.
"""

from __future__ import annotations

import logging
import math
import struct
from collections import Counter
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mavlink2

from sitl.geo import GeoPoint, geo_from_ned
from sitl.vehicle.commander import Result
from sitl.vehicle.personality import px4_custom_mode
from sitl.vehicle.range_sensor import distance_sensor_cm
from sitl.vehicle.setpoints import resolve_target
from sitl.vehicle.streams import DEFAULT_REQUESTED_RATES_HZ
from sitl.vehicle.transport import TcpServerLink, UdpLink

if TYPE_CHECKING:
    from sitl.vehicle.vehicle import SimulatedVehicle

logger = logging.getLogger(__name__)

# REQUEST_DATA_STREAM groups (ArduPilot's), by MAV_DATA_STREAM id.
_DATA_STREAM_GROUPS = {
    mavlink2.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "EXTENDED_SYS_STATE"),
    mavlink2.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    mavlink2.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE",),
    mavlink2.MAV_DATA_STREAM_EXTRA2: ("ATTITUDE_QUATERNION",),
    mavlink2.MAV_DATA_STREAM_EXTRA3: ("DISTANCE_SENSOR", "ALTITUDE", "HOME_POSITION"),
}

_RESULTS = {
    Result.ACCEPTED: mavlink2.MAV_RESULT_ACCEPTED,
    Result.DENIED: mavlink2.MAV_RESULT_DENIED,
    Result.TEMPORARILY_REJECTED: mavlink2.MAV_RESULT_TEMPORARILY_REJECTED,
    Result.FAILED: mavlink2.MAV_RESULT_FAILED,
    Result.UNSUPPORTED: mavlink2.MAV_RESULT_UNSUPPORTED,
}
_FORCE_MAGIC = 21196
_INT32_MAX = 2**31 - 1
_SENSORS = (mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG
            | mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | mavlink2.MAV_SYS_STATUS_SENSOR_GPS | mavlink2.MAV_SYS_STATUS_SENSOR_LASER_POSITION
            | mavlink2.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
            | mavlink2.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
            | mavlink2.MAV_SYS_STATUS_SENSOR_YAW_POSITION
            | mavlink2.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
            | mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
            | mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mavlink2.MAV_SYS_STATUS_AHRS
            | mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY)
_PREARM = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
_CAPABILITIES = (mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                 | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                 | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                 | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET)


def _as_int(value: float) -> int:
    """A float command parameter as an int; NaN/inf (\"unset\") become -1, matching nothing."""
    return int(value) if math.isfinite(value) else -1


def _param_name(raw: str | bytes) -> str:
    text = raw.decode("ascii", "replace") if isinstance(raw, bytes) else raw
    return text.split("\x00", 1)[0]


class MavlinkEndpoint:
    def __init__(self, vehicle: "SimulatedVehicle", link: UdpLink | TcpServerLink,
                 stream_rates_hz: Mapping[str, float],
                 system_id: int = 1, component_id: int = 1) -> None:
        self._v = vehicle
        self._link = link
        self._px4 = vehicle.personality.name == "px4"
        self._mav = mavlink2.MAVLink(link, srcSystem=system_id, srcComponent=component_id)
        # PX4's link carries more than the autopilot (DESIGN): a gimbal component's HEARTBEAT,
        # and gimbal-manager COMMAND_LONGs to component 0 at touchdown. Clients must ignore them.
        self._px4_quirks = self._px4 and vehicle.params.mimic_px4_link_quirks
        self._gimbal = mavlink2.MAVLink(link, srcSystem=system_id,
                                        srcComponent=mavlink2.MAV_COMP_ID_GIMBAL)
        self._was_landed = True
        self.system_id, self.component_id = system_id, component_id
        self.stats: Counter[str] = Counter()
        self._stream_connection = -1
        self._stream_parser = None
        self._default_rates = dict(stream_rates_hz)
        self._senders: dict[str, Callable[[], None]] = {
            "HEARTBEAT": self._send_heartbeat, "SYS_STATUS": self._send_sys_status,
            "EXTENDED_SYS_STATE": self._send_extended_sys_state, "ATTITUDE": self._send_attitude,
            "ATTITUDE_QUATERNION": self._send_attitude_quaternion,
            "GLOBAL_POSITION_INT": self._send_global_position,
            "LOCAL_POSITION_NED": self._send_local_position,
            "DISTANCE_SENSOR": self._send_distance_sensor, "ALTITUDE": self._send_altitude,
            "HOME_POSITION": self._send_home_position,
            "HIL_STATE_QUATERNION": self._send_hil_state_quaternion,
            "SIM_STATE": self._send_sim_state,
            "AUTOPILOT_VERSION": self._send_autopilot_version,
        }
        # Only what this personality has: PX4's ground truth is HIL_STATE_QUATERNION,
        # ArduPilot SITL's is SIM_STATE; asking for the other one is UNSUPPORTED, as there.
        self._ids = {name: getattr(mavlink2, f"MAVLINK_MSG_ID_{name}") for name in self._senders
                     if name in self._default_rates or name == "AUTOPILOT_VERSION"}
        self._interval_s: dict[str, float] = {}
        self._next_due: dict[str, float] = {}
        for name, hz in self._default_rates.items():
            self._set_interval(name, 1.0 / hz if hz > 0 else math.inf)

    # ------------------------------------------------------------------ streams
    def _set_interval(self, name: str, interval_s: float) -> None:
        self._interval_s[name] = interval_s
        self._next_due[name] = self._v.time_s if math.isfinite(interval_s) else math.inf

    def send_due(self) -> None:
        """Send every stream whose next time has come (simulated time)."""
        if self._px4_quirks:
            self._gimbal_commands_at_touchdown()
        now = self._v.time_s + 1e-9
        for name, due in self._next_due.items():
            if due <= now:
                interval = self._interval_s[name]
                # Keep the phase, but never send a burst after a gap.
                self._next_due[name] = max(due + interval, now - 1e-9)
                self._send(name)

    def send_heartbeat(self) -> None:
        self._send("HEARTBEAT")

    def _send(self, name: str) -> None:
        if name == "LOCAL_POSITION_NED" and not self._v.commander.position_valid(self._v.time_s):
            return
        self._senders[name]()
        self.stats["sent"] += 1

    # ------------------------------------------------------------------ inbound
    def _new_parser(self) -> Any:
        parser = mavlink2.MAVLink(None, self.system_id, self.component_id)
        parser.robust_parsing = True
        return parser

    def poll(self) -> None:
        stream = self._link.is_stream
        received = self._link.receive_all()
        if stream and self._stream_connection != self._link.connection_count:
            self._stream_connection = self._link.connection_count
            self._stream_parser = self._new_parser()  # a new client starts a new byte stream
        for datagram in received:
            # A datagram holds whole packets: a fresh parser keeps a truncated one from
            # swallowing the next datagram's packets. A TCP stream needs one parser.
            parser = self._stream_parser if stream else self._new_parser()
            try:
                messages = parser.parse_buffer(datagram) or []
            except Exception:  # pymavlink raises bare MAVErrors on garbage: never fatal
                self.stats["malformed"] += 1
                logger.debug("undecodable datagram of %d bytes", len(datagram), exc_info=True)
                continue
            for msg in messages:
                self._dispatch(msg)

    def _dispatch(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.stats["malformed"] += 1
            return
        if kind.startswith("UNKNOWN"):
            self.stats["unknown"] += 1
            return
        self.stats["received"] += 1
        handler = self._HANDLERS.get(kind)
        if handler is None:
            self.stats["ignored"] += 1
            self.stats[f"ignored.{kind}"] += 1
            return
        target_sys = getattr(msg, "target_system", 0)
        target_comp = getattr(msg, "target_component", 0)
        if target_sys not in (0, self.system_id) or target_comp not in (0, self.component_id):
            self.stats["not_for_us"] += 1
            return
        try:
            handler(self, msg)
        except (ValueError, TypeError, OverflowError, struct.error) as exc:
            # Field values no client should send (e.g. out-of-range numbers): drop, never die.
            self.stats["malformed"] += 1
            logger.warning("dropped a %s the vehicle could not act on: %s", kind, exc)

    def _on_command_long(self, msg: Any) -> None:
        params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                  msg.param7]
        self._command(msg, msg.command, params)

    def _on_command_int(self, msg: Any) -> None:
        params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.x / 1e7, msg.y / 1e7,
                  msg.z]
        self._command(msg, msg.command, params)

    def _command(self, msg: Any, command: int, p: list[float]) -> None:
        self.stats["commands"] += 1
        try:
            result = self._execute(command, p)
        except (ValueError, OverflowError, struct.error) as exc:
            # Parameters no autopilot could use: refuse, but always answer.
            logger.warning("command %d with parameters %s failed: %s", command, p, exc)
            self.stats["malformed"] += 1
            result = Result.FAILED
        logger.debug("command %d %s -> %s", command, p, result)
        self._mav.command_ack_send(command, _RESULTS[result], 0, 0, msg.get_srcSystem(),
                                   msg.get_srcComponent())
        if command in (mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM) \
                and result is Result.ACCEPTED:
            self._v.broadcast_heartbeat()  # as PX4 does: the new state is visible at once

    def _execute(self, command: int, p: list[float]) -> Result:
        v, c, now = self._v, self._v.commander, self._v.time_s
        if command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            force = p[1] == _FORCE_MAGIC
            return c.arm(now, force) if p[0] >= 0.5 else c.disarm(now, force)
        if command == mavlink2.MAV_CMD_NAV_TAKEOFF:
            altitude = p[6] if math.isfinite(p[6]) else None
            if altitude is not None and self._px4:
                altitude -= v.params.home_alt_amsl_m  # PX4: param7 is AMSL
            yaw = math.radians(p[3]) if math.isfinite(p[3]) else None
            return c.takeoff(now, altitude, yaw)
        if command == mavlink2.MAV_CMD_NAV_LAND:
            return c.land(now)
        if command == mavlink2.MAV_CMD_DO_SET_MODE:
            return self._set_mode(_as_int(p[0]), p[1], p[2])
        if command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_message_interval(_as_int(p[0]), p[1])
        if command == mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL:
            name = self._name_of(_as_int(p[0]))
            if name is None:
                return Result.UNSUPPORTED
            interval_us = self._interval_s.get(name, math.inf) * 1e6
            self._mav.message_interval_send(
                _as_int(p[0]), min(int(interval_us), _INT32_MAX) if math.isfinite(interval_us)
                else -1)
            return Result.ACCEPTED
        if command == mavlink2.MAV_CMD_REQUEST_MESSAGE:
            name = self._name_of(_as_int(p[0]))
            if name is None:
                return Result.UNSUPPORTED
            self._send(name)
            return Result.ACCEPTED
        if command == mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._send("AUTOPILOT_VERSION")
            return Result.ACCEPTED
        self.stats["unsupported_commands"] += 1
        self.stats[f"unsupported_command.{command}"] += 1
        return Result.UNSUPPORTED

    def _set_mode(self, base_mode: int, main: float, sub: float) -> Result:
        if not base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED or not math.isfinite(main):
            return Result.DENIED
        if self._px4:
            sub_mode = int(sub) & 0xFF if math.isfinite(sub) else 0
            custom = px4_custom_mode(_as_int(main) & 0xFF, sub_mode)
        else:
            custom = _as_int(main)
        name = self._v.personality.mode_name(custom)
        return self._v.commander.set_mode(self._v.time_s, name)

    def _name_of(self, message_id: int) -> str | None:
        for name, mid in self._ids.items():
            if mid == message_id:
                return name
        return None

    def _set_message_interval(self, message_id: int, interval_us: float) -> Result:
        name = self._name_of(message_id)
        if name is None or name == "AUTOPILOT_VERSION":
            return Result.UNSUPPORTED
        if not math.isfinite(interval_us):
            return Result.DENIED
        if interval_us == 0:  # back to the default rate
            hz = self._default_rates[name] or DEFAULT_REQUESTED_RATES_HZ[name]
            self._set_interval(name, 1.0 / hz)
        elif interval_us < 0:
            self._set_interval(name, math.inf)
        else:
            self._set_interval(name, interval_us / 1e6)
        return Result.ACCEPTED

    def _on_set_mode(self, msg: Any) -> None:
        self.stats["commands"] += 1
        if self._px4:
            main, sub = (msg.custom_mode >> 16) & 0xFF, (msg.custom_mode >> 24) & 0xFF
            result = self._set_mode(msg.base_mode, main, sub)
            command = mavlink2.MAV_CMD_DO_SET_MODE
        else:
            result = self._set_mode(msg.base_mode, msg.custom_mode, 0)
            command = mavlink2.MAVLINK_MSG_ID_SET_MODE  # ArduPilot ACKs with the message id
        self._mav.command_ack_send(command, _RESULTS[result], 0, 0, msg.get_srcSystem(),
                                   msg.get_srcComponent())

    def _on_request_data_stream(self, msg: Any) -> None:
        if msg.req_stream_id == mavlink2.MAV_DATA_STREAM_ALL:
            names = [n for group in _DATA_STREAM_GROUPS.values() for n in group]
        else:
            names = list(_DATA_STREAM_GROUPS.get(msg.req_stream_id, ()))
        for name in names:
            on = msg.start_stop and msg.req_message_rate > 0
            self._set_interval(name, 1.0 / msg.req_message_rate if on else math.inf)

    def _on_set_position_target_local_ned(self, msg: Any) -> None:
        v = self._v
        target = resolve_target(
            msg.coordinate_frame, msg.type_mask, (msg.x, msg.y, msg.z),
            (msg.vx, msg.vy, msg.vz), msg.yaw, msg.yaw_rate,
            v.estimated_position_ned, v.attitude_euler[2], v.time_s)
        if target is None:
            self.stats["rejected_setpoints"] += 1
            return
        v.commander.set_target(target)

    def _send_param(self, index: int) -> None:
        table = self._v.param_table
        spec = table.specs[index]
        self._mav.param_value_send(spec.name.encode(), spec.read(self._v.params),
                                   mavlink2.MAV_PARAM_TYPE_REAL32, len(table), index)

    def _on_param_request_list(self, msg: Any) -> None:
        for index in range(len(self._v.param_table)):
            self._send_param(index)

    def _on_param_request_read(self, msg: Any) -> None:
        found = self._v.param_table.find(_param_name(msg.param_id), msg.param_index)
        if found is not None:
            self._send_param(found[0])
        else:
            self.stats["unknown_params"] += 1

    def _on_param_set(self, msg: Any) -> None:
        name = _param_name(msg.param_id)
        found = self._v.param_table.find(name, -1)
        if found is None:
            self.stats["unknown_params"] += 1
            return
        try:
            self._v.set_param(name, msg.param_value)
        except ValueError as exc:
            logger.warning("PARAM_SET %s=%s refused: %s", name, msg.param_value, exc)
        self._send_param(found[0])  # the value now in force: the client sees a refusal

    def _on_heartbeat(self, msg: Any) -> None:
        self.stats["peer_heartbeats"] += 1

    def _on_ping(self, msg: Any) -> None:
        if msg.target_system == 0:  # a request: echo it back to the sender, as PX4 does
            self._mav.ping_send(msg.time_usec, msg.seq, msg.get_srcSystem(),
                                msg.get_srcComponent())

    def _on_timesync(self, msg: Any) -> None:
        if msg.tc1 == 0:  # a request: answer with our (simulated) clock
            self._mav.timesync_send(int(self._v.time_s * 1e9), msg.ts1)

    _HANDLERS: dict[str, Callable[["MavlinkEndpoint", Any], None]] = {
        "COMMAND_LONG": _on_command_long,
        "COMMAND_INT": _on_command_int,
        "SET_MODE": _on_set_mode,
        "REQUEST_DATA_STREAM": _on_request_data_stream,
        "SET_POSITION_TARGET_LOCAL_NED": _on_set_position_target_local_ned,
        "TIMESYNC": _on_timesync,
        "HEARTBEAT": _on_heartbeat,
        "PARAM_REQUEST_LIST": _on_param_request_list,
        "PARAM_REQUEST_READ": _on_param_request_read,
        "PARAM_SET": _on_param_set,
        "PING": _on_ping,
    }

    # ------------------------------------------------------------------ telemetry
    def _boot_ms(self) -> int:
        return int(self._v.time_s * 1000.0) & 0xFFFFFFFF

    def _send_heartbeat(self) -> None:
        c = self._v.commander
        base = (mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                | mavlink2.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED)
        if c.armed:
            base |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        if c.mode.startswith("AUTO") or c.mode == "LAND":
            base |= mavlink2.MAV_MODE_FLAG_AUTO_ENABLED
        autopilot = (mavlink2.MAV_AUTOPILOT_PX4 if self._px4
                     else mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA)
        state = mavlink2.MAV_STATE_ACTIVE if c.armed else mavlink2.MAV_STATE_STANDBY
        self._mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, autopilot, base,
                                 self._v.personality.custom_mode(c.mode), state)
        if self._px4_quirks:
            self._gimbal.heartbeat_send(mavlink2.MAV_TYPE_GIMBAL, mavlink2.MAV_AUTOPILOT_INVALID,
                                        0, 0, mavlink2.MAV_STATE_ACTIVE)

    def _gimbal_commands_at_touchdown(self) -> None:
        landed = self._v.commander.landed
        if landed and not self._was_landed:
            nan = float("nan")
            self._mav.command_long_send(self.system_id, 0,
                                        mavlink2.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0,
                                        0.0, 0.0, nan, nan, 0, 0, 0)
            self._mav.command_long_send(self.system_id, 0,
                                        mavlink2.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, 0,
                                        -1, -1, -1, -1, 0, 0, 0)
        self._was_landed = landed

    def _send_sys_status(self) -> None:
        ready = self._v.commander.ready_to_arm(self._v.time_s)
        health = _SENSORS | (_PREARM if ready else 0)
        self._mav.sys_status_send(_SENSORS | _PREARM, _SENSORS | _PREARM, health, 200, 16200, -1,
                                  90, 0, 0, 0, 0, 0, 0)

    def _send_extended_sys_state(self) -> None:
        self._mav.extended_sys_state_send(mavlink2.MAV_VTOL_STATE_UNDEFINED,
                                          int(self._v.commander.landed_state))

    def _send_attitude(self) -> None:
        roll, pitch, yaw = self._v.attitude_euler
        p, q, r = self._v.body_rates
        self._mav.attitude_send(self._boot_ms(), roll, pitch, yaw, p, q, r)

    def _send_attitude_quaternion(self) -> None:
        w, x, y, z = self._v.attitude_quaternion
        p, q, r = self._v.body_rates
        self._mav.attitude_quaternion_send(self._boot_ms(), w, x, y, z, p, q, r)

    def _send_local_position(self) -> None:
        x, y, z = self._v.estimated_position_ned
        vx, vy, vz = self._v.estimated_velocity_ned
        self._mav.local_position_ned_send(self._boot_ms(), x, y, z, vx, vy, vz)

    def _latlon_e7(self, north: float, east: float) -> tuple[int, int]:
        point = geo_from_ned(north, east, 0.0, self._v.geo_origin)
        return int(round(point.lat_deg * 1e7)), int(round(point.lon_deg * 1e7))

    def _send_global_position(self) -> None:
        x, y, z = self._v.estimated_position_ned
        vx, vy, vz = self._v.estimated_velocity_ned
        lat, lon = self._latlon_e7(x, y)
        amsl_mm = int(round((self._v.params.home_alt_amsl_m - z) * 1000.0))
        hdg = int(round(math.degrees(self._v.attitude_euler[2]) * 100.0)) % 36000

        def cm_s(value: float) -> int:
            return max(-32768, min(32767, int(round(value * 100.0))))

        self._mav.global_position_int_send(self._boot_ms(), lat, lon, amsl_mm,
                                           int(round(-z * 1000.0)), cm_s(vx), cm_s(vy), cm_s(vz),
                                           hdg)

    def _send_home_position(self) -> None:
        par, home = self._v.params, self._v.home
        lat, lon = self._latlon_e7(home.north_m, home.east_m)
        self._mav.home_position_send(lat, lon, int(round(par.home_alt_amsl_m * 1000.0)),
                                     home.north_m, home.east_m, 0.0, [1.0, 0.0, 0.0, 0.0],
                                     0.0, 0.0, 0.0,
                                     int(self._v.time_s * 1e6))

    def _send_hil_state_quaternion(self) -> None:
        """PX4 SITL's ground truth: the simulated body's true attitude, position and velocity."""
        v = self._v
        pose = v.pose
        point = geo_from_ned(pose.north_m, pose.east_m, pose.down_m, v.geo_origin)
        p, q, r = v.body_rates

        def cm_s(value: float) -> int:
            return max(-32768, min(32767, int(round(value * 100.0))))

        vn, ve, vd = v.velocity_ned
        self._mav.hil_state_quaternion_send(
            int(v.time_s * 1e6), list(v.attitude_quaternion), p, q, r,
            int(round(point.lat_deg * 1e7)), int(round(point.lon_deg * 1e7)),
            int(round(point.alt_amsl_m * 1000.0)), cm_s(vn), cm_s(ve), cm_s(vd), 0, 0, 0, 0, 0)

    def _send_sim_state(self) -> None:
        """ArduPilot SITL's ground truth (SIM_STATE, common dialect)."""
        v = self._v
        pose = v.pose
        point = geo_from_ned(pose.north_m, pose.east_m, pose.down_m, v.geo_origin)
        w, x, y, z = v.attitude_quaternion
        p, q, r = v.body_rates
        vn, ve, vd = v.velocity_ned
        self._mav.sim_state_send(
            w, x, y, z, pose.roll_rad, pose.pitch_rad, pose.yaw_rad, 0.0, 0.0, 0.0, p, q, r,
            point.lat_deg, point.lon_deg, point.alt_amsl_m, 0.0, 0.0, vn, ve, vd,
            int(round(point.lat_deg * 1e7)), int(round(point.lon_deg * 1e7)))

    def _send_distance_sensor(self) -> None:
        v = self._v
        current = distance_sensor_cm(v.range_m(), ever_airborne=v.commander.ever_airborne,
                                     on_ground=v.on_ground, px4_quirks=self._px4)
        limits = v.rangefinder_params
        self._mav.distance_sensor_send(self._boot_ms(), int(round(limits.min_m * 100)),
                                       int(round(limits.max_m * 100)), current,
                                       mavlink2.MAV_DISTANCE_SENSOR_LASER, 0,
                                       mavlink2.MAV_SENSOR_ROTATION_PITCH_270, 255)

    def _send_altitude(self) -> None:
        v = self._v
        local = -v.estimated_position_ned[2]
        amsl = v.params.home_alt_amsl_m + local
        clearance = v.range_m()
        self._mav.altitude_send(int(v.time_s * 1e6), amsl, amsl, local, local, float("nan"),
                                clearance if clearance is not None else float("nan"))

    def _send_autopilot_version(self) -> None:
        if self._px4:
            version = (1 << 24) | (16 << 16) | (0 << 8) | mavlink2.FIRMWARE_VERSION_TYPE_OFFICIAL
        else:
            version = (4 << 24) | (8 << 16) | (0 << 8) | mavlink2.FIRMWARE_VERSION_TYPE_DEV
        self._mav.autopilot_version_send(_CAPABILITIES, version, 0, 0, 0, [0] * 8, [0] * 8,
                                         [0] * 8, 0, 0, 0x48494C4C414E44)

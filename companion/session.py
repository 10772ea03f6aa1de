"""One landing trial, the paper's procedure (DESIGN.md), through the whole stack.

Take off, fly to the start pose and yaw, hover, start offboard, trigger the DUT (``T111`` until
``t:1``), then run the control loop until the DUT says ``l:`` and the autopilot has landed. Each
cycle renders the camera at the vehicle's pose, measures the range, hands both to the DUT and
streams the DUT's setpoint, checked by the safety layer, to the autopilot. Whatever happens (an
exception, Ctrl-C, a dead link), the vehicle is left holding or landing, never flying on.
"""

from __future__ import annotations

import bisect
import logging
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from companion import start_hold
from companion.blind_hold import DAMPING as BLIND_HOLD_DAMPING
from companion.blind_hold import GAIN_PER_S as BLIND_HOLD_GAIN
from companion.blind_hold import BlindHold
from companion.campaign.starts import StartPose
from companion.clock import LockstepClock, Ticker
from companion.dut_link import DutLinkError, DutReply, DutTimeoutError
from companion.faults import parse_faults
from companion.fc import FlightControllerError, LandedState, Telemetry
from companion.gimbal import DEADBAND_DEG, ElectronicGimbal
from companion.ground_flow import GroundFlow
from companion.live import LiveFeed, LiveSample, PadView, ViewSink
from companion.result import (CRASH, FAILURE, GEOFENCE, LINK_LOST, OFF_PAD, PAD_LOST, SUCCESS,
                              TIMEOUT, LandingResult, TrajectorySample)
from companion.rig import Rig, RigConfig, RigStartError, open_rig
from companion.safety import (SafetyConfig, Setpoint, SetpointWatchdog, WatchdogState, clamp,
                              geofence_violation)
from companion.world_pose import ESTIMATE, GROUND_TRUTH
from sitl.pose import Pose, wrap_angle
from sitl.rangefinder import Rangefinder
from zynq.controller import ALIGN, DESCEND, LANDED  # the DUT's stages, as the live view names them

log = logging.getLogger(__name__)

Progress = Callable[[str], None]
DISTANCE_FRESH_S = 0.5  # a DISTANCE_SENSOR older than this: the autopilot stopped publishing it
# The protocol does not carry the DUT's stage, so the live view reads it from the setpoints: down
# faster than this, descending; up faster than this, climbing as it does when it gives the
# descent up (shown as align); between the two the stage stays as it was, since the DUT holds its
# height both while aligning and while waiting at H_L.
STAGE_SPEED_M_S = 0.1
BLIND_PERIOD_S = 0.02  # the blind last metre streams its setpoints at 50 Hz
ATTITUDES_KEPT = 250  # the autopilot's attitudes kept to match a delayed frame (seconds' worth)
WARM_HEIGHTS_M = (8.0, 6.0, 4.5, 3.2, 2.4, 1.8, 1.4, 1.1, 0.9, 0.7)  # of the world warm-up
RIG_RETRIES = 2  # fresh SITLs a trial may get when its rig fails before the landing begins


@dataclass(frozen=True, slots=True)
class SessionConfig:
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    hover_before_trigger_s: float = 1.0
    # Pad out of the camera's view this long -> failure. Long enough for the DUT's search
    # (zynq/controller.py: hold 2 s, then climb at 0.5 m/s; 13 s of climb widen the view's
    # short half by about 3.6 m), which finds a pad a drifting fly-to-start left out of view.
    pad_lost_s: float = 15.0
    hold_before_land_s: float = 2.0  # after an abort: hold this long, then land
    touchdown_timeout_s: float = 30.0
    crash_speed_m_s: float = 2.5   # vertical speed at touchdown above this is a crash
    contact_altitude_m: float = 0.05  # the true centre of mass this low: on the ground
    final_descent_m_s: float = 1.0   # after `l:`, down to the ground: blind, so briefly (PX4
    # SIH drifts about 0.1 m/s meanwhile; 0.7, PX4's MPC_LAND_SPEED, added 10 % more error)
    blind_hold_gain: float = BLIND_HOLD_GAIN  # 1/s: meanwhile back to where `l:` came, by the
    # vehicle's true motion (companion/blind_hold.py); 0: straight down
    blind_hold_damping: float = BLIND_HOLD_DAMPING  # ... and against that motion, per m/s
    trajectory_every_s: float = 0.2
    silent_dut_timeout_s: float = 0.05  # wall wait per frame once the DUT has stopped answering
    land_plausible_below_m: float = 2.0  # an `l:` from higher up (the DUT's H_L is 0.9 m) is
    # line noise, not a hand-over
    retrigger_after_s: float = 1.0   # a DUT silent this long (the watchdog holding the
    retrigger_every_s: float = 1.0   # vehicle) gets T111 again, at most this often
    retrigger_timeout_s: float = 0.3  # wall wait for its t:1 (before the watchdog's abort)
    # Frames turned level by the autopilot's attitude beyond this tilt (companion/gimbal.py);
    # None: the DUT gets the body-fixed camera's frames as they are.
    gimbal_deadband_deg: float | None = DEADBAND_DEG
    # The camera measures the true motion for the client's velocity-bias correction
    # (companion/ground_flow.py); False: the autopilot's position estimate alone.
    measure_ground_velocity: bool = True


def dut_altitude_m(telemetry: Telemetry | None, pose: Pose, rangefinder: Rangefinder,
                   now: float, fresh_s: float = DISTANCE_FRESH_S) -> float | None:
    """The altitude to tell the DUT: the autopilot's own DISTANCE_SENSOR when it publishes one
    (a reading within ``fresh_s``; None while that reading is invalid), else the simulated
    rangefinder at ``pose``. ``telemetry`` is None where the world follows a true pose (the
    built-in vehicle, a SITL's ground truth): the simulated rangefinder then measures it."""
    if (telemetry is not None and telemetry.distance_time_s is not None
            and now - telemetry.distance_time_s <= fresh_s):
        return telemetry.distance_m
    return rangefinder.measure(pose)


def fly_trial(rig_config: RigConfig, start: StartPose, *, seed: int = 0,
              session: SessionConfig | None = None, progress: Progress | None = None,
              on_rig: Callable[[Rig], None] | None = None, view: ViewSink | None = None,
              label: str = "landing") -> LandingResult:
    """Open a rig, fly one trial, close the rig. ``on_rig`` sees the rig before the flight
    (tests use it to inject faults); ``view`` gets the live view's messages (companion/live),
    as the trial called ``label``. A SITL the rig started that fails before the DUT is
    triggered (it never became ready, or its take-off never climbed: PX4 SIH's sensors once
    stopped in one) is started afresh and the trial flown again, up to ``RIG_RETRIES`` times:
    no landing was tried, so that is the rig's failure, not the landing's."""
    if "companion-crash" in parse_faults(rig_config.faults):
        from companion.faults.crash import fly_with_companion_crash

        return fly_with_companion_crash(rig_config, start, seed, progress)
    retries, failed_wall_s = 0, 0.0  # the attempts whose rig failed count in the wall time
    while True:
        attempt0 = time.monotonic()
        try:
            result, began = _fly_on_a_fresh_rig(rig_config, start, seed, session, progress,
                                                on_rig, view, label, retries, failed_wall_s)
        except RigStartError as exc:
            if rig_config.launch is None or retries == RIG_RETRIES:
                raise
            reason = str(exc)
        else:
            if began or result.succeeded or rig_config.launch is None or retries == RIG_RETRIES:
                break
            reason = result.reason
        retries += 1
        failed_wall_s += time.monotonic() - attempt0
        log.warning("the rig failed before the landing began (%s); a fresh %s SITL flies "
                    "the trial again (%d of %d)", reason, rig_config.launch, retries, RIG_RETRIES)
        _keep_failed_recording(rig_config, retries)
    return result


def _keep_failed_recording(rig_config: RigConfig, attempt: int) -> None:
    """A recording of a rig that failed goes beside the trial's (``NAME-rig-failure-N``), kept
    as evidence, so the next attempt records into an empty folder."""
    if rig_config.record is None:
        return
    folder = Path(rig_config.record)
    if folder.exists():
        folder.rename(folder.with_name(f"{folder.name}-rig-failure-{attempt}"))


def _fly_on_a_fresh_rig(rig_config: RigConfig, start: StartPose, seed: int,
                        session: SessionConfig | None, progress: Progress | None,
                        on_rig: Callable[[Rig], None] | None, view: ViewSink | None,
                        label: str, retries: int,
                        failed_wall_s: float) -> tuple[LandingResult, bool]:
    """One trial on a rig opened for it; the result (counting ``retries`` earlier attempts
    whose rigs failed, and their ``failed_wall_s``), and whether the DUT was triggered."""
    wall0 = time.monotonic()
    with open_rig(rig_config, seed) as rig:
        if on_rig:
            on_rig(rig)
        feed = None if view is None else LiveFeed(view, label, _pad_view(rig))
        result = None
        flight = LandingSession(rig, session or SessionConfig(), progress, feed)
        try:
            result = flight.fly(start)
        finally:
            if feed is not None:
                feed.close("interrupted" if result is None else
                           result.outcome + (f" ({result.reason})" if result.reason else ""))
        result.wall_s = time.monotonic() - wall0 + failed_wall_s
        result.rig_retries = retries
        if rig.recording is not None:  # again, now with the wall time and the retries
            rig.recording.write_result(result.to_json_dict())
    return result, flight.landing_began


def _pad_view(rig: Rig) -> PadView:
    params = rig.camera.world.params
    return PadView(params.pad_north_m, params.pad_east_m, params.pad_yaw_rad,
                   params.marker.ring_outer_radius_m, params.marker.sheet_side_m)


class LandingSession:
    def __init__(self, rig: Rig, config: SessionConfig, progress: Progress | None = None,
                 view: LiveFeed | None = None) -> None:
        self.rig = rig
        self.config = config
        self._progress = progress or (lambda status: None)
        self._view = view
        self._altitude_m = 0.0   # last valid range reading, what `a:` is answered with
        self._dut_silent = False  # the last exchange timed out: do not wait long again
        self._result = LandingResult(outcome=FAILURE)
        self._t0 = 0.0
        self._trigger_s = 0.0
        self.landing_began = False  # the DUT was triggered: what fails from then on is the landing's
        self._stage = ALIGN  # the DUT's, as its setpoints show it (for the live view)
        self._gimbal = (None if config.gimbal_deadband_deg is None
                        else ElectronicGimbal(rig.camera.params, config.gimbal_deadband_deg))
        self._ground_flow = GroundFlow(rig.camera.params) if config.measure_ground_velocity \
            else None
        self._attitudes: deque[tuple[float, Pose]] = deque(maxlen=ATTITUDES_KEPT)

    def _phase(self, text: str) -> None:
        """A step of the trial, for the progress line and the live view."""
        self._progress(text)
        if self._view is not None:
            self._view.phase(text)

    def fly(self, start: StartPose) -> LandingResult:
        rig, result = self.rig, self._result
        self._t0 = rig.clock.now()
        try:
            self._take_off_to(start)
            trigger_s = self._trigger()
            outcome = self._control_loop(trigger_s)
            if outcome is None:
                self._touch_down(trigger_s)
            else:
                result.reason = outcome
                self._abort()
        except RigStartError:
            rig.fc.fail_safe()  # on the ground, disarmed: at most stops a setpoint stream
            raise
        except (FlightControllerError, DutLinkError) as exc:
            log.warning("trial failed: %s", exc)
            result.reason = f"error: {exc}"
            self._abort()
        except BaseException:
            self._abort()
            raise
        finally:
            result.sim_s = rig.clock.now() - self._t0
            result.bad_messages = rig.dut.bad_messages
            result.faults = rig.faults.label
            result.fault_counts = rig.faults.counts.as_dict()
            if result.trajectory:
                last = result.trajectory[-1]
                pad_north, pad_east = self._pad_position()
                result.end_distance_m = math.hypot(last.north_m - pad_north,
                                                   last.east_m - pad_east)
            self._stop_dut()
            if rig.recording is not None:
                rig.recording.write_result(result.to_json_dict())
        return result

    # --- phases ------------------------------------------------------------------------

    def _take_off_to(self, start: StartPose) -> None:
        fc = self.rig.fc
        link = self.rig.launcher.fc_url if self.rig.launcher else self.rig.config.fc
        self._phase(f"connecting to the vehicle ({link})")
        try:
            fc.connect()
            fc.wait_ready()
            self._result.pose_source = self.rig.world.anchor(
                use_ground_truth=self.rig.capture is None)
            if not self.rig.config.is_lockstep and self.rig.capture is None:
                self._warm_world(start)
            self._phase("arming")
            fc.arm()
        except FlightControllerError as exc:
            raise RigStartError(f"the vehicle on {link} cannot start a trial: {exc}") from exc
        self._phase("taking off")
        fc.takeoff(start.altitude_m)
        self._phase(f"flying to the start {start}")
        fc.fly_to(start.north_m, start.east_m, start.altitude_m, math.radians(start.yaw_deg))
        fc.start_offboard()
        self._hover_at_start(start)

    def _warm_world(self, start: StartPose) -> None:
        """Bake now, on the ground, the ground maps the descent over the pad will need: in real
        time a frame must not wait for them (a bake takes 60-400 ms here, and the last metres
        need several in a row; a stall of 1.7 s once let the vehicle sink blind past H_L)."""
        params = self.rig.camera.world.params
        for height in sorted({start.altitude_m, *WARM_HEIGHTS_M}, reverse=True):
            # facing as it starts, and as it ends (on the pad's heading)
            for yaw in (math.radians(start.yaw_deg), params.pad_yaw_rad):
                self.rig.camera.render_gray(Pose(params.pad_north_m, params.pad_east_m,
                                                 -height, 0.0, 0.0, yaw))
            self.rig.fc.poll()  # keep the link's heartbeat going meanwhile

    def _trigger(self) -> float:
        self._phase("triggering the DUT (T111)")
        self.landing_began = True
        self.rig.dut.start()
        if self.rig.config.pace is not None and isinstance(self.rig.clock, LockstepClock):
            self.rig.clock.pace(self.rig.config.pace)  # the take-off went at full speed
        self._trigger_s = self.rig.clock.now()
        self._phase("landing: the DUT flies")
        return self._trigger_s

    def _control_loop(self, trigger_s: float) -> str | None:
        """Run until the DUT hands over (returns None) or the trial must stop (the reason)."""
        rig, cfg, result = self.rig, self.config, self._result
        clock, safety = rig.clock, cfg.safety
        watchdog = SetpointWatchdog(safety, trigger_s)
        frames = Ticker(clock, 1.0 / rig.config.frame_rate_hz)
        pad_seen_s = trigger_s
        next_sample = trigger_s
        retriggered_s = -math.inf
        while True:
            rig.fc.poll()  # drain telemetry: with an external autopilot the pose comes from it
            now = clock.now()
            pose = rig.pose()
            if pose is None:
                return LINK_LOST
            if now >= next_sample:
                self._sample(now, pose)
                next_sample = now + cfg.trajectory_every_s
            if now - trigger_s > safety.timeout_s:
                return TIMEOUT
            if geofence_violation(pose, safety, *self._pad_position()):
                return GEOFENCE
            if rig.capture is not None or rig.camera.ground_truth(pose) is not None:
                pad_seen_s = now  # a real camera: only the DUT knows whether the pad is seen
            elif now - pad_seen_s > cfg.pad_lost_s:
                return PAD_LOST
            if rig.faults.dut_reset_due(pose.altitude_m) and rig.dut.twin is not None:
                log.warning("fault: the DUT restarts at %.2f m", pose.altitude_m)
                rig.dut.twin.restart()
            reply = rig.faults.reply(self._exchange(pose, now), now)
            if reply is not None and reply.land and self._altitude_m > cfg.land_plausible_below_m:
                # The line has no checksum: one byte of a: or f: corrupted into l: reads as a
                # hand-over. The DUT says l: only at H_L (0.9 m): higher up it is noise, and the
                # DUT, still waiting for answers or idle, is triggered again.
                log.warning("l: at %.2f m is not a hand-over (above %.1f m): line noise; "
                            "triggering the DUT again", self._altitude_m, cfg.land_plausible_below_m)
                self._retrigger()
                reply = None
            if reply is not None and reply.land:
                self._stage = LANDED
                self._phase("DUT: land")
                self._result.handover_error = self._pad_error(pose)
                return None
            if reply is not None:
                checked = clamp(Setpoint(reply.vx_m_s, reply.vy_m_s, reply.vz_m_s,
                                         reply.yaw_rate_deg_s), safety)
                if checked is not None:
                    watchdog.accept(checked, now)
                    result.frame_to_setpoint_ms.append(reply.latency_s * 1e3)
            setpoint, state = watchdog.output(now)
            result.watchdog_trips = watchdog.trips
            if state is WatchdogState.ABORT:
                return LINK_LOST
            if (state is WatchdogState.STALE and watchdog.age_s(now) >= cfg.retrigger_after_s
                    and now - retriggered_s >= cfg.retrigger_every_s):
                retriggered_s = now
                self._retrigger()
            received = time.monotonic()
            rig.fc.send_velocity_body(setpoint.forward_m_s, setpoint.right_m_s,
                                      setpoint.down_m_s, math.radians(setpoint.yaw_rate_deg_s))
            if reply is not None and state is WatchdogState.LIVE:
                result.setpoints += 1
                result.setpoint_to_mavlink_ms.append((time.monotonic() - received) * 1e3)
            if self._view is not None:
                if reply is not None and not reply.land and abs(reply.vz_m_s) > STAGE_SPEED_M_S:
                    self._stage = DESCEND if reply.vz_m_s > 0 else ALIGN
                self._view.sample(self._live_sample(now - trigger_s, pose, setpoint, state.value,
                                                    watchdog.trips))
            self._progress(f"t={now - trigger_s:5.1f}s alt={pose.altitude_m:5.2f}m "
                           f"setpoints={result.setpoints} watchdog={watchdog.trips}")
            frames.wait()

    def _live_sample(self, t_s: float, pose: Pose, setpoint: Setpoint, watchdog: str,
                     trips: int) -> LiveSample:
        tel, result = self.rig.fc.telemetry, self._result
        x, y, heading = self._pad_error(pose)
        return LiveSample(
            t_s, self._stage, pose.north_m, pose.east_m, pose.altitude_m, self._altitude_m,
            x, y, math.degrees(heading), setpoint.forward_m_s, setpoint.right_m_s,
            setpoint.down_m_s, setpoint.yaw_rate_deg_s, tel.mode, tel.armed, watchdog, trips,
            self.rig.dut.bad_messages,
            result.telemetry_age_ms[-1] if result.telemetry_age_ms else None,
            result.frame_to_setpoint_ms[-1] if result.frame_to_setpoint_ms else None)

    def _retrigger(self) -> None:
        """The DUT has been silent past the watchdog: it may have restarted (power, a watchdog
        of its own) and be idle, waiting for T111. Send T111 alone: a restarted DUT starts its
        landing over from where the vehicle is, a live one acknowledges and carries on (a
        T000 first would throw its landing away: under real-time line faults that kept PX4
        trials from ever landing). A DUT that stays silent leaves the watchdog to abort."""
        log.warning("DUT silent: triggering it again (T111)")
        self._result.dut_retriggers += 1
        try:
            self.rig.dut.retrigger(timeout_s=self.config.retrigger_timeout_s)
        except DutLinkError as exc:
            log.info("no answer to T111: %s", exc)
        self._dut_silent = False

    def _exchange(self, pose: Pose, now: float) -> DutReply | None:
        rig = self.rig
        # A simulator's true pose: the simulated rangefinder on the camera mount, consistent
        # with the rendered view (PX4 SIH's and ArduPilot's sensors measure from the centre of
        # mass, 0.1 m above the camera: that skewed the DUT's metres by 10-20 % near H_L).
        # Only a real flight controller's own DISTANCE_SENSOR is the sensor of record.
        from_estimate = self._result.pose_source == ESTIMATE
        distance = self._range_reading(pose, now)
        if distance is not None:
            self._altitude_m = distance
        altitude = rig.faults.altitude_answer(self._altitude_m, now)
        if rig.faults.drop_frame():
            # the frame never reaches the DUT: in lockstep it has nothing to answer this cycle
            return None if rig.config.is_lockstep else self._poll_dut(altitude)
        view = pose  # what a recording says the frame shows
        if rig.capture is None:
            stamp = self._pose_time_s(from_estimate)
            if stamp is not None:
                # World from telemetry: how old the pose is that this frame is rendered from.
                age_s = (now - stamp) / rig.config.speed_factor
                self._result.telemetry_age_ms.append(age_s * 1e3)
            view = rig.faults.camera_pose(pose, now)
        frame = self._camera_frame(view)
        # the attitude the frame was taken at: a video path's delay (a capture card's buffer,
        # the video-latency fault) leaves the newest attitude that much too new
        taken_s = now - rig.faults.video_delay_s
        attitude = self._attitude_at(taken_s)
        if attitude is not None:
            self._measure_ground_velocity(frame, taken_s, attitude, self._altitude_m)
            frame = self._levelled(frame, attitude)
        if self._view is not None or rig.recording is not None:
            sizes = rig.dut.figures_for(altitude)  # what `f:` is answered with
            if self._view is not None:
                self._view.frame(frame, altitude, sizes)
            if rig.recording is not None:
                rig.recording.frame(rig.dut.next_frame_id, now, view, altitude, sizes, frame)
        try:
            if rig.config.is_lockstep:
                timeout = self.config.silent_dut_timeout_s if self._dut_silent else None
                reply = rig.dut.exchange(frame, now, altitude, timeout_s=timeout)
            else:
                replies = rig.dut.push(frame, now, altitude)
                reply = replies[-1] if replies else None
        except DutTimeoutError as exc:
            # A dead DUT would otherwise cost the full timeout on every frame until the
            # watchdog aborts; one long wait is enough to tell a hiccup from a dead link.
            self._dut_silent = True
            log.debug("no DUT reply: %s", exc)
            return None
        except DutLinkError as exc:
            log.debug("no DUT reply: %s", exc)
            return None
        self._dut_silent = False
        return reply

    def _attitude_at(self, t_s: float) -> Pose | None:
        """The autopilot's attitude (in a pose) as it was at ``t_s``: the newest received by
        then, from a few seconds of them."""
        telemetry = self.rig.fc.telemetry
        stamp, pose = telemetry.attitude_time_s, telemetry.pose
        history = self._attitudes
        if pose is not None and stamp is not None and (not history or history[-1][0] < stamp):
            history.append((stamp, pose))
        if not history:
            return None
        at = bisect.bisect_right(history, t_s, key=lambda entry: entry[0])
        return history[max(at - 1, 0)][1]

    def _measure_ground_velocity(self, frame: np.ndarray, taken_s: float, attitude: Pose,
                                 height_m: float) -> None:
        """The true motion, from this frame and one at least 0.2 s before, for the client's
        velocity-bias correction (companion/ground_flow.py)."""
        if self._ground_flow is None:
            return
        measured = self._ground_flow.update(taken_s, frame, attitude.roll_rad,
                                            attitude.pitch_rad, attitude.yaw_rad, height_m)
        if measured is not None:
            self.rig.fc.observe_ground_velocity(measured)

    def _blind_ground_velocity(self, pose: Pose, now: float) -> None:
        """The camera's ground flow in the last metre, where the DUT no longer gets frames: a
        frame only when the flow is due one."""
        rig = self.rig
        taken_s = now - rig.faults.video_delay_s
        if self._ground_flow is None or not self._ground_flow.due(taken_s):
            return
        height = self._range_reading(pose, now)
        attitude = self._attitude_at(taken_s)
        if height is not None and attitude is not None:
            frame = self._camera_frame(rig.faults.camera_pose(pose, now))
            self._measure_ground_velocity(frame, taken_s, attitude, height)

    def _range_reading(self, pose: Pose, now: float) -> float | None:
        """The rangefinder's reading now (the autopilot's where the world follows its estimate,
        else the simulated one at ``pose``), through the rangefinder faults; None if invalid."""
        rig = self.rig
        from_estimate = self._result.pose_source == ESTIMATE
        return rig.faults.range_reading(
            dut_altitude_m(rig.fc.telemetry if from_estimate else None, pose, rig.rangefinder,
                           now), now)

    def _camera_frame(self, view: Pose) -> np.ndarray:
        """The downward camera's grey frame: the capture's, or rendered from ``view`` (the pose
        the frame was taken at)."""
        rig = self.rig
        if rig.capture is not None:
            return rig.capture.read_gray()
        return rig.camera.render_gray(view)

    def _levelled(self, frame: np.ndarray, attitude: Pose) -> np.ndarray:
        """The frame as a level camera would see it, by the autopilot's attitude estimate (what
        a companion on a real vehicle has), beyond the gimbal's dead band."""
        if self._gimbal is None:
            return frame
        return self._gimbal.level(frame, attitude.roll_rad, attitude.pitch_rad)

    def _poll_dut(self, altitude_m: float) -> DutReply | None:
        """Real time, no frame this cycle: answer what the DUT asks, take what it sent."""
        try:
            replies = self.rig.dut.poll(altitude_m)
        except DutLinkError as exc:
            log.debug("no DUT reply: %s", exc)
            return None
        return replies[-1] if replies else None

    def _pose_time_s(self, from_estimate: bool) -> float | None:
        """When the pose the world follows was received: None for the built-in vehicle in this
        process (its pose is the simulation's own)."""
        if self.rig.vehicle is not None:
            return None
        telemetry = self.rig.fc.telemetry
        if from_estimate:
            return telemetry.pose_time_s
        return None if telemetry.ground_truth is None else telemetry.ground_truth.time_s

    def _touch_down(self, trigger_s: float) -> None:
        """Descend to the ground (the landing time ends at contact), hand over to the
        autopilot's land mode there, and wait for it to disarm. The errors are those of the
        true pose at contact where a simulator gives one (PX4 SIH lets the body sink up to 1 m
        through the ground before its land detector trips, sliding 0.2-0.3 m down there), else
        of the pose at rest."""
        rig, result = self.rig, self._result
        touchdown_s, contact = self._descend_to_contact()
        rig.fc.land()
        rig.fc.wait_landed(self.config.touchdown_timeout_s)
        result.ended_on_ground = True
        pose = rig.pose()
        self._sample(rig.clock.now(), pose)
        result.time_s = touchdown_s - trigger_s
        landed_at, estimate = contact if contact is not None else (pose, rig.world.estimate())
        result.error_x_m, result.error_y_m, result.error_theta_rad = self._pad_error(landed_at)
        if estimate is not None:
            result.estimate_error = self._pad_error(estimate)
        if rig.vehicle is not None and rig.vehicle.touchdown_speed_mps > self.config.crash_speed_m_s:
            result.reason = CRASH
            return
        off_centre_m = math.hypot(result.error_x_m, result.error_y_m)
        if off_centre_m > rig.camera.world.params.marker.ring_outer_radius_m:
            result.reason = OFF_PAD  # down and safe, but not on the pad: not a success
            self._phase(f"landed off the pad, {off_centre_m:.2f} m from its centre")
            return
        result.outcome = SUCCESS
        self._phase(f"landed: error x={result.error_x_m:+.3f} m y={result.error_y_m:+.3f} m "
                    f"theta={math.degrees(result.error_theta_rad):+.2f} deg")

    def _descend_to_contact(self) -> tuple[float, tuple[Pose, Pose | None] | None]:
        """The last stretch, below where the camera sees the pad: straight down at the land
        speed in velocity mode (the client still corrects the autopilot's velocity-estimate
        bias, companion/fc/bias.py), steering back toward where the hand-over was by the
        vehicle's true motion (companion/blind_hold.py), until the autopilot itself says the
        vehicle is on the ground. Returns when it touched down, and the true pose and the
        estimate then: at the true contact where there is ground truth (else None, and the
        time of that landed state).

        Why not the autopilot's land mode from H_L: it holds its own position estimate for the
        whole way down (PX4: a crawl below 1 m), and PX4 SIH's estimate drifts meanwhile: three
        recorded lands from 1 m drifted 0.11-0.74 m (docs/fidelity.md). Why not the DUT's last
        setpoints: on PX4 their mean still held the approach, and carried the vehicle 0.8 m off
        in one trial."""
        rig, cfg = self.rig, self.config
        deadline = rig.clock.now() + cfg.touchdown_timeout_s
        next_sample = rig.clock.now()
        contact_s, contact = None, None
        hold = BlindHold(cfg.blind_hold_gain, damping=cfg.blind_hold_damping)
        ticks = Ticker(rig.clock, BLIND_PERIOD_S)
        while rig.clock.now() < deadline:
            hold.track(rig.clock.now(), rig.fc.true_velocity_ned())
            heading = rig.fc.telemetry.pose
            forward, right = (0.0, 0.0) if heading is None else hold.velocity_body(heading.yaw_rad)
            rig.fc.send_velocity_body(forward, right, cfg.final_descent_m_s, 0.0)
            rig.fc.poll()
            now, pose, tel = rig.clock.now(), rig.pose(), rig.fc.telemetry
            if pose is not None:
                self._blind_ground_velocity(pose, now)  # keeps the velocity-bias correction fresh
            if pose is not None and now >= next_sample:
                self._sample(now, pose)
                next_sample = now + cfg.trajectory_every_s
            if pose is not None and self._view is not None:
                sent = Setpoint(forward, right, cfg.final_descent_m_s, 0.0)
                self._view.sample(self._live_sample(now - self._trigger_s, pose, sent, "off", 0))
            if (contact_s is None and self._result.pose_source == GROUND_TRUTH
                    and pose is not None and pose.altitude_m <= cfg.contact_altitude_m):
                contact_s, contact = now, (pose, rig.world.estimate())
                self._sample(now, pose)
            if tel.landed_state == LandedState.ON_GROUND or tel.armed is False:
                return (now if contact_s is None else contact_s), contact
            ticks.wait()
        # wait_landed() reports the timeout with where the vehicle is
        return (rig.clock.now() if contact_s is None else contact_s), contact

    def _abort(self) -> None:
        """Stop offboard and hold, then land: the vehicle must not fly on."""
        rig = self.rig
        if self._sitl_gone():
            return
        self._phase(f"aborting ({self._result.reason}): hold, then land")
        try:
            rig.fc.hold()
            rig.clock.sleep(self.config.hold_before_land_s)
            rig.fc.land()
            rig.fc.wait_landed(self.config.touchdown_timeout_s)
            self._result.ended_on_ground = True
            pose = rig.pose()
            if pose is not None:  # where the abort left it: the trajectory's last sample
                self._sample(rig.clock.now(), pose)
        except BaseException as exc:  # noqa: BLE001 - last resort, whatever failed
            log.warning("abort did not complete (%s); fail-safe", exc)
            rig.fc.fail_safe()
            self._result.ended_on_ground = self._wait_landed_after_fail_safe()

    def _wait_landed_after_fail_safe(self) -> bool:
        """Whether the fail-safe (or the autopilot's own) brought the vehicle down, disarmed;
        best effort, bounded: the link may be the thing that died."""
        if self._sitl_gone():
            return False
        try:
            self.rig.fc.wait_landed(self.config.touchdown_timeout_s)
        except BaseException as exc:  # noqa: BLE001 - report, the trial is over anyway
            log.warning("after the fail-safe the vehicle did not report landed: %s", exc)
            return False
        return True

    def _sitl_gone(self) -> bool:
        """Whether the SITL this rig started has exited: then there is no vehicle left to hold
        or land, and waiting for one would only stall the campaign."""
        launcher = self.rig.launcher
        if launcher is None or launcher.running:
            return False
        self._phase("the SITL has exited: nothing left to land")
        return True

    def _stop_dut(self) -> None:
        try:
            if self.rig.dut.running:
                self.rig.dut.stop(timeout_s=1.0)
        except DutLinkError as exc:
            log.info("DUT did not acknowledge T000: %s", exc)

    # --- helpers -------------------------------------------------------------------------

    def _hover_at_start(self, start: StartPose) -> None:
        """Hover ``hover_before_trigger_s`` at least, in offboard: on the true start where the
        true pose is known (companion/start_hold.py), else at zero velocity."""
        clock, fc = self.rig.clock, self.rig.fc
        by_truth = self._result.pose_source == GROUND_TRUTH
        began = clock.now()
        there_since: float | None = None
        while True:
            fc.poll()
            now = clock.now()
            truth = self.rig.pose() if by_truth else None
            if truth is not None:
                velocity, there = start_hold.toward_start(start, truth)
            else:  # no truth to steer by (or none fresh): hold still
                velocity, there = (0.0, 0.0, 0.0, 0.0), not by_truth
            fc.send_velocity_body(*velocity)
            if not there:
                there_since = None
            elif there_since is None:
                there_since = now
            if (now - began >= self.config.hover_before_trigger_s and there_since is not None
                    and now - there_since >= start_hold.SETTLE_S):
                return
            if now - began >= start_hold.TIMEOUT_S:
                miss = "no ground truth" if truth is None else "{:.2f} m off".format(math.dist(
                    (truth.north_m, truth.east_m, truth.altitude_m),
                    (start.north_m, start.east_m, start.altitude_m)))
                log.warning("not on the start after %.0f s of steering (%s): triggering anyway",
                            start_hold.TIMEOUT_S, miss)
                return
            clock.sleep(0.05)

    def _sample(self, now: float, pose: Pose) -> None:
        self._result.trajectory.append(TrajectorySample(now - self._t0, pose.north_m, pose.east_m,
                                                        pose.altitude_m, pose.yaw_rad))

    def _pad_error(self, pose: Pose) -> tuple[float, float, float]:
        """(x, y, heading) of ``pose`` in the pad's frame: x along its heading (rectangle ->
        square), y to its right."""
        params = self.rig.camera.world.params
        yaw = params.pad_yaw_rad
        dn, de = pose.north_m - params.pad_north_m, pose.east_m - params.pad_east_m
        return (dn * math.cos(yaw) + de * math.sin(yaw), -dn * math.sin(yaw) + de * math.cos(yaw),
                wrap_angle(pose.yaw_rad - yaw))

    def _pad_position(self) -> tuple[float, float]:
        params = self.rig.camera.world.params
        return params.pad_north_m, params.pad_east_m

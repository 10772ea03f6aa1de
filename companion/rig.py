"""The rig of one landing: vehicle + flight-controller client, DUT + link, world + sensors, clock.

Built in one place from a :class:`RigConfig` (the CLI's ``--fc``, ``--dut``, ``--lockstep``
options), so ``land`` and ``campaign`` differ only in how many trials they fly:

- ``fc="builtin"``: the built-in simulated vehicle in this process, spoken to over its real
  MAVLink UDP endpoint on loopback (an ephemeral port); in lockstep the clock's sleep steps it.
  Camera and rangefinder read its true pose.
- ``fc=URL``: an external autopilot (PX4/ArduPilot SITL, a real flight controller) on the wall
  clock; camera and rangefinder follow the simulator's ground truth where the autopilot sends
  one (a SITL), else the pose its telemetry estimates (see companion/world_pose.py). Arming it
  needs ``i_understand_this_flies`` (``--i-understand-this-flies``): it may be a real vehicle.
- ``launch="px4"|"ardupilot"|"builtin"``: a SITL this rig starts (``--px4 PATH``,
  ``--ardupilot PATH``, ``--sitl-process``) and stops again, on the wall clock times
  ``speed_factor``; otherwise as ``fc=URL`` (see companion/launch).
- ``camera``: frames from a real camera (OpenCV source) instead of the renderer.
- ``dut="twin"``: the twin in this process (synchronous, deterministic); ``"twin-pty"``: the twin
  in its own process behind a real pseudo-terminal pair; anything else: a serial URL of a board.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

from companion.clock import Clock, LockstepClock, WallClock
from companion.dut_link import ByteLink, DutLink
from companion.faults import PROFILES, TrialFaults, parse_faults
from companion.fc import FlightController
from companion.world_pose import WorldPose
from protocol.errors import HilLandingError
from sitl.camera import Camera
from sitl.pose import Pose
from sitl.rangefinder import Rangefinder
from sitl.vehicle.params import ESTIMATORS

if TYPE_CHECKING:
    from companion.camera_source import CaptureCamera
    from companion.dut_link import TwinProcess
    from companion.launch import Launcher
    from companion.recording import Recording
    from sitl.vehicle.vehicle import SimulatedVehicle
    from zynq.controller import ControllerConfig

log = logging.getLogger(__name__)

BUILTIN = "builtin"
TWIN = "twin"
TWIN_PTY = "twin-pty"
LOCKSTEP_TICK_S = 0.01
MAX_WIND_M_S = 15.0  # a multirotor that lands on a pad does not fly in more
REALTIME_FINEST_M_PX = 0.002  # the world's finest ground map in real time (see open_rig)


class RigStartError(HilLandingError):
    """The rig cannot start a trial: no autopilot answered on its link, or it never became
    ready to arm. Nothing flew (``hil-landing land`` exits 2 on it, as on bad arguments)."""


@dataclass(frozen=True, slots=True)
class RigConfig:
    fc: str = BUILTIN
    fc_backend: str = "pymavlink"  # or "mavsdk" (issue 8)
    autopilot: str = "px4"        # personality of the built-in vehicle
    dut: str = TWIN
    lockstep: bool | None = None  # None: lockstep with the built-in vehicle, real time otherwise
    clean: bool = False           # world without noise and clutter
    frame_rate_hz: float = 25.0
    drift_m_s: float | None = None  # built-in vehicle's estimator drift (1 sigma); None: default
    estimator: str = "default"    # built-in vehicle's estimator errors: "default" | "px4-sih"
    launch: str | None = None     # "px4" | "ardupilot" | "builtin": a SITL the rig starts
    launch_path: str | None = None  # PX4 checkout or arducopter binary
    speed_factor: float = 1.0     # of a launched SITL
    camera: str | None = None     # OpenCV capture source: frames from a real camera
    signing_key: str | None = None  # MAVLink 2 signing key: 64 hex digits or a file
    i_understand_this_flies: bool = False  # consent to arm an autopilot we did not start
    faults: str = ""              # fault profiles, comma-separated (companion/faults)
    record: str | None = None     # a folder to record the trial into (companion/recording)
    record_frames: bool = True    # ... with the frames as PNG files (frames.csv regardless)
    pace: float | None = None     # lockstep, from the DUT's trigger on: at most this many
    # simulated seconds per wall second (the live view's landing at its own speed)
    wind_m_s: float | None = None  # the built-in vehicle's steady wind from the trial's random
    # bearing, gusts in proportion; None: the `wind` fault's 3 m/s when it is on, else calm
    controller: tuple[tuple[str, object], ...] = ()  # (field, value) of the twin's
    # ControllerConfig that differ from the shipped defaults (a sweep's `controller.` keys)

    def __post_init__(self) -> None:
        if self.autopilot not in ("px4", "ardupilot"):
            raise ValueError(f"autopilot must be px4 or ardupilot, got {self.autopilot!r}")
        if self.launch is not None and self.fc != BUILTIN:
            raise ValueError("--px4/--ardupilot/--sitl-process start their own autopilot; "
                             f"leave --fc at builtin (got {self.fc})")
        if self.lockstep and not self.in_process:
            raise ValueError("--lockstep needs the built-in vehicle (--fc builtin); an external "
                             "autopilot runs on its own clock")
        if self.speed_factor != 1.0 and self.launch is None:
            raise ValueError("--speed-factor applies to a SITL the companion starts "
                             "(--px4, --ardupilot, --sitl-process)")
        if self.fc != BUILTIN and not self.i_understand_this_flies:
            raise ValueError(f"refusing to arm the autopilot on {self.fc}: it was not started "
                             "by this command and may be a real vehicle; pass "
                             "--i-understand-this-flies to fly it (geofence and speed limits "
                             "stay on)")
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"estimator must be one of {', '.join(ESTIMATORS)}, "
                             f"got {self.estimator!r}")
        if self.estimator != "default" and not self.in_process:
            raise ValueError("--estimator sets the built-in vehicle's estimator; it has no "
                             "effect on an external autopilot")
        if self.drift_m_s is not None and not 0.0 <= self.drift_m_s <= 2.0:
            raise ValueError(f"drift must be within 0..2 m/s, got {self.drift_m_s}")
        faults = parse_faults(self.faults)
        if "companion-crash" in faults and (self.launch is None or len(faults) > 1):
            raise ValueError("fault 'companion-crash' kills the companion, so the vehicle must "
                             "live in its own process (--sitl-process, --px4, --ardupilot), and "
                             "it is flown alone (no other --faults)")
        for name in faults:
            if PROFILES[name].builtin_only and not self.in_process:
                raise ValueError(f"fault {name!r} needs the built-in vehicle in this process; "
                                 "with an external autopilot set its own parameters instead "
                                 "(docs/faults.md)")
            if name == "mavlink-loss" and (self.launch == "ardupilot" or (
                    self.fc != BUILTIN and not self.fc.startswith("udpin:"))):
                raise ValueError("fault 'mavlink-loss' relays UDP links the autopilot sends to "
                                 "(the built-in vehicle, --px4, --fc udpin://...); ArduPilot's "
                                 "TCP link is not one")
            if name == "serial-noise" and self.dut != TWIN:
                raise ValueError("fault 'serial-noise' is injected on the in-process twin's "
                                 "line (--dut twin); on a real serial line, use a noisy cable")
            if name == "dut-reset" and self.dut != TWIN:
                raise ValueError("fault 'dut-reset' power-cycles the in-process twin (--dut "
                                 "twin); a board is reset by hand (docs/faults.md)")
        if self.pace is not None and not self.is_lockstep:
            raise ValueError("--pace paces the lockstep clock; real time runs at the wall "
                             "clock's own")
        if self.pace is not None and not 0.05 <= self.pace <= 100.0:
            raise ValueError(f"--pace must be within 0.05..100, got {self.pace}")
        if not 1.0 <= self.frame_rate_hz <= 120.0:
            raise ValueError(f"frame rate must be within 1..120 Hz, got {self.frame_rate_hz}")
        if self.wind_m_s is not None:
            if not 0.0 <= self.wind_m_s <= MAX_WIND_M_S:
                raise ValueError(f"wind must be within 0..{MAX_WIND_M_S:g} m/s, "
                                 f"got {self.wind_m_s}")
            if not self.in_process:
                raise ValueError("wind blows on the built-in vehicle in this process; with an "
                                 "external autopilot set its own wind parameters")
        # as given, or as JSON gives it back (lists): always pairs, so settings compare equal
        object.__setattr__(self, "controller", tuple(tuple(pair) for pair in self.controller))
        if self.controller:
            if self.dut != TWIN:
                raise ValueError("controller settings go to the in-process twin (--dut twin); "
                                 "a board or a twin process keeps its own")
            self.controller_config()

    def controller_config(self) -> "ControllerConfig | None":
        """The twin's controller settings: the shipped ones with ``controller`` applied (None
        when nothing differs); ValueError naming an unknown field or a value of the wrong type."""
        if not self.controller:
            return None
        from zynq.controller import controller_config

        return controller_config(dict(self.controller))

    @property
    def in_process(self) -> bool:
        """The built-in vehicle in this process: the world may read its true pose."""
        return self.fc == BUILTIN and self.launch is None

    @property
    def is_lockstep(self) -> bool:
        return self.in_process if self.lockstep is None else self.lockstep


@dataclass
class Rig:
    config: RigConfig
    clock: Clock
    fc: FlightController
    dut: DutLink
    camera: Camera
    rangefinder: Rangefinder
    vehicle: "SimulatedVehicle | None"     # the built-in vehicle, when it is in this process
    twin_process: "TwinProcess | None" = None  # the twin's own process (twin-pty): fault tests
    launcher: "Launcher | None" = None     # the SITL this rig started
    capture: "CaptureCamera | None" = None  # a real camera, when frames come from one
    world: WorldPose | None = None         # the pose the world follows (made if not given)
    faults: TrialFaults = field(default_factory=TrialFaults)  # injected faults (none default)
    recording: "Recording | None" = None   # where this trial is recorded, if it is

    def __post_init__(self) -> None:
        if self.world is None:
            self.world = WorldPose(self.fc, self.clock, self.vehicle)

    def pose(self) -> Pose | None:
        """The pose the world is rendered from: the true one where the simulator tells it
        (the built-in vehicle, a SITL's ground truth), else the autopilot's estimate."""
        return self.world.pose()


@contextmanager
def open_rig(config: RigConfig, seed: int = 0) -> Iterator[Rig]:
    """Everything one trial needs, opened; closed again (vehicle, processes, ports) on exit."""
    from companion.fc import open_flight_controller
    from sitl.camera import CameraParams
    from sitl.world import World, WorldParams
    import numpy as np

    world_rng, range_rng, vehicle_seed = np.random.default_rng([seed, 1]).spawn(3)
    faults = TrialFaults(parse_faults(config.faults), seed)
    fc_options = _fc_options(config)
    with ExitStack() as stack:
        vehicle = launcher = None
        if config.launch is not None:
            from companion.launch import make_launcher

            launcher = stack.enter_context(make_launcher(
                config.launch, config.launch_path, autopilot=config.autopilot,
                speed_factor=config.speed_factor, seed=int(vehicle_seed.integers(2**31))))
            clock: Clock = WallClock(config.speed_factor)
            fc = _open_external(launcher.fc_url, clock, config, fc_options, faults, stack)
        elif config.fc == BUILTIN:
            from sitl.vehicle.params import VehicleParams
            from sitl.vehicle.vehicle import SimulatedVehicle

            holder: list[SimulatedVehicle] = []
            relays: list = []  # the mavlink-loss relay, pumped with every simulation step

            def step(dt: float) -> None:
                for relay in relays:
                    relay.pump()
                holder[0].advance(dt)
                for relay in relays:
                    relay.pump()

            clock = (LockstepClock(step, LOCKSTEP_TICK_S) if config.is_lockstep
                     else WallClock())
            fc = open_flight_controller("udpin://127.0.0.1:0", clock,
                                        backend=config.fc_backend)
            stack.callback(fc.close)
            vehicle_port = fc.local_port
            relay = faults.mavlink_relay(fc.local_port, clock.now)
            if relay is not None:
                stack.callback(relay.close)
                vehicle_port = relay.autopilot_port
                if config.is_lockstep:
                    relays.append(relay)
                else:
                    _pump_in_background(stack, relay)
            params = VehicleParams.for_autopilot(config.autopilot, config.estimator)
            if config.drift_m_s is not None:
                params = replace(params, velocity_drift_sigma_mps=config.drift_m_s)
            params = faults.vehicle_params(params, config.wind_m_s)
            vehicle = SimulatedVehicle(params, autopilot=config.autopilot,
                                       mavlink_url=f"udpout:127.0.0.1:{vehicle_port}",
                                       seed=int(vehicle_seed.integers(2**31)))
            holder.append(vehicle)
            stack.enter_context(vehicle)
            if not config.is_lockstep:
                _run_in_background(stack, vehicle)
        else:
            clock = WallClock()
            fc = _open_external(config.fc, clock, config, fc_options, faults, stack)

        world_params = WorldParams.clean() if config.clean else WorldParams()
        if not config.is_lockstep:
            # In real time no frame may wait for a ground map to bake: the finest level
            # (1 mm/px, used below about 1.3 m) took up to 1 s a map here, and the last metre
            # wanders over several. 2 mm/px there blurs only the ground's finest texture.
            world_params = replace(world_params, finest_m_px=REALTIME_FINEST_M_PX,
                                   levels=world_params.levels - 1)
        world = World(world_params, seed=world_rng)
        camera = Camera(CameraParams(), world)
        rangefinder = Rangefinder(seed=range_rng)
        dut, twin_process = _open_dut(config, stack, lambda link: faults.serial(link, clock.now))
        capture = None
        if config.camera is not None:
            from companion.camera_source import CaptureCamera

            capture = stack.enter_context(CaptureCamera(config.camera))
        recording = _open_recording(config, clock, fc, dut, stack)
        yield Rig(config, clock, fc, dut, camera, rangefinder, vehicle, twin_process, launcher,
                  capture, faults=faults, recording=recording)


def _open_recording(config: RigConfig, clock: Clock, fc: FlightController, dut: DutLink,
                    stack: ExitStack) -> "Recording | None":
    """The trial's recording, wired to both links, when ``config.record`` names a folder."""
    if config.record is None:
        return None
    from companion.recording import open_recording

    meta = {"lockstep": config.is_lockstep, "fc": config.fc, "launch": config.launch,
            "autopilot": config.autopilot, "dut": config.dut, "faults": config.faults}
    recording = stack.enter_context(open_recording(config.record, clock,
                                                   frames=config.record_frames, meta=meta))
    if not fc.record_mavlink(recording.mavlink):
        log.warning("--record: no mavlink.tlog with --fc-backend %s (its server owns the "
                    "link); the serial line, frames and result are recorded", config.fc_backend)
    dut.record_serial(recording.serial_chunk)
    return recording


def _fc_options(config: RigConfig) -> dict:
    """Backend options the rig's configuration asks for (MAVLink 2 signing)."""
    if config.signing_key is None:
        return {}
    if config.fc_backend != "pymavlink":
        raise ValueError("MAVLink 2 signing (--signing-key) needs --fc-backend pymavlink")
    from companion.signing import load_signing_key

    return {"signing_key": load_signing_key(config.signing_key)}


def _open_external(url: str, clock: Clock, config: RigConfig, fc_options: dict,
                   faults: TrialFaults, stack: ExitStack) -> FlightController:
    """The client of an autopilot at ``url``; with `mavlink-loss` it listens on a port of its
    own and the relay takes the URL's (where the autopilot sends)."""
    from companion.fc import open_flight_controller
    from companion.fc.url import parse_fc_url

    if not faults.wants_relay:
        fc = open_flight_controller(url, clock, backend=config.fc_backend, **fc_options)
        stack.callback(fc.close)
        return fc
    endpoint = parse_fc_url(url)
    if endpoint.scheme != "udpin":
        raise ValueError(f"fault 'mavlink-loss' relays UDP links the autopilot sends to "
                         f"(udpin://...); {url} is not one")
    fc = open_flight_controller("udpin://127.0.0.1:0", clock, backend=config.fc_backend,
                                **fc_options)
    stack.callback(fc.close)
    relay = faults.mavlink_relay(fc.local_port, clock.now, autopilot_port=endpoint.port)
    stack.callback(relay.close)
    _pump_in_background(stack, relay)
    return fc


def _pump_in_background(stack: ExitStack, relay) -> None:
    stop = threading.Event()
    thread = relay.run_in_background(stop)

    def halt() -> None:
        stop.set()
        thread.join(timeout=2.0)

    stack.callback(halt)


def _run_in_background(stack: ExitStack, vehicle) -> None:
    stop = threading.Event()
    thread = threading.Thread(target=vehicle.run_realtime, kwargs={"stop_event": stop},
                              name="builtin-vehicle", daemon=True)
    thread.start()

    def halt() -> None:
        stop.set()
        thread.join(timeout=2.0)

    stack.callback(halt)


def _open_dut(config: RigConfig, stack: ExitStack, serial: Callable[[ByteLink], ByteLink]
              ) -> tuple[DutLink, "TwinProcess | None"]:
    """The DUT; ``serial`` turns the in-process twin's byte link into the line it talks over
    (a fault's noisy one)."""
    from zynq.video import FrameMode

    mode = FrameMode.EVERY if config.is_lockstep else FrameMode.LATEST
    if config.dut == TWIN:
        from companion.dut_link import open_in_process_twin

        return stack.enter_context(open_in_process_twin(
            mode, serial=serial, controller=config.controller_config())), None
    if config.dut == TWIN_PTY:
        from companion.dut_link import TwinProcess

        twin = stack.enter_context(TwinProcess(lockstep=config.is_lockstep))
        return twin.link, twin
    from companion.dut_link import open_serial_dut
    from companion.video import DisplayOutput

    # The port first: a wrong or busy port is the likelier mistake, and on a headless machine
    # the display's error would hide it.
    display = DisplayOutput()
    link = stack.enter_context(open_serial_dut(config.dut, display))
    display.open()
    return link, None

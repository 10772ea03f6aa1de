"""What differs between the PX4 and the ArduPilot personality, as data.

Mode numbers are the autopilots' own HEARTBEAT custom_mode values: PX4 packs
``(main << 16) | (sub << 24)`` (main 3 POSCTL, 4 AUTO with sub 2 TAKEOFF, 3 LOITER, 6 LAND,
6 OFFBOARD); ArduCopter numbers its modes (0 STABILIZE, 4 GUIDED, 5 LOITER, 9 LAND).
Modes listed under ``known_unsupported`` exist on the real autopilot but not here: asking for
one is refused, not ignored.
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl.vehicle.errors import VehicleConfigError


def px4_custom_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


@dataclass(frozen=True)
class Personality:
    name: str
    modes: dict[str, int]              # supported mode name -> custom_mode
    known_unsupported: dict[str, int]
    boot_mode: str
    hold_mode: str                      # where a finished takeoff ends
    land_mode: str
    track_mode: str                     # the mode that follows SET_POSITION_TARGET_LOCAL_NED
    takeoff_mode: str | None            # PX4 has a takeoff mode; ArduPilot takes off in GUIDED
    streams_at_boot: bool               # PX4 streams from boot; ArduPilot waits to be asked

    def mode_name(self, custom_mode: int) -> str | None:
        for table in (self.modes, self.known_unsupported):
            for name, number in table.items():
                if number == custom_mode:
                    return name
        return None

    def custom_mode(self, name: str) -> int:
        return self.modes[name]


PX4 = Personality(
    name="px4",
    modes={
        "POSCTL": px4_custom_mode(3),
        "AUTO.TAKEOFF": px4_custom_mode(4, 2),
        "AUTO.LOITER": px4_custom_mode(4, 3),
        "AUTO.LAND": px4_custom_mode(4, 6),
        "OFFBOARD": px4_custom_mode(6),
    },
    known_unsupported={
        "MANUAL": px4_custom_mode(1),
        "ALTCTL": px4_custom_mode(2),
        "AUTO.READY": px4_custom_mode(4, 1),
        "AUTO.MISSION": px4_custom_mode(4, 4),
        "AUTO.RTL": px4_custom_mode(4, 5),
        "ACRO": px4_custom_mode(5),
        "STABILIZED": px4_custom_mode(7),
    },
    boot_mode="POSCTL",
    hold_mode="AUTO.LOITER",
    land_mode="AUTO.LAND",
    track_mode="OFFBOARD",
    takeoff_mode="AUTO.TAKEOFF",
    streams_at_boot=True,
)

ARDUPILOT = Personality(
    name="ardupilot",
    modes={"STABILIZE": 0, "GUIDED": 4, "LOITER": 5, "LAND": 9},
    known_unsupported={"ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "CIRCLE": 7, "RTL": 6,
                       "POSHOLD": 16, "BRAKE": 17, "SMART_RTL": 21},
    boot_mode="STABILIZE",
    hold_mode="GUIDED",
    land_mode="LAND",
    track_mode="GUIDED",
    takeoff_mode=None,
    streams_at_boot=False,
)

PERSONALITIES = {p.name: p for p in (PX4, ARDUPILOT)}


def personality_named(name: str) -> Personality:
    try:
        return PERSONALITIES[name]
    except KeyError:
        raise VehicleConfigError(
            f"unknown autopilot personality {name!r}; choose one of {sorted(PERSONALITIES)}"
        ) from None

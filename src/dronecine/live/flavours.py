"""How autopilot families name and enter their modes, take off and leave the vehicle safe.

========  ===================  =====================================================
autopilot  external control     hold / land / return; take-off
========  ===================  =====================================================
PX4        OFFBOARD (main 6)    AUTO.LOITER / AUTO.LAND / AUTO.RTL; AUTO.TAKEOFF + arm
ArduPilot  GUIDED (copter 4)    BRAKE / LAND / RTL; GUIDED + arm + MAV_CMD_NAV_TAKEOFF
========  ===================  =====================================================

Modes are values (:class:`Px4Mode`, :class:`ArduCopterMode`: string enums, each equal to the name
ground stations show), as MAVSDK's ``FlightMode``. Only PX4 is tested (against the real PX4
SITL); the ArduPilot flavour follows ArduCopter's documented custom modes and GUIDED commands.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, Protocol

from dronecine.config import SafeAction
from dronecine.errors import OptionError


class Autopilot(Protocol):
    """What a flavour asks of an autopilot (:class:`~dronecine.live.mavlink.MavlinkAutopilot` has it)."""

    url: str
    M: Any  # pymavlink's MAVLink module (its constants)

    @property
    def state(self) -> Any: ...  # its LinkState

    @property
    def mode(self) -> str: ...

    def param_set(self, name: str, value: float | int, timeout: float = 2.0) -> bool: ...

    def set_mode(self, name: str, timeout: float = 3.0) -> bool: ...

    def arm(self, timeout: float = 30.0) -> bool: ...

    def command(self, command: int, *params: float, timeout: float = 3.0) -> int | None: ...

    def wait_for(self, predicate: Callable[[], bool], timeout: float) -> bool: ...

    def last_text(self) -> str: ...

MAV_AUTOPILOT_ARDUPILOTMEGA = 3  # MAVLink's MAV_AUTOPILOT enum


@dataclass(frozen=True)
class Flavour:
    """How one autopilot family names and enters its modes, takes off, and leaves the vehicle safe."""

    name: str
    control_mode: str  # the mode (a member of the flavour's mode enum) in which it follows external setpoints
    modes: dict[str, tuple[float, float, float]]  # mode -> DO_SET_MODE (base, custom main, custom sub)
    safe_modes: dict[str, str]  # SafeAction (hold / land / rtl) -> the mode that does it

    def mode_name(self, custom_mode: int) -> str:
        raise NotImplementedError

    def safe_mode(self, action: SafeAction) -> str:
        return self.safe_modes[action]

    def take_off(self, ap: Autopilot, altitude: float, deadline: float) -> None:
        """Arm and start the climb to ``altitude`` m (an :class:`OptionError` names the step that failed)."""
        raise NotImplementedError

    def after_take_off(self, ap: Autopilot) -> None:
        """Once at altitude: wait for the hover the flavour's take-off ends in."""

    def took_off(self, ap: Autopilot, altitude: float) -> bool:
        """The climb is done: at ``altitude`` within 0.3 m."""
        p = ap.state.position_ned
        return p is not None and -p[2] > altitude - 0.3


class Px4Flavour(Flavour):
    def mode_name(self, custom_mode: int) -> str:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        for name, (_, m, s) in self.modes.items():
            if m == main and (s == sub or main != 4):
                return name
        return f"PX4({main},{sub})"

    def take_off(self, ap: Autopilot, altitude: float, deadline: float) -> None:
        """AUTO.TAKEOFF to MIS_TAKEOFF_ALT, then arm."""
        ap.param_set("MIS_TAKEOFF_ALT", float(altitude))
        if not ap.set_mode(Px4Mode.AUTO_TAKEOFF):
            raise OptionError(f"--mavlink {ap.url}: AUTO.TAKEOFF refused (mode {ap.mode})")
        if not ap.arm(max(deadline - time.monotonic(), 1.0)):
            raise OptionError(f"--mavlink {ap.url}: arming refused: {ap.last_text()}")

    def after_take_off(self, ap: Autopilot) -> None:
        """AUTO.TAKEOFF ends in AUTO.LOITER: wait for it, so OFFBOARD follows a hover."""
        ap.wait_for(lambda: ap.state.mode == Px4Mode.AUTO_LOITER, 10.0)

    def took_off(self, ap: Autopilot, altitude: float) -> bool:
        """At altitude, or PX4 says so itself: AUTO.TAKEOFF handed over to AUTO.LOITER, at least half
        way up (its own acceptance ends the climb short of MIS_TAKEOFF_ALT: 1.68 m of 2.2 m, seen
        on SITL under load; the approach then climbs the rest)."""
        p = ap.state.position_ned
        return super().took_off(ap, altitude) or (
            p is not None and ap.state.armed and ap.state.mode == Px4Mode.AUTO_LOITER and -p[2] > 0.5 * altitude)


class ArduPilotFlavour(Flavour):
    def mode_name(self, custom_mode: int) -> str:
        for name, (_, m, _) in self.modes.items():
            if m == custom_mode:
                return name
        return f"ArduCopter({custom_mode})"

    def take_off(self, ap: Autopilot, altitude: float, deadline: float) -> None:
        """GUIDED, arm, MAV_CMD_NAV_TAKEOFF."""
        if not ap.set_mode(ArduCopterMode.GUIDED) or not ap.arm(max(deadline - time.monotonic(), 1.0)):
            raise OptionError(f"--mavlink {ap.url}: GUIDED + arm refused: {ap.last_text()}")
        ap.command(ap.M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, altitude)


class Px4Mode(StrEnum):
    """PX4's flight modes, as its ground stations name them (each equal to its name as a string)."""

    MANUAL = "MANUAL"
    ALTCTL = "ALTCTL"
    POSCTL = "POSCTL"
    AUTO_READY = "AUTO.READY"
    AUTO_TAKEOFF = "AUTO.TAKEOFF"
    AUTO_LOITER = "AUTO.LOITER"
    AUTO_MISSION = "AUTO.MISSION"
    AUTO_RTL = "AUTO.RTL"
    AUTO_LAND = "AUTO.LAND"
    AUTO_FOLLOW_TARGET = "AUTO.FOLLOW_TARGET"
    AUTO_PRECLAND = "AUTO.PRECLAND"
    ACRO = "ACRO"
    OFFBOARD = "OFFBOARD"
    STABILIZED = "STABILIZED"


class ArduCopterMode(StrEnum):
    """ArduCopter's flight modes (the ones dronecine can ask for)."""

    STABILIZE = "STABILIZE"
    ALT_HOLD = "ALT_HOLD"
    AUTO = "AUTO"
    GUIDED = "GUIDED"
    LOITER = "LOITER"
    RTL = "RTL"
    LAND = "LAND"
    BRAKE = "BRAKE"
    FOLLOW = "FOLLOW"


_CUSTOM = 1.0  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
P, A = Px4Mode, ArduCopterMode
PX4 = Px4Flavour("PX4", P.OFFBOARD, {
    P.MANUAL: (_CUSTOM, 1, 0), P.ALTCTL: (_CUSTOM, 2, 0), P.POSCTL: (_CUSTOM, 3, 0),
    P.AUTO_TAKEOFF: (_CUSTOM, 4, 2), P.AUTO_LOITER: (_CUSTOM, 4, 3), P.AUTO_MISSION: (_CUSTOM, 4, 4),
    P.AUTO_RTL: (_CUSTOM, 4, 5), P.AUTO_LAND: (_CUSTOM, 4, 6), P.AUTO_FOLLOW_TARGET: (_CUSTOM, 4, 8),
    P.AUTO_READY: (_CUSTOM, 4, 1), P.AUTO_PRECLAND: (_CUSTOM, 4, 9),
    P.ACRO: (_CUSTOM, 5, 0), P.OFFBOARD: (_CUSTOM, 6, 0), P.STABILIZED: (_CUSTOM, 7, 0),
}, {"hold": P.AUTO_LOITER, "land": P.AUTO_LAND, "rtl": P.AUTO_RTL})
ARDUPILOT = ArduPilotFlavour("ArduPilot", A.GUIDED, {
    A.STABILIZE: (_CUSTOM, 0, 0), A.ALT_HOLD: (_CUSTOM, 2, 0), A.AUTO: (_CUSTOM, 3, 0), A.GUIDED: (_CUSTOM, 4, 0),
    A.LOITER: (_CUSTOM, 5, 0), A.RTL: (_CUSTOM, 6, 0), A.LAND: (_CUSTOM, 9, 0), A.BRAKE: (_CUSTOM, 17, 0),
    A.FOLLOW: (_CUSTOM, 23, 0),
}, {"hold": A.BRAKE, "land": A.LAND, "rtl": A.RTL})
del P, A


def flavour_of(autopilot: int) -> Flavour:
    """The flavour of a HEARTBEAT's ``autopilot`` field (MAV_AUTOPILOT): ArduPilot's, else PX4's."""
    return ARDUPILOT if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA else PX4


__all__ = ["ARDUPILOT", "PX4", "ArduCopterMode", "Autopilot", "Flavour", "Px4Mode", "flavour_of"]

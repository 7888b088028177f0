"""Autopilot parameter profiles (``--autopilot-params NAME``): written for a flight, restored after.

A profile is a short list of PX4 parameters with the value a filming flight wants, each within
the range PX4's parameter reference documents for it (checked here, before anything is written).
:class:`AppliedProfile` reads each parameter's value first, writes the profile's, confirms every
write, and puts the values it read back when the flight ends, whatever ends it. Nothing is written
unless the user names a profile, and what will be written is shown first (:func:`describe`).

``filming`` (docs/method.md section 21): the heading is the camera's pan, so its response is the
framing's. Identified on PX4 SIH (``dronecine identify``), the heading's rate answers its setpoint
with a 0.4 s lag, and a 60 deg heading step overshoots by 14 deg. ``MC_YAWRATE_K`` 2 (the yaw rate
loop's gain, PX4 range 0.01-5) brings the step's overshoot to 4.5 deg and its 90 % rise from
0.82 s to 0.72 s (``MC_YAW_P`` at its maximum of 5 instead made the overshoot 24 deg and framed
worse). Measured in docs/results.md, "The same shot on the autopilot". A real airframe's yaw loop
is its own: identify it before flying a profile.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from dronecine.errors import DronecineError, OptionError

if TYPE_CHECKING:  # the profiles are read by the command line's parser: no MAVLink import for that
    from dronecine.live.mavlink import MavlinkAutopilot


@dataclass(frozen=True)
class ParamChange:
    name: str
    value: float
    minimum: float  # PX4's documented range (parameter reference, v1.16)
    maximum: float
    default: float  # PX4 v1.16's default, for the record
    why: str


PROFILES: dict[str, tuple[ParamChange, ...]] = {
    "filming": (
        ParamChange("MC_YAWRATE_K", 2.0, 0.01, 5.0, 1.0,
                    "yaw rate controller gain: the pan's rate loop, which SIH answers in 0.4 s"),
    ),
}


def profile(name: str) -> tuple[ParamChange, ...]:
    """The profile ``name``, every value checked against its documented range."""
    if name not in PROFILES:
        raise OptionError(f"--autopilot-params {name!r}: unknown profile; known: {', '.join(PROFILES)}")
    changes = PROFILES[name]
    for c in changes:
        if not c.minimum <= c.value <= c.maximum:
            raise OptionError(f"--autopilot-params {name}: {c.name} = {c.value:g} is outside PX4's range "
                              f"[{c.minimum:g}, {c.maximum:g}]")
    return changes


def describe(name: str) -> list[str]:
    """What the profile writes, one line per parameter (shown before it is applied)."""
    return [f"{c.name} = {c.value:g} (PX4 default {c.default:g}, range {c.minimum:g}..{c.maximum:g}): {c.why}"
            for c in profile(name)]


class AppliedProfile:
    """``with AppliedProfile(ap, "filming", say):`` the profile written (and each write confirmed)
    on entry, every parameter's earlier value written back on exit."""

    def __init__(self, ap: MavlinkAutopilot, name: str | None, say: Callable[[str], None] = lambda _: None) -> None:
        self.ap = ap
        self.name = name
        self.say = say
        self.changes: Sequence[ParamChange] = profile(name) if name is not None else ()
        self.saved: dict[str, float] = {}

    def __enter__(self) -> AppliedProfile:
        if not self.changes:
            return self
        for line in describe(str(self.name)):
            self.say(f"autopilot parameter: {line}")
        try:
            for c in self.changes:
                old = self.ap.param_get(c.name)
                if old is None:
                    raise DronecineError(f"--autopilot-params {self.name}: the autopilot does not answer for "
                                         f"{c.name} (not PX4, or another version)")
                self.saved[c.name] = old
                if not self.ap.param_set(c.name, float(c.value)) or \
                        abs(self.ap.state.params.get(c.name, float("nan")) - c.value) > 1e-4 * max(1.0, abs(c.value)):
                    raise DronecineError(f"--autopilot-params {self.name}: the autopilot did not take {c.name} = "
                                         f"{c.value:g}")
        except BaseException:
            self.restore()
            raise
        return self

    def restore(self) -> None:
        """Every parameter written back as it was (those that fail are named, the rest still go)."""
        failed = [name for name, value in self.saved.items() if not self.ap.param_set(name, value)]
        if self.saved:
            self.say("autopilot parameters restored: " + ", ".join(f"{k} = {v:g}" for k, v in self.saved.items()
                                                                   if k not in failed))
        if failed:
            self.say(f"autopilot parameters NOT restored (no confirmation): {', '.join(failed)}")
        self.saved = {}

    def __exit__(self, *exc: object) -> None:
        self.restore()


__all__ = ["PROFILES", "AppliedProfile", "ParamChange", "describe", "profile"]

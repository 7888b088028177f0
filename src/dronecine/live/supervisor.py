"""The phases and fail-safes of a live flight: one table of condition -> action.

The live world asks the :class:`Supervisor` once per control tick, with a :class:`Status` read
from one reading of the clock and the link (no clock, no I/O here, so every row is tested by
hand: ``tests/test_supervisor.py``). :data:`RULES` is the table, first match wins:

========================  ==============================================  ======================================
rule                      condition                                       action
========================  ==============================================  ======================================
``interrupted``           Ctrl-C or SIGTERM                               end: the ``--at-end`` action
``link-lost``             no autopilot heartbeat for ``heartbeat_timeout``  end: stop commanding (nothing to send to)
``autopilot-failsafe``    the autopilot left the control mode by its own  end: stop commanding, never ask back
                          failsafe (low battery, RC or data link loss)
``pilot-takeover``        the mode left the control mode (a pilot, a GCS)  end: stop commanding, never ask back
``follow-left``           the autopilot's own follow mode was left         end: stop following
``duration``              filmed ``--duration`` seconds                   end: the ``--at-end`` action
``outside-geofence``      the vehicle's estimate outside the fence + 0.5 m end: hold
``approach-stale``        the stream stale on the way to the start pose    end: hold (the flight never began)
``stream-lost``           stream stale, held for ``lost_action_after_s``  end: the ``--on-lost`` action
``stream-stale``          no good skeleton frame for ``--lost-timeout``    hold position, facing the subject
``film``                  otherwise                                       the director's command
========================  ==============================================  ======================================

The duration, the geofence and the stream-lost rows count from the start of filming; during
the approach (``phase="approach"``) they do not apply.

"End" actions are carried out by the autopilot flavour (:mod:`dronecine.live.mavlink`: PX4's
AUTO.LOITER / AUTO.LAND / AUTO.RTL, ArduPilot's BRAKE / LAND / RTL), and only while dronecine
still commands the vehicle: once a pilot or a failsafe has it, dronecine sends nothing more.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from dronecine.config import FlightConfig, SafeAction

Verdict = Literal["film", "hold", "end"]
GEOFENCE_MARGIN_M = 0.5  # the vehicle's own tracking error before it counts as outside the fence


@dataclass(frozen=True)
class Status:
    """What one tick knows, from one reading of the clock and the link."""

    t: float  # s since filming began (since the approach began, during it)
    phase: str = "film"  # approach | film | hold
    interrupted: bool = False
    heartbeat_age: float = 0.0  # s since the autopilot's last heartbeat
    mode: str = "OFFBOARD"
    control_mode: str = "OFFBOARD"  # the flavour's external-control mode
    commanding: bool = True  # dronecine holds the vehicle in the control mode
    follow_mode: str | None = None  # the autopilot flies itself in this mode (PX4 Follow Target)
    failsafe: str | None = None  # the autopilot's own failsafe, as it announced it (None: none)
    stream_age: float = 0.0  # s since the newest good skeleton frame arrived
    fence_excess_m: float = -math.inf  # how far the vehicle is outside the geofence / ceiling (m)


@dataclass(frozen=True)
class Decision:
    verdict: Verdict
    rule: str
    reason: str = ""  # the end reason, or the event that starts a hold
    action: SafeAction | None = None  # the safe action to ask the autopilot for at the end
    stop_commanding: bool = False  # never send another setpoint (someone else has the vehicle)


@dataclass(frozen=True)
class Rule:
    name: str
    condition: str  # what a person reads (the table above)
    decide: Callable[[Supervisor, Status], Decision | None]


def _interrupted(sv: Supervisor, s: Status) -> Decision | None:
    if s.interrupted:
        return Decision("end", "interrupted", "interrupted (Ctrl-C)", sv.flight.at_end)
    return None


def _link_lost(sv: Supervisor, s: Status) -> Decision | None:
    if s.heartbeat_age > sv.flight.heartbeat_timeout_s:
        return Decision("end", "link-lost",
                        f"autopilot heartbeat lost for {sv.flight.heartbeat_timeout_s:g} s: stopped commanding",
                        stop_commanding=True)
    return None


def _left_control(s: Status) -> bool:
    return s.commanding and s.mode != s.control_mode


def _failsafe(sv: Supervisor, s: Status) -> Decision | None:
    if (_left_control(s) or (s.follow_mode is not None and s.mode != s.follow_mode)) and s.failsafe is not None:
        return Decision("end", "autopilot-failsafe",
                        f"autopilot failsafe ({s.failsafe}): the mode changed to {s.mode}, stopped commanding",
                        stop_commanding=True)
    return None


def _takeover(sv: Supervisor, s: Status) -> Decision | None:
    if _left_control(s):
        return Decision("end", "pilot-takeover",
                        f"the mode changed to {s.mode} (pilot or another client): stopped commanding",
                        stop_commanding=True)
    return None


def _follow_left(sv: Supervisor, s: Status) -> Decision | None:
    if s.follow_mode is not None and s.mode != s.follow_mode:
        return Decision("end", "follow-left", f"the mode changed to {s.mode} (pilot or another client): "
                                              "stopped following", stop_commanding=True)
    return None


def _filming(s: Status) -> bool:
    return s.phase != "approach"


def _duration(sv: Supervisor, s: Status) -> Decision | None:
    d = sv.flight.duration_s
    if d is not None and _filming(s) and s.t > d + 1e-9:
        return Decision("end", "duration", f"filmed {d:g} s", sv.flight.at_end)
    return None


def _geofence(sv: Supervisor, s: Status) -> Decision | None:
    if _filming(s) and s.fence_excess_m > GEOFENCE_MARGIN_M:
        return Decision("end", "outside-geofence", "the vehicle is outside the geofence: holding", "hold")
    return None


def _stream(sv: Supervisor, s: Status) -> Decision | None:
    f = sv.flight
    if s.stream_age <= f.lost_timeout_s:
        return None
    if not _filming(s):
        return Decision("end", "approach-stale", f"skeleton stream stale for {f.lost_timeout_s:g} s during the "
                                                 "approach: holding", "hold")
    since = sv.holding_since if sv.holding_since is not None else s.t
    if s.t - since >= f.lost_action_after_s:
        return Decision("end", "stream-lost",
                        f"skeleton stream lost for {f.lost_timeout_s + f.lost_action_after_s:g} s: {f.on_lost}",
                        f.on_lost)
    return Decision("hold", "stream-stale", f"skeleton stream stale for {f.lost_timeout_s:g} s: holding, "
                                            "facing the subject")


RULES: tuple[Rule, ...] = (
    Rule("interrupted", "Ctrl-C or SIGTERM", _interrupted),
    Rule("link-lost", "no autopilot heartbeat for heartbeat_timeout_s", _link_lost),
    Rule("autopilot-failsafe", "the autopilot left the control mode by its own failsafe", _failsafe),
    Rule("pilot-takeover", "the mode left the control mode (a pilot or another client)", _takeover),
    Rule("follow-left", "the autopilot's own follow mode was left", _follow_left),
    Rule("duration", "filmed --duration seconds", _duration),
    Rule("outside-geofence", "the vehicle's estimate outside the geofence or ceiling by more than 0.5 m", _geofence),
    Rule("approach-stale", "no good skeleton frame for --lost-timeout on the way to the start pose", _stream),
    Rule("stream-lost", "the stream stale and held for lost_action_after_s", _stream),
    Rule("stream-stale", "no good skeleton frame for --lost-timeout", _stream),
)


class Supervisor:
    """Steps the table once per tick; remembers only when the current hold began."""

    def __init__(self, flight: FlightConfig) -> None:
        self.flight = flight
        self.holding_since: float | None = None

    def decide(self, s: Status) -> Decision:
        """The first rule of :data:`RULES` that applies (``film`` when none does). A stale stream
        starts a hold at this tick; a fresh one ends it."""
        seen: set[int] = set()
        for rule in RULES:
            if id(rule.decide) in seen:  # one function may serve two rows (stream lost / stale)
                continue
            seen.add(id(rule.decide))
            d = rule.decide(self, s)
            if d is None:
                continue
            if d.verdict == "hold" and self.holding_since is None:
                self.holding_since = s.t
            return d
        self.holding_since = None
        return Decision("film", "film")

    @property
    def holding(self) -> bool:
        return self.holding_since is not None


__all__ = ["GEOFENCE_MARGIN_M", "RULES", "Decision", "Rule", "Status", "Supervisor", "Verdict"]

"""Where a step of the closed loop goes (``dronecine bench``'s ``loop``; issue 31): the time of each
part of the loop per 120 Hz step, for one drone and for a crew.

Each part's methods are timed where they are defined, by a wrapper put on their class for the
run and taken off after it (the episode itself is the one ``run_episode`` / ``run_crew`` flies:
nothing else changes). The parts, exclusive of one another:

=============  ==================================================================================
``director``   ``Director.step`` less the parts below that it calls (its own arithmetic: frames,
               filters, targets, the last resort)
``planner``    the planner's ``plan`` and ``observe``
``guard``      the performers' guard and the crew's (``update``, ``route``, ``constrain``, ...)
``shaper``     ``ReferenceShaper.step`` less the guard's calls inside it
``aim``        the camera aim (``CameraAim``) and its PID
``estimate``   the relative estimate (``RelativeSubjectEstimator``) and the vehicle's estimate
``recorder``   ``Recorder.record``
``monitor``    a crew's camera monitors and their stream's quality maps, and the editor's cut
``world``      the stage's tick less the directors, the recorders and the monitors: the
               vehicles, the subject sensor, the cameras, the observations
``metrics``    the episode's frame metrics and summary after it, per step
=============  ==================================================================================

The wrappers cost about a microsecond a call, so the parts add up to a little more than the
untimed step (``step_us``, flown without them in the same run, is the figure to compare runs by);
the parts but ``metrics`` add up to the timed step (``timed_step_us``).
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from typing import Any

from dronecine.camera.aim import CameraAim, ScreenPID
from dronecine.config import EpisodeConfig
from dronecine.director import Director
from dronecine.editing import Cutter
from dronecine.episode import run_crew
from dronecine.guidance import ReferenceShaper
from dronecine.metrics import frame_metrics, summarize
from dronecine.monitor import Monitor
from dronecine.planners.paper import PaperPlanner
from dronecine.records import Recorder
from dronecine.relative import RelativeSubjectEstimator
from dronecine.safety import SafetyGuard
from dronecine.separation import CrewGuard
from dronecine.skeleton import Motion
from dronecine.stage import SimulatedStage
from dronecine.vehicles.base import SimulatedVehicle

PARTS = ("director", "planner", "guard", "shaper", "aim", "estimate", "recorder", "monitor", "world", "metrics")

# (class, method, the timer it counts towards)
TIMED: tuple[tuple[type, str, str], ...] = (
    (SimulatedStage, "tick", "tick"),
    (Director, "step", "director_total"),
    (PaperPlanner, "plan", "planner"), (PaperPlanner, "observe", "planner"),
    (SafetyGuard, "update", "guard"), (SafetyGuard, "route", "guard"), (SafetyGuard, "constrain", "guard"),
    (SafetyGuard, "standoff", "guard"), (SafetyGuard, "keep_out", "guard"),
    (CrewGuard, "update", "guard"),
    (ReferenceShaper, "step", "shaper_total"),
    (CameraAim, "command", "aim"), (CameraAim, "measure", "aim"), (CameraAim, "lose", "aim"),
    (ScreenPID, "update", "aim"),
    (RelativeSubjectEstimator, "predict", "estimate"), (RelativeSubjectEstimator, "update", "estimate"),
    (SimulatedVehicle, "estimate", "estimate"),
    (Recorder, "record", "recorder"),
    (Monitor, "read", "monitor"), (Cutter, "cut", "monitor"),
)


@contextmanager
def timed(totals: dict[str, float], stack: list[str]) -> Iterator[None]:
    """Every method of :data:`TIMED` timed into ``totals`` while the block runs. A call nested in
    another timed call of a *different* timer counts for its own timer and is also noted under
    ``"<outer> in <inner>"`` (``stack`` keeps the open timers), so exclusive times can be taken."""
    saved: list[tuple[type, str, Any]] = []

    def wrap(fn: Callable, name: str) -> Callable:
        def timed_call(*args, **kwargs):
            outer = stack[-1] if stack else None
            stack.append(name)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.perf_counter() - t0
                stack.pop()
                if outer != name:  # a recursive call (CrewGuard -> SafetyGuard) counts once
                    totals[name] += dt
                    for o in set(stack):
                        if o != name:
                            totals[f"{name} in {o}"] += dt
        return timed_call

    for cls, method, name in TIMED:
        fn = cls.__dict__.get(method)
        if fn is None:
            continue
        saved.append((cls, method, fn))
        setattr(cls, method, wrap(fn, name))
    try:
        yield
    finally:
        for cls, method, fn in saved:
            setattr(cls, method, fn)


def loop_cost(motion: Motion, vehicle: str = "point-mass", drones: int = 1, method: str = "paper") -> dict:
    """µs per 120 Hz step of each part of :data:`PARTS` (``<part>_us_per_step``), and the step
    untimed (``step_us``), for ``drones`` drones flying ``method`` on ``vehicle``."""
    cfg = replace(EpisodeConfig(), vehicle=vehicle, method=method)
    t0 = time.perf_counter()
    recs = run_crew(motion, cfg, drones)
    untimed = time.perf_counter() - t0
    steps = recs[0].sim_steps
    totals: dict[str, float] = defaultdict(float)
    with timed(totals, []):
        recs = run_crew(motion, cfg, drones)
    t0 = time.perf_counter()
    for rec in recs:
        summarize(rec, frame_metrics(rec, motion))
    metrics = time.perf_counter() - t0
    inner = ("planner", "guard", "aim", "estimate")
    shaper = totals["shaper_total"] - totals["guard in shaper_total"]
    # the shaper runs inside the director, and the guard inside both: its time is taken off once
    in_shaper = totals["shaper_total in director_total"] - totals["guard in shaper_total"]
    director = totals["director_total"] - sum(totals[f"{p} in director_total"] for p in inner) - in_shaper
    world = totals["tick"] - totals["director_total in tick"] - totals["recorder in tick"] - totals["monitor in tick"] \
        - (totals["estimate in tick"] - totals["estimate in director_total"])
    # the vehicle's estimate is read by the stage (its tick): the estimate part counts it, the world not
    # each part as the ticks spent it (a stage's start reads an estimate too, before any tick)
    parts = {"director": director, "planner": totals["planner in tick"], "guard": totals["guard in tick"],
             "shaper": shaper, "aim": totals["aim in tick"], "estimate": totals["estimate in tick"],
             "recorder": totals["recorder in tick"], "monitor": totals["monitor in tick"], "world": world,
             "metrics": metrics}
    out: dict = {"vehicle": vehicle, "drones": drones, "method": method, "steps": steps,
                 "step_us": untimed / steps * 1e6, "timed_step_us": totals["tick"] / steps * 1e6}
    out.update({f"{p}_us_per_step": parts[p] / steps * 1e6 for p in PARTS})
    return out


__all__ = ["PARTS", "TIMED", "loop_cost", "timed"]

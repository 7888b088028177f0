"""A camera plan: the azimuth around the subject over a choreography's time (the record
``dronecine plan-offline`` writes and method ``rehearsed`` flies)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dronecine.errors import InputError
from dronecine.files import atomic_output, read_json

PLAN_VERSION = 1


@dataclass
class AzimuthPlan:
    """Planned camera azimuth around the subject (degrees, unwrapped) on a time grid."""

    t: np.ndarray
    azimuth_deg: np.ndarray
    clip: str = ""
    cost_deg: float = float("nan")  # mean planned viewpoint error (the path itself, no dynamics)
    info: dict = field(default_factory=dict)
    # (N, 2) the centre to orbit, on the same grid: the rehearsal's horizontal centroid, smoothed
    centroid_xy: np.ndarray | None = None
    # the rehearsal itself for online alignment: frame times (M,) and joints (M, 13, 3), finer than ``t``
    rehearsal_t: np.ndarray | None = None
    rehearsal_joints: np.ndarray | None = None

    def centroid_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The rehearsal's horizontal centroid and its velocity at ``t`` (linear between grid
        points, held outside)."""
        if self.centroid_xy is None:
            raise ValueError("this plan has no centroid track")
        return _linear(self.t, self.centroid_xy, t)

    def at(self, t: float) -> tuple[float, float]:
        """Azimuth (deg) and its rate (deg/s) at time ``t`` (linear between grid points, held
        outside the plan)."""
        az, rate = _linear(self.t, self.azimuth_deg, t)
        return float(az), float(rate)

    def to_dict(self) -> dict:
        return {"version": PLAN_VERSION, "clip": self.clip, "cost_deg": self.cost_deg, "info": self.info,
                "t": [round(float(x), 4) for x in self.t],
                "azimuth_deg": [round(float(x), 3) for x in self.azimuth_deg],
                **({} if self.centroid_xy is None else
                   {"centroid_xy": [[round(float(a), 4), round(float(b), 4)] for a, b in self.centroid_xy]}),
                **({} if self.rehearsal_t is None or self.rehearsal_joints is None else
                   {"rehearsal": {"t": [round(float(x), 4) for x in self.rehearsal_t],
                                  "joints": np.round(self.rehearsal_joints, 4).tolist()}})}

    def write(self, path: str | Path) -> None:
        with atomic_output(path) as f:
            f.write(json.dumps(self.to_dict(), indent=1) + "\n")


def _linear(ts: np.ndarray, values: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """``values`` (on the grid ``ts``) at ``t`` by linear interpolation, and its rate; held, at
    rate zero, outside the grid."""
    if t <= ts[0]:
        return np.array(values[0], dtype=float), np.zeros_like(values[0], dtype=float)
    if t >= ts[-1]:
        return np.array(values[-1], dtype=float), np.zeros_like(values[-1], dtype=float)
    k = int(np.searchsorted(ts, t, side="right")) - 1
    h = ts[k + 1] - ts[k]
    rate = (values[k + 1] - values[k]) / h
    return values[k] + (t - ts[k]) * rate, rate


def read_plan(path: str | Path) -> AzimuthPlan:
    """A plan file written by :meth:`AzimuthPlan.write` (``dronecine plan-offline``)."""
    p = Path(path)
    d = read_json(p, "plan file")
    if not isinstance(d, dict) or d.get("version") != PLAN_VERSION:
        raise InputError(p, f"not a version {PLAN_VERSION} plan file")
    try:
        t = np.asarray(d["t"], dtype=float)
        az = np.asarray(d["azimuth_deg"], dtype=float)
    except (KeyError, TypeError, ValueError):
        raise InputError(p, "a plan needs numeric 't' and 'azimuth_deg' lists") from None
    if t.ndim != 1 or t.shape != az.shape or t.size < 2 or not np.all(np.isfinite(t)) \
            or not np.all(np.isfinite(az)) or not np.all(np.diff(t) > 0):
        raise InputError(p, "'t' must increase, with one finite azimuth per time (at least two)")
    c = None
    if "centroid_xy" in d:
        try:
            c = np.asarray(d["centroid_xy"], dtype=float)
        except (TypeError, ValueError):
            raise InputError(p, "'centroid_xy' must be a list of [x, y] pairs") from None
        if c.shape != (t.size, 2) or not np.all(np.isfinite(c)):
            raise InputError(p, f"'centroid_xy' needs {t.size} finite [x, y] pairs, one per time")
    rt = rj = None
    if "rehearsal" in d:
        try:
            rt = np.asarray(d["rehearsal"]["t"], dtype=float)
            rj = np.asarray(d["rehearsal"]["joints"], dtype=float)
        except (KeyError, TypeError, ValueError):
            raise InputError(p, "'rehearsal' needs numeric 't' and 'joints'") from None
        if rt.ndim != 1 or rj.shape != (rt.size, 13, 3) or not np.all(np.isfinite(rj)) or not np.all(np.diff(rt) > 0):
            raise InputError(p, f"'rehearsal' needs increasing 't' and {rt.size} finite 13 x 3 joint frames")
    return AzimuthPlan(t, az, str(d.get("clip", "")), float(d.get("cost_deg", float("nan"))), dict(d.get("info", {})),
                       c, rt, rj)


__all__ = ["PLAN_VERSION", "AzimuthPlan", "read_plan"]

"""How well can the dancer's travel direction be predicted from the causal history?

The metric's moving optimum is perpendicular to the centroid's 0.5 s window displacement
(evaluation spec section 3), and `tools/predictive_oracle.py` shows that knowing its *future*
direction is most of what `predictive` lacks. This study measures, on the clips given, the mean
error δ₁₈₀ (degrees, 0–90; a direction drawn at random averages 45°) between the window's
direction τ seconds ahead and five causal predictors, over the samples that move then:

    current        the present window's direction
    last moving    the window's direction when the subject last moved (carried over stills)
    axis 3 s       the principal axis of the centroid's path over the last 3 s
    ridge          a ridge regression of the future window (in the body's frame) on the present
                   window, centroid velocity and every joint's position and velocity relative
                   to the centroid, trained on the *other* clips (leave one clip out)
    nearest        the axial mean of the future windows of the 15 most similar moments of the
                   other clips (the same features, standardized; motion matching)
    own past       the axial mean of the future windows (world frame) of the 7 most similar
                   moments of the clip's own past whose future is already seen by then (a
                   performance repeats its steps: motion matching against itself, causal)

    python tools/direction_study.py [--data ../shared/data/cmu]

A diagnostic for developers: it prints one row per horizon.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table
from scipy.spatial import cKDTree

from dronecine.config import QualityConfig
from dronecine.geometry import delta180
from dronecine.guidance import facing_azimuth
from dronecine.motion import find_motion_files, load_motion
from dronecine.skeleton import Motion, centroid
from dronecine.viewpoint import displacement

RATE = 30.0  # Hz, the metric's frames
HORIZONS_S = (0.3, 0.6, 1.0)
VELOCITY_S = 0.1
NEIGHBOURS = 15
OWN_NEIGHBOURS = 7
OWN_MIN_PAST_S = 1.0  # before this much usable past, "own past" is the present direction
RIDGE = 1.0


def to_body(v: np.ndarray, facing: np.ndarray) -> np.ndarray:
    """``(..., 2)`` world vectors in the frame of the body facing ``facing`` (rad)."""
    c, s = np.cos(facing), np.sin(facing)
    return np.stack([c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1]], axis=-1)


@dataclass
class Clip:
    window: np.ndarray  # (N, 2) world window displacement
    moving: np.ndarray  # (N,) the metric's rule on it
    facing: np.ndarray  # (N,) rad
    features: np.ndarray  # (N, F), body frame
    window_body: np.ndarray  # (N, 2)
    centre: np.ndarray  # (N, 2)


def clip_features(m: Motion, cfg: QualityConfig) -> Clip:
    t = np.arange(0.0, m.duration, 1.0 / RATE)
    d = displacement(t, m.t, m.joints, cfg.window_s)
    joints = m.joints[[m.frame_at(x) for x in t]]
    c = centroid(joints)[:, :2]
    facing = np.array([facing_azimuth(j) for j in joints])
    rel = joints[:, :, :2] - c[:, None, :]
    k = int(round(VELOCITY_S * RATE))
    vc, vrel = np.zeros_like(c), np.zeros_like(rel)
    vc[k:] = (c[k:] - c[:-k]) / VELOCITY_S
    vrel[k:] = (rel[k:] - rel[:-k]) / VELOCITY_S
    db = to_body(d, facing)
    x = np.concatenate([db, to_body(vc, facing), to_body(vrel, facing[:, None]).reshape(len(t), -1),
                        to_body(rel, facing[:, None]).reshape(len(t), -1)], axis=1)
    moving = np.hypot(d[:, 0], d[:, 1]) / cfg.window_s >= cfg.speed_threshold
    return Clip(d, moving, facing, x, db, c)


def axial_mean(v: np.ndarray) -> np.ndarray:
    """The length-weighted mean direction (deg) of ``(..., K, 2)`` axes, over ``K``."""
    doubled = np.hypot(v[..., 0], v[..., 1]) * np.exp(2j * np.arctan2(v[..., 1], v[..., 0]))
    return np.degrees(np.angle(doubled.sum(axis=-1))) / 2


def own_past(me: Clip, lag: int, angle: np.ndarray) -> np.ndarray:
    """``own past``: at sample k, the candidates are the moments k' with k' + lag <= k (their future
    window seen by k), standardized on the clip's past only."""
    n = len(me.window) - lag
    out = angle[:n].copy()
    first = int(OWN_MIN_PAST_S * RATE)
    for k in range(n):
        m = k - lag + 1
        if m < first:
            continue
        past = me.features[:k + 1]
        sd = past.std(axis=0) + 1e-9
        d = (((me.features[:m] - me.features[k]) / sd) ** 2).sum(axis=1)
        idx = np.argsort(d)[:OWN_NEIGHBOURS]
        out[k] = axial_mean(me.window[idx + lag][None])[0]
    return out


def predictions(clips: list[Clip], i: int, lag: int) -> dict[str, np.ndarray]:
    """Predicted window directions (deg) for clip ``i`` at every sample with a future ``lag`` on."""
    me = clips[i]
    n = len(me.window) - lag
    angle = np.degrees(np.arctan2(me.window[:, 1], me.window[:, 0]))
    seen = np.flatnonzero(me.moving)
    last = np.full(len(angle), np.nan)
    if seen.size:
        j = np.searchsorted(seen, np.arange(len(angle)), side="right") - 1
        last = np.where(j >= 0, angle[seen[np.maximum(j, 0)]], angle)
    axis = np.empty(n)
    span = int(3.0 * RATE)
    for k in range(n):
        seg = me.centre[max(0, k - span):k + 1]
        seg = seg - seg.mean(axis=0)
        _, vecs = np.linalg.eigh(seg.T @ seg) if len(seg) > 2 else (None, np.eye(2))
        axis[k] = np.degrees(np.arctan2(vecs[1, -1], vecs[0, -1]))
    train_x = np.concatenate([c.features[:-lag] for j, c in enumerate(clips) if j != i])
    train_y = np.concatenate([c.window_body[lag:] for j, c in enumerate(clips) if j != i])
    design = np.column_stack([train_x, np.ones(len(train_x))])
    w = np.linalg.solve(design.T @ design + RIDGE * np.eye(design.shape[1]), design.T @ train_y)
    ridge_b = np.column_stack([me.features[:n], np.ones(n)]) @ w
    mu, sd = train_x.mean(axis=0), train_x.std(axis=0) + 1e-9
    _, idx = cKDTree((train_x - mu) / sd).query((me.features[:n] - mu) / sd, k=NEIGHBOURS)
    nearest_b = axial_mean(train_y[idx])
    face = np.degrees(me.facing[:n])
    return {"current": angle[:n], "last moving": last[:n], "axis 3 s": axis,
            "ridge": np.degrees(np.arctan2(ridge_b[:, 1], ridge_b[:, 0])) + face, "nearest": nearest_b + face,
            "own past": own_past(me, lag, angle)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu"))
    args = ap.parse_args()
    cfg = QualityConfig()
    clips = [clip_features(load_motion(f), cfg) for f in find_motion_files([args.data])]
    names = ("current", "last moving", "axis 3 s", "ridge", "nearest", "own past")
    table = Table(title=f"travel direction τ ahead: mean error (deg) over the samples that move then — "
                        f"{len(clips)} clips, leave one clip out")
    for col in ("τ", *names, "random"):
        table.add_column(col, justify="right")
    for tau in HORIZONS_S:
        lag = int(round(tau * RATE))
        errs: dict[str, list[np.ndarray]] = {k: [] for k in names}
        for i, c in enumerate(clips):
            if len(c.window) <= lag:
                continue
            future, moves = c.window[lag:], c.moving[lag:]
            truth = np.degrees(np.arctan2(future[:, 1], future[:, 0]))
            for k, pred in predictions(clips, i, lag).items():
                errs[k].append(delta180(pred, truth)[moves])
        table.add_row(f"{tau:g} s", *(f"{np.concatenate(errs[k]).mean():.1f}" for k in names), "45.0")
    Console().print(table)


if __name__ == "__main__":
    main()

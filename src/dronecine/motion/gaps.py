"""Gaps in marker or tracking data: fill the short ones, report the long ones, never pass NaN on."""

from __future__ import annotations

import numpy as np

from dronecine.errors import InputError

MAX_GAP_S = 0.25  # s: the longest gap that is filled by interpolation (spec section 1)


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` of the True runs of a 1-D boolean array (stop exclusive)."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def fill_gaps(t: np.ndarray, joints: np.ndarray, max_gap_s: float, source: str,
              names: tuple[str, ...]) -> tuple[np.ndarray, list[str]]:
    """Linearly interpolate NaN runs no longer than ``max_gap_s`` (per joint, per frame).

    A longer gap, or one at the very start or end of the clip that cannot be interpolated, is an
    :class:`InputError` naming the joint and the time span. Returns the filled copy and notes.
    """
    out = np.array(joints, dtype=float)
    notes: list[str] = []
    bad_frames = ~np.isfinite(out).all(axis=2)  # (T, J)
    for j in range(out.shape[1]):
        for start, stop in runs(bad_frames[:, j]):
            t0, t1 = float(t[start]), float(t[stop - 1])
            span = (t[stop] if stop < len(t) else t1) - (t[start - 1] if start > 0 else t0)
            if start == 0 or stop == len(t):
                where = "start" if start == 0 else "end"
                if span > max_gap_s or start == 0 and stop == len(t):
                    raise InputError(source, f"{names[j]} is missing from {t0:.3f} s to {t1:.3f} s "
                                             f"(a gap at the {where} of the clip, {span:.2f} s long)")
                edge = stop if start == 0 else start - 1
                out[start:stop, j] = out[edge, j]
            elif span > max_gap_s:
                raise InputError(source, f"{names[j]} is missing from {t0:.3f} s to {t1:.3f} s "
                                         f"({span:.2f} s, longer than the {max_gap_s:g} s that may be filled)")
            else:
                for axis in range(3):
                    out[start:stop, j, axis] = np.interp(t[start:stop], [t[start - 1], t[stop]],
                                                         [out[start - 1, j, axis], out[stop, j, axis]])
            notes.append(f"filled {names[j]} {t0:.3f}-{t1:.3f} s")
    return out, notes

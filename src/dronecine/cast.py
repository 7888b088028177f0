"""Who is on the stage and who is filmed: the one home of that rule (spec v3 section 9).

A take has ``performers`` bodies, the lead first. Under the couple protocol the planner, the
camera and its aim film every performer (the couple centroid, every body in the image); otherwise
they film the lead alone. Either way the safety guard and the recorded clearance see *everyone*.
Whether a configuration films the couple is :attr:`~dronecine.config.EpisodeConfig.films_couple`
(the subject asked for, and a method not blind to partners); :meth:`Cast.of` applies it to a take.

Joints are passed as every performer's rows one after the other, ``(13 K, 3)``, the lead's first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dronecine.skeleton import JOINT_NAMES

N_JOINTS = len(JOINT_NAMES)


@dataclass(frozen=True)
class Cast:
    """``performers`` bodies on the stage; ``couple``: every one of them is filmed, else the lead."""

    performers: int = 1
    couple: bool = False

    @classmethod
    def of(cls, performers: int, films_couple: bool) -> Cast:
        """The cast of a take of ``performers`` bodies filmed as a configuration's ``films_couple`` says."""
        return cls(performers, performers > 1 and films_couple)

    @property
    def bodies(self) -> int:
        """How many bodies the camera films (a vision detector's mask is their union)."""
        return self.performers if self.couple else 1

    def filmed(self, everyone: np.ndarray, fresh: np.ndarray | None = None) -> np.ndarray:
        """The filmed joints of ``everyone`` ``(13 K, 3)``: the lead's, or in the couple protocol every
        performer's, less the others ``fresh`` (``(K - 1,)`` booleans) marks as not fresh."""
        if not self.couple:
            return everyone[:N_JOINTS]
        if fresh is None:
            return everyone
        keep = np.concatenate([[True], np.asarray(fresh, dtype=bool)])
        return everyone.reshape(-1, N_JOINTS, everyone.shape[-1])[keep].reshape(-1, everyone.shape[-1])


def everyone(lead: np.ndarray, others: np.ndarray | None) -> np.ndarray:
    """Every performer's joints ``(13 K, 3)``, the lead's first, from the lead's and the others' ``(M, 13, 3)``."""
    return lead if others is None or not len(others) else np.concatenate([lead, np.asarray(others).reshape(-1, 3)])


__all__ = ["N_JOINTS", "Cast", "everyone"]

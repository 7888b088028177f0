"""dronecine: a drone that films people.

The data flows one way, and so do the modules (``tests/test_layers.py`` checks every import):

* bottom: :mod:`~dronecine.config` (every setting), :mod:`~dronecine.geometry` (angles, frames),
  :mod:`~dronecine.files`, :mod:`~dronecine.registry`, :mod:`~dronecine.skeleton`,
  :mod:`~dronecine.records` (what flows through the loop and what an episode leaves);
* sources and models: :mod:`~dronecine.motion`, :mod:`~dronecine.viewpoint`, :mod:`~dronecine.camera`;
* parts: :mod:`~dronecine.planners`, :mod:`~dronecine.guidance`, :mod:`~dronecine.vehicles`,
  :mod:`~dronecine.metrics`;
* the loop: :mod:`~dronecine.director` (observations -> commands), :mod:`~dronecine.stage` (the
  simulated stage and its drones) and :mod:`~dronecine.episode` (``run_episode``, ``run_crew``);
  the live loop in :mod:`~dronecine.live`;
* results: :mod:`~dronecine.evaluate`, :mod:`~dronecine.film`, :mod:`~dronecine.output`,
  :mod:`~dronecine.render`, :mod:`~dronecine.report`, :mod:`~dronecine.bench`, :mod:`~dronecine.cli`.
"""

from dronecine.errors import DronecineError, InputError
from dronecine.motion import load_motion
from dronecine.skeleton import JOINT_NAMES, Motion

__all__ = ["DronecineError", "InputError", "JOINT_NAMES", "Motion", "load_motion"]
__version__ = "0.1.0"

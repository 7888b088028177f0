"""dronecine: a drone that films people.

The data flows one way, and so do the sub-packages:

motion sources -> :class:`~dronecine.skeleton.Motion` -> :mod:`~dronecine.viewpoint` ->
:mod:`~dronecine.planners` -> :mod:`~dronecine.vehicles` -> :mod:`~dronecine.framing` ->
:mod:`~dronecine.episode` (recording) -> :mod:`~dronecine.metrics` and :mod:`~dronecine.render`.
"""

from dronecine.errors import DronecineError, InputError
from dronecine.motion import load_motion
from dronecine.skeleton import JOINT_NAMES, Motion

__all__ = ["DronecineError", "InputError", "JOINT_NAMES", "Motion", "load_motion"]
__version__ = "0.1.0"

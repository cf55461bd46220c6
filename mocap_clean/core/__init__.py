"""mocap_clean's numerical core: numpy and PyWavelets only, never Blender.

>>> from mocap_clean.core import clean_positions, Params
>>> result = clean_positions(positions, fps)                 # the robust default
>>> paper = clean_positions(positions, fps, Params.paper2016())  # Feng et al. 2016 exactly
"""

from .api import CleanReport, CleanResult, clean_many, clean_positions
from .params import MIN_FRAMES, Params
from .rotations import clean_rotations

__all__ = [
    "MIN_FRAMES",
    "CleanReport",
    "CleanResult",
    "Params",
    "clean_many",
    "clean_positions",
    "clean_rotations",
]

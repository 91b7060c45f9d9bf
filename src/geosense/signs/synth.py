"""Deprecated: synthetic observations moved to :mod:`geosense.sim.sign_observations`."""

from geosense.signs._deprecated import moved

_NAMES = (
    "SynthPose",
    "generate_poses",
    "replicate_map",
    "three_sign_map",
    "typo",
    "visible_landmarks",
)
__getattr__ = moved(__name__, {n: "geosense.sim.sign_observations" for n in _NAMES})

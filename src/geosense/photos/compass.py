"""Phone compass readings of photos: EXIF ``GPSImgDirection`` and its von Mises cost.

A phone that knew its orientation writes ``GPSImgDirection`` (0x0011, degrees, rational) with
``GPSImgDirectionRef`` (0x0010, ``T`` true or ``M`` magnetic north) in the GPS IFD. Magnetic
readings are taken as true (the declination, under 5 deg in Europe, is well inside a phone
compass's own 10-20 deg error). Readings that do not parse, are not finite or are outside
[0, 360] are no reading. The reader is :func:`geosense.spotting.camera.read_exif_direction`
(the one EXIF direction reader; re-exported here); the collection's readings are read once
when the index is built and stored in it (``PhotoRecord.compass_deg``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from geosense.spotting.camera import read_exif_direction

__all__ = ["compass_cost", "kappa_of_sigma", "read_exif_direction"]


def kappa_of_sigma(sigma_deg: float) -> float:
    """von Mises concentration ``kappa = 1 / sigma^2`` (sigma in radians) of a compass error.

    >>> round(kappa_of_sigma(15.0), 3)
    14.59
    """
    return 1.0 / math.radians(sigma_deg) ** 2


def compass_cost(
    heading_deg: ArrayLike, compass_deg: ArrayLike, *, sigma_deg: float
) -> NDArray[np.float64]:
    """Negative log-likelihood (up to a constant) of compass readings given headings.

    ``heading_deg`` and ``compass_deg`` broadcast (degrees); NaN readings cost 0. Summed over
    the last axis: ``sum kappa * (1 - cos(heading - compass))`` (a von Mises error, which is
    a Gaussian of ``sigma_deg`` for small errors and bounded for a wild reading).

    >>> float(compass_cost([10.0, 200.0], [10.0, np.nan], sigma_deg=15.0))
    0.0
    >>> round(float(compass_cost([0.0], [180.0], sigma_deg=15.0)), 2)
    29.18
    """
    h = np.radians(np.asarray(heading_deg, dtype=np.float64))
    c = np.radians(np.asarray(compass_deg, dtype=np.float64))
    d = 1.0 - np.cos(h - c)
    d = np.where(np.isnan(d), 0.0, d)
    return kappa_of_sigma(sigma_deg) * d.sum(axis=-1)

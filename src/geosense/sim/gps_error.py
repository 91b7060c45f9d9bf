"""Urban GPS error models: a mixture of a few-metre core, multipath and rare outliers.

Each component draws a horizontal error vector with a uniformly random direction:

* ``core``: a 2-D isotropic Gaussian (``core_sigma_m`` per axis; Rayleigh-distributed distance),
* ``multipath``: the same with ``multipath_sigma_m`` (reflections off buildings, tens of metres),
* ``outlier``: distance uniform in ``outlier_range_m`` (wrong fix, cold start).

The expected error distance is
``p_core*s_c*sqrt(pi/2) + p_multi*s_m*sqrt(pi/2) + p_out*mean(outlier_range_m)``.

Presets (defaults documented in ``docs/simulator.md``; in a config, ``{"preset": "crowd"}``):

=============  =========================================  ==============
name           use                                        mean error (m)
=============  =========================================  ==============
``PHONE``      one phone fix per pose / query baseline    25.73
``CROWD``      EXIF tags of crowd-sourced photos (worse)  44.68
=============  =========================================  ==============

The papers measured 27.0 m (phone GPS, Freiburg) and 38.6 m (phone GPS of AMIGO's queries).

>>> round(PHONE.mean_error_m(), 2), round(CROWD.mean_error_m(), 2)
(25.73, 44.68)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from geosense.errors import InputError


@dataclass(frozen=True)
class GpsErrorModel:
    """Mixture parameters; probabilities must sum to 1.

    ``accuracy_m`` is what the phone *reports* (its own 68% radius guess): drawn uniformly from
    ``core_accuracy_m`` for core fixes and from ``bad_accuracy_m`` otherwise, so reported accuracy
    is informative but over-confident for multipath and outliers, like real phones.
    """

    p_core: float = 0.45
    core_sigma_m: float = 5.0
    p_multipath: float = 0.45
    multipath_sigma_m: float = 22.0
    p_outlier: float = 0.10
    outlier_range_m: tuple[float, float] = (60.0, 150.0)
    core_accuracy_m: tuple[float, float] = (4.0, 10.0)
    bad_accuracy_m: tuple[float, float] = (10.0, 35.0)

    def __post_init__(self) -> None:
        ps = (self.p_core, self.p_multipath, self.p_outlier)
        if min(ps) < 0 or abs(sum(ps) - 1.0) > 1e-9:
            raise InputError(f"GPS mixture probabilities must be >= 0 and sum to 1, got {ps}")
        if self.core_sigma_m < 0 or self.multipath_sigma_m < 0:
            raise InputError("GPS error sigmas must be >= 0")
        lo, hi = self.outlier_range_m
        if not 0 <= lo <= hi:
            raise InputError(f"bad outlier_range_m {self.outlier_range_m}")
        for name in ("core_accuracy_m", "bad_accuracy_m"):
            a, b = getattr(self, name)
            if not 0 < a <= b:
                raise InputError(f"{name} must be a range 0 < lo <= hi, got {(a, b)}")

    @classmethod
    def presets(cls) -> dict[str, GpsErrorModel]:
        """``"phone"`` (:data:`PHONE`) and ``"crowd"`` (:data:`CROWD`)."""
        return {"phone": PHONE, "crowd": CROWD}

    def mean_error_m(self) -> float:
        """Expected horizontal error distance in metres."""
        k = math.sqrt(math.pi / 2)
        return (
            self.p_core * self.core_sigma_m * k
            + self.p_multipath * self.multipath_sigma_m * k
            + self.p_outlier * sum(self.outlier_range_m) / 2
        )

    def sample(
        self, n: int, rng: np.random.Generator
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Draw ``n`` errors: ``(offset (n, 2) metres east/north, reported accuracy (n,) m)``."""
        comp = rng.choice(3, size=n, p=[self.p_core, self.p_multipath, self.p_outlier])
        sig = np.where(comp == 0, self.core_sigma_m, self.multipath_sigma_m)
        gauss = rng.standard_normal((n, 2)) * sig[:, None]
        ang = rng.uniform(0.0, 2 * np.pi, n)
        dist = rng.uniform(*self.outlier_range_m, n)
        out = np.stack([np.sin(ang), np.cos(ang)], axis=1) * dist[:, None]
        offset = np.where((comp == 2)[:, None], out, gauss)
        acc = np.where(
            comp == 0, rng.uniform(*self.core_accuracy_m, n), rng.uniform(*self.bad_accuracy_m, n)
        )
        return offset, np.round(acc, 1)


PHONE = GpsErrorModel()
"""Phone GPS fix in a city centre (signs scenario, query baselines)."""

CROWD = GpsErrorModel(
    p_core=0.40,
    core_sigma_m=6.0,
    p_multipath=0.45,
    multipath_sigma_m=30.0,
    p_outlier=0.15,
    outlier_range_m=(80.0, 250.0),
    core_accuracy_m=(5.0, 15.0),
    bad_accuracy_m=(15.0, 60.0),
)
"""EXIF GPS tags of crowd-sourced photos: re-saved, cached fixes, worse than a live phone fix."""

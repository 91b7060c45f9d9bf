"""Phone sensor error models besides GPS: the compass of a photo and a walker's odometry.

**Photo compass** (:class:`CompassErrorModel`, EXIF ``GPSImgDirection``): a phone's heading
when a photo is taken is off by a Gaussian core of ``sigma_deg`` [15] deg, and a share
``p_disturbed`` [0.1] of the photos are taken near steel, cars or an uncalibrated
magnetometer and are off by ``disturbed_deg`` [(20, 60)] deg (uniform, either sign). Mean
absolute error: ``(1 - p) * sigma * sqrt(2 / pi) + p * mean(disturbed_deg)`` = 14.77 deg with
the defaults, inside the 10-20 deg phones are known for.

**Pedometer** (:class:`PedometerModel`): the walker's true step length is
``stride_m`` [(0.65, 0.80)] m (uniform, one per walk); the phone counts the steps of each leg
with a relative error ``count_sigma`` [0.02] (Gaussian, missed and extra steps) and multiplies
them by its own step-length estimate, which is off by a scale error of ``scale_error``
[(0.05, 0.10)] (uniform magnitude, random sign, one per walk): the measured leg length is
``count * stride * (1 + scale)``.

**Walking heading** (:class:`WalkHeadingModel`): the phone's course of each leg is the true
course plus a per-walk bias (Gaussian ``bias_sigma_deg`` [5] deg: calibration, declination),
a random-walk drift (Gaussian increments ``drift_sigma_deg`` [1.5] deg per leg) and white noise
(``noise_sigma_deg`` [4] deg per leg: gait sway, averaging window). Turns are differences of
consecutive measured courses, so the bias cancels in them and the drift does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from geosense.errors import InputError


def _check_range(name: str, rng_: tuple[float, float], lo: float = 0.0) -> None:
    a, b = rng_
    if not lo <= a <= b:
        raise InputError(f"{name} must be a range {lo:g} <= lo <= hi, got {(a, b)}")


@dataclass(frozen=True)
class CompassErrorModel:
    """Phone compass error of a photo; see the module docstring.

    >>> round(CompassErrorModel().mean_abs_error_deg(), 2)
    14.77
    """

    sigma_deg: float = 15.0
    p_disturbed: float = 0.1
    disturbed_deg: tuple[float, float] = (20.0, 60.0)

    def __post_init__(self) -> None:
        if self.sigma_deg < 0 or not 0 <= self.p_disturbed <= 1:
            raise InputError("compass sigma_deg must be >= 0 and p_disturbed in [0, 1]")
        _check_range("compass disturbed_deg", self.disturbed_deg)

    def mean_abs_error_deg(self) -> float:
        """Expected absolute heading error in degrees."""
        core = self.sigma_deg * math.sqrt(2 / math.pi)
        return (1 - self.p_disturbed) * core + self.p_disturbed * sum(self.disturbed_deg) / 2

    def sample(self, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """``(n,)`` heading errors in degrees (measured minus true)."""
        core = rng.normal(0.0, self.sigma_deg, n)
        bad = rng.random(n) < self.p_disturbed
        big = rng.uniform(*self.disturbed_deg, n) * np.where(rng.random(n) < 0.5, -1.0, 1.0)
        return np.where(bad, big, core)


@dataclass(frozen=True)
class PedometerModel:
    """Step counting and step length of a walking phone; see the module docstring."""

    stride_m: tuple[float, float] = (0.65, 0.80)
    scale_error: tuple[float, float] = (0.05, 0.10)
    count_sigma: float = 0.02

    def __post_init__(self) -> None:
        _check_range("pedometer stride_m", self.stride_m, 0.1)
        _check_range("pedometer scale_error", self.scale_error)
        if self.scale_error[1] >= 1 or self.count_sigma < 0:
            raise InputError("pedometer scale_error must be < 1 and count_sigma >= 0")

    def draw_walker(self, rng: np.random.Generator) -> tuple[float, float]:
        """``(true stride m, pedometer scale error)`` of one walk."""
        stride = float(rng.uniform(*self.stride_m))
        scale = float(rng.uniform(*self.scale_error)) * (1.0 if rng.random() < 0.5 else -1.0)
        return stride, scale

    def measure(
        self,
        distance_m: NDArray[np.float64],
        stride_m: float,
        scale: float,
        rng: np.random.Generator,
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Counted steps ``(K,)`` and measured lengths ``(K,)`` m of legs ``distance_m (K,)``."""
        d = np.asarray(distance_m, np.float64)
        true_steps = d / stride_m
        counted = np.maximum(
            0, np.round(true_steps * (1 + rng.normal(0.0, self.count_sigma, len(d))))
        ).astype(np.int64)
        return counted, counted * stride_m * (1 + scale)


@dataclass(frozen=True)
class WalkHeadingModel:
    """Compass course of each leg of a walk; see the module docstring."""

    bias_sigma_deg: float = 5.0
    drift_sigma_deg: float = 1.5
    noise_sigma_deg: float = 4.0

    def __post_init__(self) -> None:
        if min(self.bias_sigma_deg, self.drift_sigma_deg, self.noise_sigma_deg) < 0:
            raise InputError("walk heading sigmas must be >= 0")

    def measure(
        self, course_deg: NDArray[np.float64], rng: np.random.Generator
    ) -> NDArray[np.float64]:
        """Measured courses ``(K,)`` in [0, 360) of the true courses ``course_deg (K,)``."""
        c = np.asarray(course_deg, np.float64)
        bias = rng.normal(0.0, self.bias_sigma_deg)
        drift = np.cumsum(rng.normal(0.0, self.drift_sigma_deg, len(c)))
        noise = rng.normal(0.0, self.noise_sigma_deg, len(c))
        return np.mod(c + bias + drift + noise, 360.0)

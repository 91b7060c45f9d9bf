"""Error metrics for both evaluations: position errors in metres, angular errors in degrees.

All functions are pure and vectorized. Missing estimates are ``NaN``: statistics are computed
over the finite values only, and the count of missing values is reported separately (a failed
pose is counted, never silently dropped).

>>> e = position_errors_m([60.0, 60.0], [25.0, 25.0], [60.0, 60.0001], [25.0, 25.0])
>>> [round(float(v), 2) for v in e]
[0.0, 11.12]
>>> s = summarize(np.array([1.0, 2.0, 3.0, np.nan]))
>>> s.n, s.n_finite, s.mean, s.median
(4, 3, 2.0, 2.0)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from geosense.geo import angle_diff_deg, haversine_m


def position_errors_m(
    lat_est: ArrayLike, lon_est: ArrayLike, lat_true: ArrayLike, lon_true: ArrayLike
) -> NDArray[np.float64]:
    """Great-circle error in metres between estimates and truth, ``(N,)`` float64.

    A ``NaN`` estimate (no answer) gives a ``NaN`` error.

    >>> position_errors_m([np.nan], [0.0], [0.0], [0.0]).tolist()
    [nan]
    """
    lat_est = np.asarray(lat_est, dtype=np.float64)
    lon_est = np.asarray(lon_est, dtype=np.float64)
    lat_true = np.asarray(lat_true, dtype=np.float64)
    lon_true = np.asarray(lon_true, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return np.asarray(haversine_m(lat_est, lon_est, lat_true, lon_true), dtype=np.float64)


def angular_errors_deg(est_deg: ArrayLike, true_deg: ArrayLike) -> NDArray[np.float64]:
    """Absolute wrapped angle error in degrees, in ``[0, 180]``, ``(N,)`` float64.

    >>> angular_errors_deg([350.0, 10.0, 90.0, np.nan], [10.0, 350.0, 270.0, 0.0]).tolist()
    [20.0, 20.0, 180.0, nan]
    """
    with np.errstate(invalid="ignore"):
        return np.abs(angle_diff_deg(est_deg, true_deg))


def within_fraction(errors: ArrayLike, threshold: float, *, count_missing: bool = True) -> float:
    """Fraction of errors ``<= threshold``.

    With ``count_missing`` (the default) a ``NaN`` (failed) entry counts as *not* within, so the
    fraction is over all entries, like a recall; otherwise over the finite entries only. Empty
    input gives ``NaN``.

    >>> within_fraction([1.0, 5.0, 20.0, np.nan], 10.0)
    0.5
    >>> within_fraction([1.0, 5.0, 20.0, np.nan], 10.0, count_missing=False)
    0.6666666666666666
    """
    e = np.asarray(errors, dtype=np.float64).ravel()
    if not count_missing:
        e = e[np.isfinite(e)]
    if e.size == 0:
        return float("nan")
    with np.errstate(invalid="ignore"):
        return float(np.count_nonzero(e <= threshold) / e.size)


@dataclass(frozen=True)
class ErrorSummary:
    """Statistics of an error sample (metres or degrees, as given).

    ``n`` entries, ``n_finite`` with a value; ``mean``, ``median``, ``std`` (population, ddof=0,
    as the papers report), ``p80`` (80th percentile, the papers' "80% of poses within"), ``max``
    are over the finite values, ``NaN`` when there are none.
    """

    n: int
    n_finite: int
    mean: float
    median: float
    std: float
    p80: float
    max: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dict, ``NaN`` replaced by ``None`` (valid JSON)."""
        return {k: _json_float(v) for k, v in asdict(self).items()}


def summarize(errors: ArrayLike) -> ErrorSummary:
    """Summary statistics of ``errors`` ``(N,)`` over the finite entries.

    >>> summarize([]).mean
    nan
    >>> summarize([3.0, 1.0]).std
    1.0
    """
    e = np.asarray(errors, dtype=np.float64).ravel()
    f = e[np.isfinite(e)]
    if f.size == 0:
        nan = float("nan")
        return ErrorSummary(int(e.size), 0, nan, nan, nan, nan, nan)
    return ErrorSummary(
        n=int(e.size),
        n_finite=int(f.size),
        mean=float(np.mean(f)),
        median=float(np.median(f)),
        std=float(np.std(f)),
        p80=float(np.percentile(f, 80)),
        max=float(np.max(f)),
    )


def cdf(errors: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Empirical cumulative distribution of the errors (paper 1, Fig. 4).

    Returns ``(x, y)``: ``x`` the sorted finite errors ``(M,)``, ``y`` the fraction of *all*
    ``N`` entries with error ``<= x`` ``(M,)``. Failed entries (``NaN``) never enter, so the
    curve tops out below 1 when some poses failed, as it should.

    >>> x, y = cdf([2.0, 1.0, np.nan, 3.0])
    >>> x.tolist(), y.tolist()
    ([1.0, 2.0, 3.0], [0.25, 0.5, 0.75])
    """
    e = np.asarray(errors, dtype=np.float64).ravel()
    n = e.size
    x = np.sort(e[np.isfinite(e)])
    y = np.arange(1, x.size + 1, dtype=np.float64) / max(n, 1)
    return x, y


def fraction_better(errors_a: ArrayLike, errors_b: ArrayLike) -> float:
    """Fraction of paired entries where ``a`` is strictly better (smaller) than ``b``.

    Pairs where ``a`` is ``NaN`` count as not better; pairs where only ``b`` is ``NaN`` count as
    better. Paper 1: "in 85% of the cases our approach performs better than GPS".

    >>> fraction_better([1.0, 5.0, np.nan, 2.0], [2.0, 3.0, 1.0, np.nan])
    0.5
    """
    a = np.asarray(errors_a, dtype=np.float64).ravel()
    b = np.asarray(errors_b, dtype=np.float64).ravel()
    if a.size != b.size:
        raise ValueError(f"paired errors differ in length: {a.size} != {b.size}")
    if a.size == 0:
        return float("nan")
    fa = np.isfinite(a)
    fb = np.isfinite(b)
    with np.errstate(invalid="ignore"):
        better = fa & (~fb | (a < b))
    return float(np.count_nonzero(better) / a.size)


def _json_float(v: Any) -> Any:
    if isinstance(v, float) and not np.isfinite(v):
        return None
    return v


def json_float(v: float | None) -> float | None:
    """``v`` as a JSON-safe float: ``None`` for ``None`` / ``NaN`` / infinities.

    >>> json_float(float("nan")) is None, json_float(2.5)
    (True, 2.5)
    """
    if v is None:
        return None
    v = float(v)
    return v if np.isfinite(v) else None

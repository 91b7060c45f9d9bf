"""How badly the chosen mode explains its observations: an a posteriori variance factor.

The particles' radius is the spread of the filter's own model, in which every sign hangs on its
map point and only the compass errs. When the answer's observations disagree with each other
more than compass noise explains (a sign metres from its map point, an outline offset), their
bearing residuals at the estimate say so; when they agree (signs on their points, as the
simulator's current protocol draws them) the radius need not grow. Classic least-squares
adjustment (the *a posteriori* variance factor of a resection, e.g. Ghilani, *Adjustment
Computations*, ch. 16):

    sigma0^2 = sum_i (r_i / sigma)^2 / (n - 2)

with ``r_i`` the bearing residuals of the ``n`` explained observations and 2 unknowns (the
position). A two-sign fix has no redundancy and so no evidence either way; our addition: a
prior ``k^2`` worth ``nu0`` degrees of freedom,

    F^2 = (nu0 k^2 + sum_i (r_i / sigma)^2) / (nu0 + max(n - 2, 0)),

Residuals beyond the compass noise (``F^2 > 1``) are the map's own error, which particles
weighed against the map cannot see; it adds a term in quadrature that grows with that excess:

    radius_m = sqrt((F r)^2 + m^2 max(F^2 - 1, 0))

(``r`` the particles' radius, ``m`` = ``SignConfig.radius_misfit_m``; our addition, with
``SignConfig.radius_model = "misfit"``). A fix whose signs agree as compass noise predicts
keeps (about) the particles' radius; a two-sign fix gets ``sqrt(k^2 r^2 + m^2 (k^2 - 1))``.

A GPS fix the filter used as a prior is one more observation of the position, a 2-D one: it
adds 2 degrees of freedom and its squared distance from the estimate in units of its accuracy,
``z^2``, to the sum (``SignConfig.radius_counts_gps``). ``z`` is capped at the filter's GPS gate
(``gps_gate_sigmas``): beyond it the robust prior treats the fix as an outlier, whose distance
says nothing more about the map. Without it a two-sign fix with a GPS prior took the prior
factor ``k`` whatever the fix said, and the residuals of the signs (pulled by the prior towards
the fix) were not counted: the radius was too large (the truth inside it for 81-83 % of the
independent protocol's poses, ``docs/signs.md``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from geosense.geo import angle_diff_deg, bearing_deg

__all__ = ["bearing_residuals_deg", "misfit_radius_m", "photo_design_factor", "variance_factor"]


def bearing_residuals_deg(
    xy: ArrayLike, landmarks_xy: ArrayLike, bearings_deg: ArrayLike
) -> NDArray[np.float64]:
    """``(n,)`` signed residuals, degrees in ``[-180, 180)``: each observed bearing minus the
    bearing from the estimate ``xy`` ``(2,)`` (local metres) to the landmark it is associated
    with, ``landmarks_xy`` ``(n, 2)``.

    >>> bearing_residuals_deg([0, 0], [[0, 10], [10, 0]], [5.0, 80.0]).tolist()
    [5.0, -10.0]
    """
    lm = np.asarray(landmarks_xy, np.float64).reshape(-1, 2)
    return angle_diff_deg(np.asarray(bearings_deg, np.float64), bearing_deg(xy, lm))


def variance_factor(
    residuals_deg: ArrayLike,
    sigma_deg: float,
    prior_factor: float,
    prior_dof: float,
    gps_z: float | None = None,
) -> float:
    """The factor ``F`` of the module docstring: ``sqrt((nu0 k^2 + chi2) / (nu0 + n - 2))``
    for ``n`` residuals (degrees) of compass noise ``sigma_deg``, prior factor ``k`` =
    ``prior_factor`` worth ``nu0`` = ``prior_dof`` degrees of freedom; with ``gps_z`` (the
    estimate's distance from a GPS fix in units of its accuracy, already capped by the caller)
    ``sqrt((nu0 k^2 + chi2 + z^2) / (nu0 + n))``: the fix is a 2-D observation.

    Two residuals (no redundancy) give ``k``; many residuals at the compass noise give ~1;
    residuals twice the noise ~2. Two residuals at the noise and a fix on the estimate give 1.

    >>> variance_factor([3.0, -4.0], 10.0, 2.0, 0.1)
    2.0
    >>> round(variance_factor([20.0, -20.0, 20.0], 10.0, 2.0, 0.1), 2)
    3.36
    >>> variance_factor([], 10.0, 2.0, 0.0)
    2.0
    >>> variance_factor([10.0, -10.0], 10.0, 2.0, 0.0, gps_z=0.0)
    1.0
    """
    r = np.asarray(residuals_deg, np.float64).reshape(-1)
    dof = max(len(r) - 2, 0)
    extra = 0.0
    if gps_z is not None:  # a 2-D observation of the position: every bearing is redundant
        dof = len(r)
        extra = float(gps_z) ** 2
    if prior_dof + dof <= 0:  # no redundancy and no prior weight: the prior alone
        return float(prior_factor)
    chi2 = float(np.sum((r / sigma_deg) ** 2)) + extra if dof else 0.0
    return math.sqrt((prior_dof * prior_factor**2 + chi2) / (prior_dof + dof))


def misfit_radius_m(radius_m: float, factor: float, misfit_m: float) -> float:
    """``sqrt((F r)^2 + m^2 max(F^2 - 1, 0))`` (metres): the particles' radius ``r`` =
    ``radius_m`` scaled by the variance factor ``F`` = ``factor``, and the excess over compass
    noise as map error of scale ``m`` = ``misfit_m``.

    >>> misfit_radius_m(4.0, 1.0, 16.0), misfit_radius_m(4.0, 0.5, 16.0)
    (4.0, 2.0)
    >>> round(misfit_radius_m(4.0, 1.25, 16.0), 2)
    13.0
    """
    return math.sqrt((factor * radius_m) ** 2 + misfit_m**2 * max(factor**2 - 1.0, 0.0))


def photo_design_factor(images: Sequence[int | None]) -> float:
    """``sqrt(n / k)`` for ``n`` explained readings taken in ``k`` distinct photos (``images``,
    one photo index per reading; 1 when any is unknown or every reading has its own photo).

    A photo's heading is measured once: every word read in it shares that compass error, so
    ``n`` words of ``k`` photos are ``k`` independent bearing errors, not ``n``. The particles'
    spread treats them as independent and shrinks as ``1 / sqrt(n)``; this factor (Kish's
    design effect with the whole compass error shared within a photo) gives the spread of
    ``k`` (``SignConfig.radius_per_photo``; our addition).

    >>> photo_design_factor([0, 0, 0, 0, 1, 1, 1, 1]), photo_design_factor([0, 1, 2])
    (2.0, 1.0)
    >>> photo_design_factor([0, None]), photo_design_factor([])
    (1.0, 1.0)
    """
    if not len(images) or any(i is None for i in images):
        return 1.0
    return math.sqrt(len(images) / len(set(images)))

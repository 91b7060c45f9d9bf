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
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from geosense.geo import angle_diff_deg, bearing_deg

__all__ = ["bearing_residuals_deg", "misfit_radius_m", "variance_factor"]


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
    residuals_deg: ArrayLike, sigma_deg: float, prior_factor: float, prior_dof: float
) -> float:
    """The factor ``F`` of the module docstring: ``sqrt((nu0 k^2 + chi2) / (nu0 + n - 2))``
    for ``n`` residuals (degrees) of compass noise ``sigma_deg``, prior factor ``k`` =
    ``prior_factor`` worth ``nu0`` = ``prior_dof`` degrees of freedom.

    Two residuals (no redundancy) give ``k``; many residuals at the compass noise give ~1;
    residuals twice the noise ~2.

    >>> variance_factor([3.0, -4.0], 10.0, 2.0, 0.1)
    2.0
    >>> round(variance_factor([20.0, -20.0, 20.0], 10.0, 2.0, 0.1), 2)
    3.36
    >>> variance_factor([], 10.0, 2.0, 0.0)
    2.0
    """
    r = np.asarray(residuals_deg, np.float64).reshape(-1)
    dof = max(len(r) - 2, 0)
    if prior_dof + dof <= 0:  # no redundancy and no prior weight: the prior alone
        return float(prior_factor)
    chi2 = float(np.sum((r / sigma_deg) ** 2)) if dof else 0.0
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

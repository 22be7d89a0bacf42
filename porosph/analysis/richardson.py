"""Richardson extrapolation of a resolution series, with Roache's grid convergence index.

The model of the discretisation error is k(N) = k_inf + A N^-p, N the number of particles
(or nodes) across the cell. Three resolutions fix k_inf, A and p; two fix k_inf for an assumed
order p.
"""
from __future__ import annotations

from typing import NamedTuple, Sequence

#: Bracket of the observed order: outside it the series is taken as not asymptotic.
ORDER_BRACKET = (0.5, 4.0)


class RichardsonEstimate(NamedTuple):
    """Result of :func:`richardson` (unpacks as ``k_inf, order, order_fitted, error``)."""

    k_inf: float
    order: float
    order_fitted: bool
    error: float


def observed_order(ns: Sequence[float], ks: Sequence[float],
                   bracket: tuple[float, float] = ORDER_BRACKET) -> float | None:
    """Order p of k(N) = k_inf + A N^-p through the last three points of a series.

    Parameters
    ----------
    ns : sequence of float
        Resolutions, increasing; the last three are used (they need not be in a constant
        ratio).
    ks : sequence of float
        The value at each resolution.
    bracket : (float, float)
        The orders searched.

    Returns
    -------
    float or None
        The p that solves (k1 - k2) / (k2 - k3) = (N1^-p - N2^-p) / (N2^-p - N3^-p), by
        bisection; None where the differences change sign (the series is not monotone, so
        no error model of this form passes through it) or where no p in ``bracket`` solves
        it.

    Notes
    -----
    The general form of the three-grid order equation for a non-constant refinement ratio
    (Celik et al. 2008, J. Fluids Eng. 130, 078001, eqs. 3-4); with a constant ratio r it
    reduces to p = ln((k1 - k2) / (k2 - k3)) / ln r (Roache 1998).
    """
    if len(ns) < 3 or len(ks) < 3:
        raise ValueError("the order needs three resolutions")
    (n1, n2, n3), (k1, k2, k3) = ns[-3:], ks[-3:]
    if not (k1 - k2) * (k2 - k3) > 0:
        return None

    def resid(p):
        return (k1 - k2) / (k2 - k3) - (n1**-p - n2**-p) / (n2**-p - n3**-p)
    lo, hi = bracket
    if not resid(lo) * resid(hi) < 0:
        return None
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if resid(lo) * resid(mid) <= 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def richardson(ns: Sequence[float], ks: Sequence[float],
               p_assumed: float = 1.0) -> RichardsonEstimate:
    """Richardson extrapolation of a resolution series, with an error estimate.

    Parameters
    ----------
    ns : sequence of float
        Resolutions, increasing; the last three are used.
    ks : sequence of float
        The value at each resolution.
    p_assumed : float
        The formal order of the method, used where the order cannot be fitted.

    Returns
    -------
    RichardsonEstimate
        ``k_inf``: k3 + (k3 - k2) / (r^p - 1), r = N3 / N2, through the two finest points.
        ``order``: the fitted order (:func:`observed_order`) where the series is monotone and
        one in [0.5, 4] fits, else ``p_assumed``. ``order_fitted``: which of the two.
        ``error``: Roache's grid convergence index on the finest pair, 1.25 |k3 - k2| /
        (r^p - 1); with a fitted order at least the spread between the fitted-order and the
        assumed-order extrapolations; where the series is not monotone at least the spread of
        the three values, since then the scatter (for a sphere lattice, the placement of the
        spheres against the particle lattice) exceeds what the resolution changes.

    Notes
    -----
    L. F. Richardson (1911), Phil. Trans. R. Soc. A 210, 307-357, for the extrapolation;
    P. J. Roache (1994), J. Fluids Eng. 116, 405-413, and Verification and Validation in
    Computational Science and Engineering (1998), for the grid convergence index and its
    safety factor 1.25 for three-grid studies.
    """
    if len(ns) < 3 or len(ks) < 3:
        raise ValueError("Richardson extrapolation needs three resolutions")
    (_, n2, n3), (k1, k2, k3) = ns[-3:], ks[-3:]
    r = n3 / n2
    fit = observed_order(ns, ks)
    fitted = fit is not None
    p = fit if fitted else p_assumed
    kinf = k3 + (k3 - k2) / (r**p - 1)
    k_assumed = k3 + (k3 - k2) / (r**p_assumed - 1)
    err = max(1.25 * abs(k3 - k2) / (r**p - 1), abs(kinf - k_assumed) if fitted else 0.0)
    if (k1 - k2) * (k2 - k3) <= 0:
        err = max(err, max(ks[-3:]) - min(ks[-3:]))
    return RichardsonEstimate(kinf, p, fitted, err)

"""Wendland C4 kernel plugin for porosph.

Wendland (1995), Adv. Comput. Math. 4, 389; written for support 2h with the normalisation of
Dehnen & Aly (2012), MNRAS 425, 1068, table 1: W = sigma_d / h^d (1 - q/2)^6 (35/12 q^2 + 3q + 1)
for q = r/h < 2, sigma_2 = 9/(4 pi), sigma_3 = 495/(256 pi).

Installing this package registers the kernel through the ``porosph`` entry-point group; a config
then says ``kernel: wendland_c4``.
"""
import math

from numba import njit

from porosph import hookimpl
from porosph.kernels import KernelSpec


@njit(cache=True, inline="always")
def f(q):
    if q < 2.0:
        t = 1.0 - 0.5 * q
        t2 = t * t
        return t2 * t2 * t2 * (35.0 / 12.0 * q * q + 3.0 * q + 1.0)
    return 0.0


@njit(cache=True, inline="always")
def dfdq(q):
    # d/dq [(1 - q/2)^6 (35/12 q^2 + 3q + 1)] = -(14/3) q (1 + 5q/2) (1 - q/2)^5
    if q < 2.0:
        t = 1.0 - 0.5 * q
        t2 = t * t
        return -(14.0 / 3.0) * q * (1.0 + 2.5 * q) * t2 * t2 * t
    return 0.0


SPEC = KernelSpec(
    name="wendland_c4", f=f, dfdq=dfdq, support=2.0,
    sigma={2: 9.0 / (4.0 * math.pi), 3: 495.0 / (256.0 * math.pi)},
    h_over_dx=2.0,
    description="Wendland C4, support 2h (plugin example)",
    reference="Wendland (1995); Dehnen & Aly (2012) MNRAS 425:1068",
    pairing_free=True,
)


@hookimpl
def porosph_kernels():
    return [SPEC]

"""Wendland C2 kernel, Wendland (1995), Adv. Comput. Math. 4, 389, with support 2h and the
normalisation of Dehnen & Aly (2012), MNRAS 425, 1068, table 1 (written for q = r/h < 2)."""
import math

from numba import njit

from porosph.hookspec import hookimpl
from porosph.kernels import KernelSpec


@njit(cache=True, inline="always")
def f(q):
    if q < 2.0:
        t = 1.0 - 0.5 * q
        t2 = t * t
        return t2 * t2 * (2.0 * q + 1.0)
    return 0.0


@njit(cache=True, inline="always")
def dfdq(q):
    # d/dq [(1 - q/2)^4 (2q + 1)] = -5 q (1 - q/2)^3
    if q < 2.0:
        t = 1.0 - 0.5 * q
        return -5.0 * q * t * t * t
    return 0.0


SPEC = KernelSpec(
    name="wendland_c2",
    f=f,
    dfdq=dfdq,
    support=2.0,
    sigma={2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)},
    h_over_dx=1.5,      # chosen by measurement: docs/choices.md
    description="Wendland C2, support 2h (free of the pairing instability)",
    reference="Wendland (1995) Adv. Comput. Math. 4:389; Dehnen & Aly (2012) MNRAS 425:1068",
    pairing_free=True,
)


@hookimpl
def porosph_kernels():
    return [SPEC]

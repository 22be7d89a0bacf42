"""Built-in equations of state."""
from numba import njit

from porosph.schema import Field
from porosph.eos import EOSSpec
from porosph.hookspec import hookimpl


@njit(cache=True, inline="always")
def morris_pressure(rho, params):
    # p = c^2 rho: Morris, Fox & Zhu (1997), J. Comput. Phys. 136, 214, eq. (10).
    c = params[1]
    return c * c * rho


@njit(cache=True, inline="always")
def linear_pressure(rho, params):
    # p = c^2 (rho - rho0) + p_b: the linearised (Tait, gamma = 1) form without background
    # pressure unless p_b is given; Morris et al. (1997) sec. 2 discuss the choice.
    rho0 = params[0]
    c = params[1]
    return c * c * (rho - rho0) + params[2]


@njit(cache=True, inline="always")
def tait_pressure(rho, params):
    # Tait equation, Monaghan (1994), J. Comput. Phys. 110, 399, eq. (3.1) (Batchelor 1967):
    # p = rho0 c^2 / gamma ((rho/rho0)^gamma - 1) + p_b.
    rho0 = params[0]
    c = params[1]
    gamma = params[2]
    return rho0 * c * c / gamma * ((rho / rho0) ** gamma - 1.0) + params[3]


@hookimpl
def porosph_equations_of_state():
    pb = Field(float, 0.0, check=lambda v: v >= 0, allowed=">= 0",
               doc="background pressure p_b in units of rho0 c^2")
    return [
        EOSSpec("morris", morris_pressure,
                "p = c^2 rho (Morris 1997; positive pressure everywhere)",
                "Morris, Fox & Zhu (1997) eq. (10)"),
        EOSSpec("linear", linear_pressure,
                "p = c^2 (rho - rho0) + p_b (no background pressure by default)",
                "Morris, Fox & Zhu (1997) sec. 2", params={"background": pb}),
        EOSSpec("tait", tait_pressure,
                "p = rho0 c^2/gamma ((rho/rho0)^gamma - 1) + p_b (compressible liquids)",
                "Monaghan (1994) eq. (3.1)",
                params={"gamma": Field(float, 7.0, check=lambda v: v > 0, allowed="> 0",
                                       doc="polytropic exponent"),
                        "background": pb}),
    ]

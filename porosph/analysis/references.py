"""The reference permeability each sphere-lattice point is held against, with its source.

The published and computed numbers live in porosph.reference; this module chooses among them
for a point of the lattice table and puts the independent values beside the choice.
"""
from __future__ import annotations

import json
from pathlib import Path

from porosph.analysis.lattices import lattice_case
from porosph.reference import HASIMOTO_B, geometry_reference, k_from_K, kozeny_carman

def reference_permeability(cfg: dict):
    """The literature (or exact) permeability of a resolved case config where porosph has one:
    (k in m^2, source) or None (porosph.reference.geometry_reference of its geometry as the
    run builds it)."""
    from porosph.scene import Scene
    return geometry_reference(Scene.from_config(cfg).geometry)


#: Largest solid fraction at which the two-term dilute limit is used (its neglected O(c^2)
#: terms stay below about 1%).
DILUTE_MAX_C = 0.06

#: Largest relative error estimate of an LBM value that may serve as the reference.
LBM_MAX_ERROR = 0.1


def dilute_reference(lattice: str, c: float, a: float):
    """k of a dilute sphere lattice, 1/K = 1 - b c^(1/3) + c.

    Parameters
    ----------
    lattice : {"sc", "bcc", "fcc"}
    c : float
        Solid fraction.
    a : float
        Sphere radius.

    Returns
    -------
    (float, str) or None
        k and its source, only for c <= ``DILUTE_MAX_C`` (porosity >= 0.94).

    Notes
    -----
    The leading terms of the dilute expansion (Hasimoto 1959, J. Fluid Mech. 5, 317; Sangani &
    Acrivos 1982, Int. J. Multiphase Flow 8, 343, eq. 60 to that order), b the lattice's
    Madelung-type constant (porosph.reference.HASIMOTO_B).
    """
    if c > DILUTE_MAX_C:
        return None
    K = 1.0 / (1.0 - HASIMOTO_B[lattice] * c ** (1 / 3) + c)
    return k_from_K(K, a, c), "dilute limit 1/K = 1 - b c^(1/3) + c (Hasimoto 1959)"


def load_lbm_reference(path) -> dict:
    """Richardson-extrapolated lattice-Boltzmann values (benchmarks/peers/lbmpy_lattices.py,
    interpolated bounce-back; an independent method) keyed by (lattice, porosity to 1e-6);
    empty where the file does not exist."""
    path = Path(path)
    if not path.exists():
        return {}
    return {(e["lattice"], round(e["porosity"], 6)): e
            for e in json.loads(path.read_text()).get("extrapolated", [])}


def lattice_references(lattice: str, porosity: float, radius: float, diameter: float,
                       lbm: dict) -> dict:
    """The reference of one sphere-lattice point and the values beside it.

    Parameters
    ----------
    lattice : {"sc", "bcc", "fcc"}
    porosity : float
    radius, diameter : float
        Sphere radius and diameter in the units of k's length (m).
    lbm : dict
        :func:`load_lbm_reference`'s values.

    Returns
    -------
    dict
        ``reference`` and ``reference_source`` (None, None where there is none);
        ``kozeny_carman``; ``dilute_limit`` where it applies; ``lbm`` and ``lbm_error``
        where the LBM peer has the point.

    Notes
    -----
    In order: the literature (Zick & Homsy 1982 / Sangani & Acrivos 1982 for SC) and the
    Stokes solution computed by their method for BCC and FCC and for SC between their values
    (porosph.reference.reference_permeability); for consolidated packings the independent LBM
    value where its own error estimate is at most ``LBM_MAX_ERROR`` (an unconverged one near
    pore closure is shown, not used); else the dilute limit (:func:`dilute_reference`).
    """
    c = 1 - porosity
    out = {"kozeny_carman": kozeny_carman(diameter, porosity)}
    ref = reference_permeability(lattice_case(lattice, porosity, 16))
    dil = dilute_reference(lattice, c, radius)
    if dil:
        out["dilute_limit"] = dil[0]
    e = lbm.get((lattice, round(porosity, 6)))
    if e:
        out["lbm"] = e["k_inf_over_d2"] * diameter * diameter
        out["lbm_error"] = e["error_estimate"] * diameter * diameter
    if ref is None and e and e["error_estimate"] <= LBM_MAX_ERROR * e["k_inf_over_d2"]:
        ref = (out["lbm"], f"LBM here (lbmpy, interpolated bounce-back, Richardson "
                           f"{'/'.join(map(str, e['ns'][-3:]))}^3, "
                           f"+-{100 * e['error_estimate'] / e['k_inf_over_d2']:.1f}%)")
    if ref is None:
        ref = dil
    out["reference"], out["reference_source"] = (ref if ref else (None, None))
    return out

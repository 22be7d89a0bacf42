"""The sphere-lattice table from its runs: per point the finest run, the Richardson value, the
reference and the errors (benchmarks/validate_lattices.py formats it)."""
from __future__ import annotations

from porosph.analysis.lattices import CELL_SIZE, FORMAL_ORDER, TOUCHING_POROSITY
from porosph.analysis.references import lattice_references
from porosph.analysis.richardson import richardson


def summarise(rows: dict, resolutions, boundary: str, lbm: dict) -> list[dict]:
    """One entry per (lattice, porosity) run with ``boundary``, SC, BCC, FCC in turn and
    porosity increasing.

    Parameters
    ----------
    rows : dict
        Runs keyed by porosph.analysis.lattices.lattice_key (a RunStore's ``runs``).
    resolutions : sequence of int
        The resolutions of the table, increasing; runs at others are left out.
    boundary : str
        The wall model whose runs are summarised.
    lbm : dict
        porosph.analysis.references.load_lbm_reference's values.

    Returns
    -------
    list of dict
        Per point: the finest run's k, k/d^2 and resolution; ``converged`` (every run);
        ``solid_pressure`` (the set over the runs; rows without one ran with the
        extrapolated pressure); ``cost`` per resolution (simulated particles, culled solid
        particles, CPU seconds or else wall seconds, CFL); the references
        (porosph.analysis.references.lattice_references); with three or more runs the
        Richardson value (``k_richardson``, ``order``, ``order_fitted``,
        ``richardson_error``); the hydraulic radius (pore volume over wetted area, Carman
        1937) in units of the cell; and where there is a reference, the error of every run
        (``errors_by_n``), of the finest (``error``) and of the Richardson value.
    """
    from porosph.geometry.lattice import surface_area_in_cell
    table = []
    for lat in ("sc", "bcc", "fcc"):
        for phi in sorted({r["porosity"] for r in rows.values() if r["lattice"] == lat
                           and r.get("boundary", "morris") == boundary}):
            runs = [rows.get((lat, round(phi, 6), n, boundary)) for n in resolutions]
            ok = [x for x in runs if x and "k" in x]
            if not ok:
                continue
            fine = ok[-1]
            # overlapping only below touching (runs at BCC touching may carry the flag)
            ent = {"lattice": lat, "porosity": phi,
                   "overlapping": fine["overlapping"] and phi < TOUCHING_POROSITY[lat] - 1e-9,
                   "diameter": fine["diameter"], "resolution": fine["resolution"],
                   "k": fine["k"], "k_over_d2": fine["k_over_d2"],
                   "converged": all(x.get("converged", True) for x in ok),
                   "solid_pressure": sorted({x.get("solid_pressure") or "extrapolated"
                                             for x in ok}),
                   "cost": {n: (x["n_fluid"] + x["n_solid"], x["n_solid_culled"],
                                x.get("cpu_s", x["wall_s"]),
                                x.get("cfl", 0.25))
                            for n, x in zip(resolutions, runs) if x and "k" in x}}
            ent.update(lattice_references(lat, phi, fine["radius"], fine["diameter"], lbm))
            if len(ok) >= 3:
                kinf, p, fitted, err = richardson([x["resolution"] for x in ok],
                                                  [x["k"] for x in ok],
                                                  FORMAL_ORDER.get(boundary, 1.0))
                ent.update({"k_richardson": kinf, "order": p, "order_fitted": fitted,
                            "richardson_error": err})
            ent["hydraulic_radius"] = phi / surface_area_in_cell(lat, fine["radius"] / CELL_SIZE)
            if ent["reference"]:
                ent["errors_by_n"] = {x["resolution"]: x["k"] / ent["reference"] - 1 for x in ok}
                ent["error"] = ent["k"] / ent["reference"] - 1
                if "k_richardson" in ent:
                    ent["error_richardson"] = ent["k_richardson"] / ent["reference"] - 1
            table.append(ent)
    return table

"""The sphere-lattice validation table: its points, the config of each run, the key of a run.

benchmarks/validate_lattices.py runs the table; benchmarks/lattice_offsets.py,
benchmarks/solid_pressure.py, benchmarks/ghost_error.py and benchmarks/peers/lbmpy_lattices.py
meet it point for point through the names here.
"""
from __future__ import annotations

from porosph.reference import C_MAX

#: Porosity at which the spheres of each lattice touch (1 - the packing fraction).
TOUCHING_POROSITY = {lat: 1 - C_MAX[lat] for lat in C_MAX}

#: The porosities of the table: separate spheres from dilute to touching, and consolidated
#: (overlapping) grains down to near pore closure.
TABLE_POROSITIES = {
    "sc": [0.1, 0.25, TOUCHING_POROSITY["sc"], 0.55, 0.657, 0.784, 0.875, 0.95],
    "bcc": [0.05, 0.15, TOUCHING_POROSITY["bcc"], 0.45, 0.6, 0.75, 0.875, 0.95],
    "fcc": [0.08, 0.15, TOUCHING_POROSITY["fcc"], 0.4, 0.55, 0.7, 0.85, 0.95],
}

#: The formal order of each wall model's error, assumed where a resolution series does not fit
#: one: Morris and rigid walls first order (the error band of docs/validation/lattices.md),
#: mirror walls second order (exact for quadratic wall profiles; docs/choices.md, "Wall model").
FORMAL_ORDER = {"morris": 1.0, "rigid": 1.0, "mirror": 2.0}

#: Edge of the cubic cell of every table run (m).
CELL_SIZE = 1e-3


def lattice_case(lattice: str, porosity: float, n: int, kernel: str = "wendland_c2",
                 boundary="mirror") -> dict:
    """The config of one table run: the lattice at this porosity in a cubic cell of
    ``CELL_SIZE``, ``n`` particles along its edge, creeping flow at Re = 0.01 along x.

    Parameters
    ----------
    lattice : {"sc", "bcc", "fcc"}
    porosity : float
    n : int
        Particles along the cell edge.
    kernel : str
    boundary : str or dict
        A boundary model name or its config (``{"type": "mirror", "pressure": ...}``).
    """
    return {"dimension": 3,
            "geometry": {"type": "lattice", "lattice": lattice, "porosity": float(porosity),
                         "cell_size": CELL_SIZE},
            "resolution": n, "kernel": kernel, "boundary": boundary,
            "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01},
            "run": {"tolerance": 1e-5, "progress_seconds": 1e9}}


def lattice_key(row: dict) -> tuple:
    """The identity of a table run: (lattice, porosity to 1e-6, resolution, boundary model);
    rows without a boundary model are Morris-wall runs."""
    return (row["lattice"], round(row["porosity"], 6), row["resolution"],
            row.get("boundary", "morris"))

"""The Navier slip wall: registered as a third party's plugin, no-slip at b = 0, the slip
Poiseuille solution at b > 0, bad options refused."""
from pathlib import Path

import numpy as np
import pytest

import porosph as pph
from porosph.plugins import PluginManager
from porosph_navier_slip import slip_poiseuille_permeability, slip_poiseuille_velocity

GAP, MU, RHO, F = 1e-3, 1e-3, 1000.0, 2e-4


def plates(boundary, n=20):
    return {"dimension": 2, "geometry": {"type": "plates", "gap": GAP}, "resolution": n,
            "fluid": {"density": RHO, "dynamic_viscosity": MU, "body_force": [F, 0.0]},
            "kernel": "wendland_c2", "boundary": boundary, "run": {"tolerance": 1e-6}}


def test_registered_through_entry_point():
    pm = PluginManager()
    assert "navier_slip" in pm.names("boundary")
    assert "porosph-navier-slip" in pm.origin("boundary", "navier_slip")


def test_engine_does_not_know_it():
    engine = Path(pph.__file__).parent / "engine"
    assert not any("slip" in p.read_text() for p in engine.glob("*.py"))


def test_zero_slip_length_is_morris_no_slip():
    """b = 0: beta_t = (d_a + d_B) / d_a = 1 + d_B / d_a = beta_n, Morris' factor; the same
    steps and k to rounding."""
    m = pph.run(plates({"type": "morris", "cap": 6.0}), quiet=True)
    s = pph.run(plates({"type": "navier_slip", "slip_length": 0.0, "cap": 6.0}), quiet=True)
    assert s.steps == m.steps
    assert s.permeability == pytest.approx(m.permeability, rel=1e-10)


@pytest.mark.parametrize("b_over_gap,tol", [(0.05, 0.012), (0.5, 0.012)])
def test_slip_poiseuille(b_over_gap, tol):
    """Plates at 20 across: k within tol of gap^2/12 + b gap/2, and the steady profile within
    tol of the slip parabola (relative to its peak); measured in docs/validation/navier_slip.md."""
    b = b_over_gap * GAP
    r = pph.run(plates({"type": "navier_slip", "slip_length": b}), quiet=True)
    assert r.converged
    k = slip_poiseuille_permeability(GAP, b)
    assert abs(r.permeability / k - 1) < tol, r.permeability / k - 1
    u = slip_poiseuille_velocity(r.x_fluid[:, 1], GAP, b, MU / RHO, F)
    peak = slip_poiseuille_velocity(GAP / 2, GAP, b, MU / RHO, F)
    assert np.abs(r.v_fluid[:, 0] - u).max() / peak < tol
    # slip raises k by the factor (1 + 6 b / gap)
    assert r.permeability > (1 + 6 * b_over_gap) * GAP**2 / 12 * (1 - tol)


def test_bad_slip_length_refused():
    with pytest.raises(pph.ConfigError, match="boundary.slip_length = -1.0: must be >= 0"):
        pph.load_config(plates({"type": "navier_slip", "slip_length": -1.0}))

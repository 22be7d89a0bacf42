"""Smoothing kernels.

A kernel is ``W(r, h) = sigma_d / h**d * f(q)`` with ``q = r / h`` and compact support
``q < support``. A plugin gives ``f`` and ``df/dq`` as top-level numba-jitted functions (so that
the generated engine module can import them by name and cache safely) and the dimensionless
normalisation constants ``sigma_d`` for d = 2 and 3.
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class KernelSpec:
    name: str
    f: object            # jitted f(q)
    dfdq: object         # jitted df/dq(q)
    support: float       # support radius in units of h
    sigma: dict          # {2: sigma_2, 3: sigma_3}
    h_over_dx: float     # default smoothing length in units of the particle spacing
    description: str = ""
    reference: str = ""
    params: dict = field(default_factory=dict)
    # free of the pairing instability at any neighbour number (a kernel whose Fourier
    # transform is non-negative: the Wendland functions, Dehnen & Aly 2012, MNRAS 425, 1068,
    # sec. 3); the transport velocity's background pressure pairs the others' particles
    # (docs/choices.md, "Transport velocity")
    pairing_free: bool = False

    def w(self, r, h, dim):
        """Kernel value (numpy, vectorised), for analysis and tests."""
        import numpy as np
        q = np.asarray(r, dtype=float) / h
        return self.sigma[dim] / h**dim * _vec(self.f)(q)

    def dwdr(self, r, h, dim):
        """Radial derivative dW/dr (numpy, vectorised)."""
        import numpy as np
        q = np.asarray(r, dtype=float) / h
        return self.sigma[dim] / h ** (dim + 1) * _vec(self.dfdq)(q)


def _vec(fn):
    import numpy as np
    return np.vectorize(lambda q: fn(float(q)), otypes=[float])

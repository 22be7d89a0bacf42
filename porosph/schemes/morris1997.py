"""The ``morris1997`` scheme: weakly compressible SPH of Morris, Fox & Zhu (1997) with the
defaults porosph chose by measurement (docs/choices.md): the kernel and the wall model follow
the mode that runs (``auto``, resolved by porosph.plan.choose_components), and ``morris1997_published``: the
paper's own settings (quintic spline with h = dx, p = c^2 rho, wall cap 1.5)."""
from porosph.hookspec import hookimpl
from porosph.schemes import Scheme


@hookimpl
def porosph_schemes():
    return [
        Scheme("morris1997",
               defaults={"kernel": "auto", "boundary": "auto",
                         "integrator": "verlet", "eos": "linear"},
               mode_defaults={"kernel": {"fixed": "wendland_c2", "dynamic": "wendland_c2"},
                              "boundary": {"fixed": "mirror", "dynamic": "morris"}},
               mode_reasons={
                   "fixed": "fixed particles (creeping or eulerian mode): mirror walls with "
                            "wendland_c2 at h = 1.5 dx, the most accurate measured combination "
                            "(SC, BCC and FCC lattices at 40^3 within 1.2% of the Stokes "
                            "references at every separate-sphere porosity, where morris walls "
                            "are off by up to +31%; cylinder arrays at the kernel floor, "
                            "+0.3%, at 100 across; docs/choices.md, 'Wall model on curved "
                            "walls')",
                   "dynamic": "moving particles (dynamic mode): morris walls (the mirror model "
                              "needs fixed particles) with wendland_c2 at h = 1.5 dx and the "
                              "transport velocity (Adami, Hu & Adams 2013), which keeps the "
                              "particles evenly spread: on the square cylinder array at 50 "
                              "across k is +0.79% from the FEM at Re 1, 0.21% from the same "
                              "kernel and walls on fixed particles, where without it the "
                              "particles disorder and k is -6.5%; the background pressure "
                              "pairs cubic_spline's particles (docs/choices.md, 'Transport "
                              "velocity')"},
               description="Morris 1997 WCSPH with porosph's measured defaults"),
        Scheme("morris1997_published",
               defaults={"kernel": "quintic_spline", "boundary": "morris",
                         "integrator": "verlet", "eos": "morris"},
               h_over_dx={"quintic_spline": 1.0},
               options={"boundary": {"cap": 1.5}},
               description="Morris, Fox & Zhu (1997) as published"),
    ]

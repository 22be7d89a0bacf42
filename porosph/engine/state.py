"""The two bundles of arrays passed to the compiled engine.

``State`` holds what evolves (fluid particles and their cell list); ``Params`` what is fixed for
a run (solid particles and their cell list, the periodic box, the wall distance field, physical
constants). Both are plain namedtuples of numpy arrays and floats: numba passes them by value
without boxing, and the generated module caches on disk because these classes are importable.
Vectors of the box are always 3 long (the third entry unused in 2D).
"""
from collections import namedtuple

State = namedtuple("State", [
    "x", "v", "rho", "a", "drho", "p",          # fluid particles (nf, D) / (nf,)
    "cell_of", "cell_start", "cell_count", "order",   # fluid cell list
    "vt", "at",                                 # transport-velocity formulation: the velocity
                                                # the particles move with and the background
                                                # pressure's acceleration (nf, D); (0, D)
                                                # where it is off
])

Params = namedtuple("Params", [
    "xs", "s_start", "s_count", "s_order",     # solid particles and their (static) cell list
    "ds",                                      # solid depth below the wall (kernel-sum models)
    "psol",                                    # solid pressure (extrapolated models)
    "qsol",                                    # pressure: adjoint, Q_s / sum_f W_sf
    "vsol", "g_ptr", "g_idx", "g_w",           # mirror ghosts: velocity (ns, 3) and the CSR
                                               # weights vsol_j = sum_k g_w v_k (static)
    "lo", "L", "cs", "nc", "per",              # box origin, edge, cell size, cells, periodic flags
    "sdf", "sdf_lo", "sdf_h", "sdf_n",         # signed wall distance on a periodic node grid
    "m", "h", "sigma_h", "mu", "eta2", "rho0", "ps",   # constants; ps: solid pressure
    "pb",                                      # background pressure (transport velocity), Pa
    "eos", "bnd", "body",                      # eos params, boundary params, body force (3,)
])

# The lattice stencil of fixed particles (creeping-flow mode): site maps each lattice site to
# its particle (fluid index >= 0, solid index js as -js - 2, -1: none); fsite/ssite are the
# sites of the fluid/solid particles; off the integer offsets inside the kernel support (0
# excluded) with their r = x_i - x_j, |r|^2, |r|, (1/r) dW/dr and W; s_ptr, s_nbr, s_off the
# fluid neighbours of each solid particle and their offsets (porosph.engine.stencil_pairs);
# pad the site map widened by pw sites on each side of each axis (pn sites per axis: periodic
# images, or -1 off a closed face) and poff each offset's shift in it.
Stencil = namedtuple("Stencil", ["site", "n", "fsite", "ssite", "off", "r", "rr2", "rr", "F", "W",
                                 "s_ptr", "s_nbr", "s_off", "pad", "pn", "pw", "poff"])

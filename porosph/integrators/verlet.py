"""Stormer-Verlet in kick-drift-kick form (velocity Verlet), symplectic and time-reversible
for conservative forces: Verlet (1967), Phys. Rev. 159, 98; Hairer, Lubich & Wanner (2003),
Acta Numerica 12, 399, eq. (1.5). The density is advanced with the velocity (half kicks), as in
Monaghan (2005), Rep. Prog. Phys. 68, 1703, sec. 9.1. With the transport-velocity formulation
(TVF) the particles drift with vt(n+1/2) = v(n+1/2) + dt/2 a_b(n), a_b the background
pressure's acceleration (Adami, Hu & Adams 2013, J. Comput. Phys. 241, 292, eq. 13, in the
half-step form of their sec. 2.5)."""
from porosph.hookspec import hookimpl
from porosph.integrators import IntegratorSpec

SOURCE = '''
@njit(cache=True, parallel=True)
def run_chunk(nsteps, dt, S, P):
    xf, vf, rhof, af, drhof = S.x, S.v, S.rho, S.a, S.drho
    vtf, atf = S.vt, S.at
    nf = xf.shape[0]
    half = 0.5 * dt
    for step in range(nsteps):
        for i in prange(nf):                       # kick: v(n+1/2), rho(n+1/2)
            for d in range(D):
                vf[i, d] += half * af[i, d]
                if TVF:
                    vtf[i, d] = vf[i, d] + half * atf[i, d]
            rhof[i] += half * drhof[i]
        for i in prange(nf):                       # drift: x(n+1)
            for d in range(D):
                xf[i, d] += dt * (vtf[i, d] if TVF else vf[i, d])
        wrap(xf, P)
        build_cells(S, P)
        interact(S, P)                             # a(n+1), drho(n+1)
        for i in prange(nf):                       # kick: v(n+1), rho(n+1)
            for d in range(D):
                vf[i, d] += half * af[i, d]
            rhof[i] += half * drhof[i]


@njit(cache=True, parallel=True)
def run_chunk_split(nsteps, dt, S, P):
    # The density advanced like a position, between the kicks, from the half-step velocities
    # (Stormer-Verlet of the acoustic pair v, rho: stable to the acoustic CFL limit, where the
    # density kicks above advance it by forward Euler and need viscous damping to outweigh
    # that, dt c^2 / nu below about 1). One more (density-only) pass per step.
    xf, vf, rhof, af, drhof = S.x, S.v, S.rho, S.a, S.drho
    vtf, atf = S.vt, S.at
    nf = xf.shape[0]
    half = 0.5 * dt
    for step in range(nsteps):
        for i in prange(nf):                       # kick: v(n+1/2)
            for d in range(D):
                vf[i, d] += half * af[i, d]
                if TVF:
                    vtf[i, d] = vf[i, d] + half * atf[i, d]
        density_rate(S, P)                         # drho(x(n), v(n+1/2))
        for i in prange(nf):                       # drift: x(n+1), rho(n+1)
            for d in range(D):
                xf[i, d] += dt * (vtf[i, d] if TVF else vf[i, d])
            rhof[i] += dt * drhof[i]
        wrap(xf, P)
        build_cells(S, P)
        interact(S, P)                             # a(n+1)
        for i in prange(nf):                       # kick: v(n+1)
            for d in range(D):
                vf[i, d] += half * af[i, d]
'''


@hookimpl
def porosph_integrators():
    return [IntegratorSpec("verlet", SOURCE,
                           "Stormer-Verlet kick-drift-kick, one force evaluation per step",
                           "Verlet (1967); Hairer, Lubich & Wanner (2003)",
                           transport_velocity=True)]

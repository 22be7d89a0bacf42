"""Coarse-to-fine start: a finished run's flow interpolated onto this run's particles."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from porosph.schema import ConfigError


def read_source(source, dim):
    """(x, v, p, h, body force, geometry config) of the fluid of a finished run: a Result, or
    its output folder (final.vtu + summary.json) or final.vtu itself."""
    if not isinstance(source, (str, Path)):
        return (source.x_fluid, source.v_fluid, source.p_fluid, source.h,
                np.asarray(source.config["fluid"]["body_force"], float),
                source.config["geometry"])
    import meshio
    try:
        src = Path(source)
        vtu = src / "final.vtu" if src.is_dir() else src
        summ = json.loads((vtu.parent / "summary.json").read_text())
        mesh = meshio.read(vtu)
        fl = mesh.point_data["kind"] == 0
        return (mesh.points[fl, :dim], mesh.point_data["velocity"][fl, :dim],
                mesh.point_data["pressure"][fl], summ["h"],
                np.asarray(summ["config"]["fluid"]["body_force"], float),
                summ["config"]["geometry"])
    except Exception as e:       # a missing or foreign file: meshio and json raise many types
        raise ConfigError(f"run.start_from = {str(source)!r}: not a finished run (its output "
                          "folder with final.vtu and summary.json, or that final.vtu): "
                          f"{type(e).__name__}: {str(e)[:200]}") from None


def start_from(engine, plan, fluid, geometry_config, source):
    """Interpolate a finished run's velocity and pressure onto the engine's fluid particles
    by a Shepard (normalised kernel) average over the source's fluid particles within its
    kernel support, periodic axes wrapped. Stokes flow is linear in the force, so v scales
    with f; the density carries the pressure, rho - rho0 = p / c^2 (linear equation of
    state)."""
    import scipy.sparse as sp
    from scipy.spatial import cKDTree
    S, dim, kernel = engine.S, engine.dim, engine.kernel
    xc, vc, pc, hc, fc, geo_c = read_source(source, dim)
    if geo_c != geometry_config:
        raise ConfigError(f"run.start_from: the source run's geometry {geo_c} differs from "
                          f"this run's {geometry_config}")
    box = np.where(engine.periodic, engine.L, engine.L + 10 * (engine.support + hc * 3))[:dim]
    wrap = lambda x: np.mod(x - engine.lo[:dim], box)
    tc, tf = cKDTree(wrap(xc), boxsize=box), cKDTree(wrap(S.x), boxsize=box)
    D = tc.sparse_distance_matrix(tf, kernel.support * hc, output_type="coo_matrix")
    Wm = sp.csr_matrix((kernel.w(D.data, hc, dim) + 1e-300, (D.col, D.row)),
                       shape=(S.x.shape[0], xc.shape[0]))
    wsum = np.asarray(Wm.sum(axis=1)).ravel()
    v, p = Wm @ vc, Wm @ pc
    lonely = wsum <= 0
    if lonely.any():                 # no source particle within its support: nearest
        near = tc.query(wrap(S.x[lonely]))[1]
        v[lonely], p[lonely], wsum[lonely] = vc[near], pc[near], 1.0
    v /= wsum[:, None]
    p /= wsum
    scale = fluid.force_magnitude / float(np.linalg.norm(fc))
    S.v[:] = v * scale
    S.rho[:] = fluid.density + p * scale / plan.sound_speed**2

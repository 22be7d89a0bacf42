"""Validation: body-force-driven flow through periodic arrays of cylinders.

1. The Morris et al. (1997) lattice (square cell 0.1 m, radius 0.02 m, F = 1.5e-7 m/s^2,
   nu = 1e-6 m^2/s): SPH velocity field against the FEM field (relative L2 error over the fluid
   particles) and permeability against FEM, for each boundary model.
2. Square arrays, solid fraction 0.05-0.5, at 25, 50, 100 particles across, each boundary model
   and kernel, against Sangani & Acrivos (1982) (../shared/refdata/cylinders.csv or the copy in
   porosph/reference); hexagonal arrays against FEM.
3. Speed against error: wall time to steady state and permeability error, per setup.

Writes benchmarks/results/validate_cylinders.json and docs/validation/cylinders.md (and the
speed-error plot).

    python benchmarks/validate_cylinders.py                 # everything (long: about an hour)
    python benchmarks/validate_cylinders.py --resolutions 25 50 --quick
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import porosph as pph
from porosph.analysis.fem import fem_reference
from porosph.reference import cylinders_square_sa

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "validation"                             # the report and the plot
DATA = Path(__file__).resolve().parent / "results" / "validate_cylinders.json"


TOLERANCE = 1e-5


def case(arrangement, c, res, kernel, boundary, radius=None, cell=0.1, force=None, re=None):
    g = {"type": "cylinders", "cell_size": cell, "arrangement": arrangement}
    if radius is not None:
        g["radius"] = radius
    else:
        g["solid_fraction"] = c
    fluid = {"density": 1000.0, "dynamic_viscosity": 1e-3, "body_force": [force or 1.0, 0.0]}
    if re is not None:
        fluid["reynolds"] = re
    return {"dimension": 2, "geometry": g, "resolution": res, "fluid": fluid,
            "kernel": kernel, "boundary": boundary,
            "run": {"stop": "steady", "tolerance": TOLERANCE, "progress_seconds": 1e9}}


def boundary_spec(text):
    """'morris:cap=null' -> {'type': 'morris', 'cap': None}."""
    import yaml
    name, _, opts = text.partition(":")
    spec = {"type": name}
    for kv in filter(None, opts.split(",")):
        k, v = kv.split("=")
        spec[k] = yaml.safe_load(v)
    return spec


def run(cfg):
    sim = pph.Simulation.from_config(cfg)
    t0 = time.perf_counter()
    r = sim.run(quiet=True)
    return sim, r, time.perf_counter() - t0


def field_error(sim, r, fem):
    """Relative L2 error of the SPH velocity against FEM over the fluid particles."""
    ufem = fem.velocity_at(r.x_fluid)
    ok = np.isfinite(ufem).all(axis=1)
    d = r.v_fluid[ok] - ufem[ok]
    return float(np.sqrt((d**2).sum() / (ufem[ok] ** 2).sum())), int((~ok).sum())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolutions", type=int, nargs="*", default=[25, 50, 100])
    ap.add_argument("--fractions", type=float, nargs="*", default=[0.05, 0.1, 0.2, 0.3, 0.4, 0.5])
    ap.add_argument("--kernels", nargs="*", default=["cubic_spline", "wendland_c2"])
    ap.add_argument("--boundaries", nargs="*",
                    default=["morris", "morris:cap=null", "holmes", "rigid"],
                    help="boundary models, options after ':' as key=value,...")
    ap.add_argument("--hex-resolutions", type=int, nargs="*", default=[25, 50, 100])
    ap.add_argument("--morris-resolution", type=int, default=50)
    ap.add_argument("--skip-morris", action="store_true")
    ap.add_argument("--skip-hex", action="store_true")
    ap.add_argument("--skip-square", action="store_true")
    ap.add_argument("--tolerance", type=float, default=1e-5,
                    help="run.tolerance of the steady-state criterion (recorded per row)")
    ap.add_argument("--append", action="store_true",
                    help="merge into the existing rows (same case keys replaced)")
    a = ap.parse_args(argv)
    global TOLERANCE
    TOLERANCE = a.tolerance
    OUT.mkdir(parents=True, exist_ok=True)
    rows = []
    old = {"morris_lattice": [], "arrays": []}
    if a.append and DATA.exists():
        old = json.loads(DATA.read_text())
    # --- 1. Morris 1997 lattice -----------------------------------------------------
    morris_rows = []
    fem = None
    if not a.skip_morris:
        for kernel in a.kernels:
            for bnd in a.boundaries:
                cfg = case("square", None, a.morris_resolution, kernel, boundary_spec(bnd),
                           radius=0.02, force=1.5e-7)
                cfg["fluid"]["dynamic_viscosity"] = 1e-3
                try:
                    sim, r, wall = run(cfg)
                except pph.SimulationUnstable as e:
                    morris_rows.append({"kernel": kernel, "boundary": bnd,
                                        "resolution": a.morris_resolution,
                                        "unstable": str(e).split(";")[0]})
                    print(f"Morris lattice {kernel:<13s} {bnd:<7s} UNSTABLE: {e}", flush=True)
                    continue
                if fem is None:     # the Re ~ 2 flow: steady Navier-Stokes FEM
                    fem = fem_reference(sim.scene.geometry, 1e-3, 1000.0, (1.5e-7, 0.0),
                                                           mesh_size=0.1 / 40, inertia=True)
                l2, outside = field_error(sim, r, fem)
                row = {"kernel": kernel, "boundary": bnd, "resolution": a.morris_resolution,
                       "k_sph": r.permeability, "k_fem": fem.permeability,
                       "k_error": r.permeability / fem.permeability - 1,
                       "velocity_l2_error": l2, "reynolds": r.reynolds, "steps": r.steps,
                       "wall_s": wall, "converged": r.converged, "mode": r.mode}
                morris_rows.append(row)
                print(f"Morris lattice {kernel:<13s} {bnd:<7s} k err {100 * row['k_error']:+.2f}% "
                      f"L2 {100 * l2:.2f}%  Re {r.reynolds:.2e}  {wall:.1f}s", flush=True)
    # --- 2. square arrays against Sangani & Acrivos, hexagonal against FEM -------------
    fem_cache = {}
    arrangements = [x for x, skip in (("square", a.skip_square), ("hexagonal", a.skip_hex))
                    if not skip]
    for arrangement in arrangements:
        for c in a.fractions:
            for res in (a.resolutions if arrangement == "square" else a.hex_resolutions):
                for kernel in a.kernels:
                    for bnd in a.boundaries:
                        cfg = case(arrangement, c, res, kernel, boundary_spec(bnd), re=0.01)
                        try:
                            sim, r, wall = run(cfg)
                        except pph.SimulationUnstable as e:
                            rows.append({"arrangement": arrangement, "solid_fraction": c,
                                         "resolution": res, "kernel": kernel, "boundary": bnd,
                                         "unstable": str(e).split(";")[0]})
                            print(f"{arrangement} c={c} N={res} {kernel} {bnd} UNSTABLE: {e}",
                                  flush=True)
                            continue
                        geo = sim.scene.geometry
                        if arrangement == "square":
                            k_ref = cylinders_square_sa(c) * geo.a**2
                            ref = "Sangani & Acrivos 1982"
                        else:
                            key = (c, round(geo.Ly / geo.L, 9))
                            if key not in fem_cache:
                                fem_cache[key] = fem_reference(geo, 
                                    1e-3, 1000.0, (1.0, 0.0), mesh_size=geo.L / 40).permeability
                            k_ref = fem_cache[key]
                            ref = "FEM (Taylor-Hood P2-P1)"
                        row = {"arrangement": arrangement, "solid_fraction": c, "resolution": res,
                               "kernel": kernel, "boundary": bnd, "k_sph": r.permeability,
                               "k_ref": k_ref, "reference": ref,
                               "k_error": r.permeability / k_ref - 1, "reynolds": r.reynolds,
                               "steps": r.steps, "n_fluid": r.n_fluid, "n_solid": r.n_solid,
                               "wall_s": wall, "converged": r.converged, "mode": r.mode,
                               "tolerance": TOLERANCE}
                        rows.append(row)
                        save(old, morris_rows, rows)
                        print(f"{arrangement:<9s} c={c:<4} N={res:<3d} {kernel:<13s} {bnd:<7s} "
                              f"k err {100 * row['k_error']:+.2f}%  Re {r.reynolds:.1e} "
                              f"steps {r.steps} {wall:.1f}s", flush=True)
    m, r = save(old, morris_rows, rows)
    write_report(m, r)


def _key(r):
    return tuple(r.get(k) for k in ("arrangement", "solid_fraction", "resolution", "kernel",
                                    "boundary"))


def save(old, morris_rows, rows):
    """Merge this run's rows into the earlier ones (same case key: this run wins) and write."""
    arrays = {_key(r): r for r in old["arrays"]}
    arrays.update({_key(r): r for r in rows})
    morris = {(r["kernel"], r["boundary"], r["resolution"]): r for r in old["morris_lattice"]}
    morris.update({(r["kernel"], r["boundary"], r["resolution"]): r for r in morris_rows})
    m, r = list(morris.values()), sorted(arrays.values(), key=lambda x: tuple(map(str, _key(x))))
    DATA.parent.mkdir(parents=True, exist_ok=True)
    DATA.write_text(json.dumps({"morris_lattice": m, "arrays": r}, indent=2) + "\n")
    return m, r


def write_report(morris_rows, rows):
    lines = ["# Cylinder arrays (generated by benchmarks/validate_cylinders.py)", ""]
    if morris_rows:
        lines += ["## Morris et al. (1997) lattice: square cell 0.1 m, a = 0.02 m, "
                  "F = 1.5e-7 m/s^2, nu = 1e-6 m^2/s", "",
                  "| kernel | boundary | N | k SPH (m^2) | k FEM (m^2) | k error | "
                  "velocity L2 error | Re | steps | wall s |", "|---|---|---|---|---|---|---|---|---|---|"]
        for r in morris_rows:
            if "unstable" in r:
                lines.append(f"| {r['kernel']} | {r['boundary']} | {r['resolution']} | "
                             f"{r['unstable']} | | | | | | |")
                continue
            lines.append(f"| {r['kernel']} | {r['boundary']} | {r['resolution']} | "
                         f"{r['k_sph']:.5g} | {r['k_fem']:.5g} | {100 * r['k_error']:+.2f}% | "
                         f"{100 * r['velocity_l2_error']:.2f}% | {r['reynolds']:.2e} | "
                         f"{r['steps']} | {r['wall_s']:.1f} |")
        lines.append("")
    for arrangement in ("square", "hexagonal"):
        sub = [r for r in rows if r["arrangement"] == arrangement]
        if not sub:
            continue
        ref = next((r["reference"] for r in sub if "reference" in r), "")
        lines += [f"## {arrangement} arrays: permeability error against {ref}", "",
                  "| solid fraction | kernel | boundary | " + " | ".join(
                      f"N={n}" for n in sorted({r['resolution'] for r in sub})) + " |",
                  "|---|---|---|" + "---|" * len({r['resolution'] for r in sub})]
        for c in sorted({r["solid_fraction"] for r in sub}):
            for kernel in sorted({r["kernel"] for r in sub}):
                for bnd in sorted({r["boundary"] for r in sub}):
                    cells = []
                    for n in sorted({r['resolution'] for r in sub}):
                        m = [r for r in sub if r["solid_fraction"] == c and r["kernel"] == kernel
                             and r["boundary"] == bnd and r["resolution"] == n]
                        cells.append("" if not m else "unstable" if "unstable" in m[0]
                                     else f"{100 * m[0]['k_error']:+.2f}%")
                    lines.append(f"| {c} | {kernel} | {bnd} | " + " | ".join(cells) + " |")
        lines.append("")
    loose = sorted({(r["kernel"], r["boundary"], r["resolution"], r["tolerance"]) for r in rows
                    if r.get("tolerance", 1e-5) != 1e-5})
    if loose:
        lines += ["Steady-state tolerance 1e-5 (run.tolerance) except: " + "; ".join(
            f"{k} {b} N={n}: {t:g}" for k, b, n, t in loose) + " (at 1e-5 the convergence error "
            "measured at most 0.1% against runs marched to 1e-8; 1e-4 allows about ten times "
            "that, small against these models' errors of several per cent; used to bound the "
            "run time of the 100-across grid).", ""]
    if rows:
        lines += ["## Speed against error (square arrays, mean over solid fractions)", "",
                  "| kernel | boundary | N | mean abs k error | max abs k error | "
                  "mean wall s to steady |", "|---|---|---|---|---|---|"]
        combos = sorted({(r["kernel"], r["boundary"], r["resolution"]) for r in rows
                         if r["arrangement"] == "square"})
        for kernel, bnd, n in combos:
            m = [r for r in rows if r["arrangement"] == "square" and r["kernel"] == kernel
                 and r["boundary"] == bnd and r["resolution"] == n]
            m = [r for r in m if "k_error" in r]
            if not m:
                continue
            e = [abs(r["k_error"]) for r in m]
            lines.append(f"| {kernel} | {bnd} | {n} | {100 * np.mean(e):.2f}% | "
                         f"{100 * np.max(e):.2f}% | {np.mean([r['wall_s'] for r in m]):.1f} |")
        plot_front(rows)
        lines += ["", "![speed against error](cylinders_speed_error.png)", ""]
        lines += resolution_for_one_percent(rows)
    (OUT / "cylinders.md").write_text("\n".join(lines) + "\n")


def resolution_for_one_percent(rows):
    """Per kernel and boundary model: the smallest measured resolution with |k error| <= 1% at
    every solid fraction up to 0.4 (square arrays), else an estimate from the observed order
    between the two finest resolutions, N_1% = N_f (e_f / 0.01)^(1/p)."""
    out = ["## Resolution needed for 1% (square arrays, every solid fraction up to 0.4)", "",
           "| kernel | boundary | worst |k error| per N (c <= 0.4) | N for 1% |",
           "|---|---|---|---|"]
    sq = [r for r in rows if r["arrangement"] == "square" and "k_error" in r
          and r["solid_fraction"] <= 0.4 + 1e-9]
    for kernel, bnd in sorted({(r["kernel"], r["boundary"]) for r in sq}):
        worst = {}
        for n in sorted({r["resolution"] for r in sq}):
            m = [abs(r["k_error"]) for r in sq if r["kernel"] == kernel and r["boundary"] == bnd
                 and r["resolution"] == n]
            if len(m) == len({r["solid_fraction"] for r in sq}):
                worst[n] = max(m)
        if not worst:
            continue
        ok = [n for n, e in worst.items() if e <= 0.01]
        if ok:
            need = f"{min(ok)} (measured)"
        elif len(worst) >= 2:
            (n1, e1), (n2, e2) = sorted(worst.items())[-2:]
            p = np.log(e1 / e2) / np.log(n2 / n1) if e2 < e1 else 0.0
            need = (f"about {n2 * (e2 / 0.01) ** (1 / p):.0f} (estimated, order {p:.2f})"
                    if p > 0.2 else "not reached (error does not fall with N)")
        else:
            need = "not reached"
        out.append(f"| {kernel} | {bnd} | " + ", ".join(
            f"N={n}: {100 * e:.2f}%" for n, e in sorted(worst.items())) + f" | {need} |")
    return out


def plot_front(rows):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(6, 4))
    combos = sorted({(r["kernel"], r["boundary"]) for r in rows})
    for kernel, bnd in combos:
        pts = []
        for n in sorted({r["resolution"] for r in rows}):
            m = [r for r in rows if r["arrangement"] == "square" and r["kernel"] == kernel
                 and r["boundary"] == bnd and r["resolution"] == n]
            m = [r for r in m if "k_error" in r]
            if m:
                pts.append((np.mean([r["wall_s"] for r in m]),
                            np.mean([abs(r["k_error"]) for r in m])))
        if pts:
            x, y = zip(*pts)
            ax.loglog(x, np.array(y) * 100, "o-", label=f"{kernel}, {bnd}")
    ax.set_xlabel("wall time to steady state per case (s, 2 cores)")
    ax.set_ylabel("mean |k error| (%)")
    ax.legend(fontsize=7, frameon=False)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(OUT / "cylinders_speed_error.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()

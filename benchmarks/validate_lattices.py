"""Validation: permeability of SC, BCC and FCC sphere lattices across porosity (issue #4).

For every lattice and porosity (touching and consolidated below it included) it runs a
resolution series (default 24^3, 32^3, 40^3 particles per cubic cell, Wendland C2, mirror walls,
creeping mode at Re = 0.01; a Morris-wall table beside it), extrapolates
k(N) = k_inf + A N^-p (porosph.analysis.richardson: order fitted from the three resolutions,
GCI error estimate) and compares with Zick & Homsy (1982) / Sangani & Acrivos (1982) for SC,
the Stokes solution computed here by their method for BCC/FCC (benchmarks/stokes_reference.py),
the LBM peer for consolidated packings, and Kozeny-Carman (porosph.analysis.references).

Runs go to benchmarks/results/validate_lattices.json (porosph.analysis.runstore: one file,
merged on every save, so several processes can run parts of a sweep at once); the table to
docs/validation/lattices.md with lattices.png and lattices_error.png, its numbers to
benchmarks/results/validate_lattices_summary.json.

    python benchmarks/validate_lattices.py                      # everything (about an hour)
    python benchmarks/validate_lattices.py --lattices sc --resolutions 16 24 32
    python benchmarks/validate_lattices.py --report-only        # the table from the runs on file
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

import porosph as pph
from porosph.analysis.lattice_table import summarise
from porosph.analysis.lattices import FORMAL_ORDER as ORDER
from porosph.analysis.lattices import TABLE_POROSITIES as POROSITIES
from porosph.analysis.lattices import TOUCHING_POROSITY as TOUCHING
from porosph.analysis.lattices import lattice_case as case
from porosph.analysis.lattices import lattice_key
from porosph.analysis.references import lattice_references, load_lbm_reference
from porosph.analysis.richardson import richardson
from porosph.analysis.runstore import RunStore
from porosph.analysis.references import reference_permeability
from porosph.reference import C_MAX, k_from_K

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "validation"                       # the report and its figures
DATA = Path(__file__).resolve().parent / "results"       # the runs and the summary
RUNS = DATA / "validate_lattices.json"
SUMMARY = DATA / "validate_lattices_summary.json"
LBM = Path(__file__).resolve().parent / "peers" / "results" / "lbmpy_lattices.json"
OFFSETS = DATA / "lattice_offsets.json"

# The wall model of the main table: mirror walls (the flow continued through the wall), more
# accurate and several times cheaper than Morris walls here (docs/choices.md, "Wall model on
# curved walls"); a Morris-wall table is kept beside it.
PRIMARY = "mirror"
BOUNDARY_TEXT = {"mirror": "mirror walls (the flow continued through the wall)",
                 "morris": "Morris walls"}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lattices", nargs="*", default=["sc", "bcc", "fcc"])
    ap.add_argument("--resolutions", type=int, nargs="*", default=[24, 32, 40])
    ap.add_argument("--porosities", type=float, nargs="*", default=None)
    ap.add_argument("--boundary", default=PRIMARY,
                    help="boundary model (morris: the table beside the main one; rigid: the "
                         "poster's plain rigid particles, to show the cause of its overestimates)")
    ap.add_argument("--append", action="store_true",
                    help="skip the points already on file (without it, the requested points "
                         "run again; the runs of other points on file stay)")
    ap.add_argument("--runs", type=Path, default=RUNS, help="the runs file")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--rerun", action="store_true",
                    help="run the requested points again even where a run is on file")
    ap.add_argument("--report-only", action="store_true",
                    help="write the table and plot from the runs on file, run nothing")
    ap.add_argument("--max-steps", type=int, default=100000,
                    help="cap per run; a run that reaches it is reported as not converged")
    a = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    store = RunStore(a.runs, lattice_key)
    rows = dict(store.runs) if a.append else {}        # the points not to run again
    # the separate-sphere points (the targets) first, from high porosity (fast) to touching,
    # then the consolidated ones down to pore closure (the slow, hard cases) last
    tasks = [(lat, phi) for lat in a.lattices for phi in (a.porosities or POROSITIES[lat])]
    if a.report_only:
        tasks = []
    tasks.sort(key=lambda t: (t[1] < TOUCHING[t[0]] - 1e-9, -t[1]))
    for lat, phi in tasks:
        for n in a.resolutions:
            key = (lat, round(phi, 6), n, a.boundary)
            if key in rows and "unstable" not in rows[key] and not a.rerun:
                continue
            # Hard cases (narrow throats near pore closure) can go unstable at the default
            # acoustic CFL 0.25: retry at half, then a quarter, and say so in the table.
            cfl = 0.25
            while True:
                cfg = case(lat, phi, n, boundary=a.boundary)
                cfg["time_step"] = {"cfl": cfl}
                cfg["run"]["max_steps"] = a.max_steps
                if a.threads:
                    cfg["run"]["threads"] = a.threads
                sim = pph.Simulation.from_config(cfg)
                try:
                    cpu0 = time.process_time()
                    r = sim.run(quiet=True)
                    cpu = time.process_time() - cpu0
                    break
                except pph.SimulationUnstable as e:
                    print(f"{lat} phi={phi:.4f} N={n} cfl={cfl} UNSTABLE "
                          f"{str(e).split(';')[0]}", flush=True)
                    if cfl < 0.07:
                        r = None
                        store.put({"lattice": lat, "porosity": phi, "resolution": n,
                                   "boundary": a.boundary, "cfl": cfl,
                                   "unstable": str(e).split(";")[0]})
                        store.save()
                        break
                    cfl /= 2
            if r is None:
                continue
            g = sim.scene.geometry
            row = {"lattice": lat, "porosity": phi, "resolution": n, "boundary": a.boundary,
                   "radius": g.R, "diameter": g.diameter, "overlapping": g.overlapping,
                   "k": r.permeability, "k_over_d2": r.permeability / g.diameter**2,
                   "reynolds": r.reynolds, "steps": r.steps, "n_fluid": r.n_fluid,
                   "n_solid": r.n_solid, "n_solid_culled": r.n_solid_culled,
                   "wall_model": r.wall_model,
                   "solid_pressure": sim.config["boundary"].get("pressure"),
                   "wall_s": r.wall_seconds, "cpu_s": cpu, "converged": r.converged,
                   "mode": r.mode, "step_scheme": r.step_scheme,
                   "warnings": r.warnings, "cfl": cfl}
            store.put(row)
            store.save()
            print(f"{lat} phi={phi:.4f} N={n} k/d^2={row['k_over_d2']:.5g} Re={r.reynolds:.2e} "
                  f"steps={r.steps} fluid={r.n_fluid} solid={r.n_solid} "
                  f"(culled {r.n_solid_culled}) {r.wall_seconds:.1f}s", flush=True)
    store.save()
    report(store.runs)


def lbm_reference():
    """The LBM peer's extrapolated values (benchmarks/peers/lbmpy_lattices.py)."""
    return load_lbm_reference(LBM)


# The table's resolutions (the 40^3 the finest); finer runs of single points are
# reported beside it (beyond_table)
TABLE_RESOLUTIONS = (24, 32, 40)


def report(rows):
    resolutions = sorted({r["resolution"] for r in rows.values()
                          if r.get("boundary", "morris") == PRIMARY
                          and r["resolution"] in TABLE_RESOLUTIONS})
    lbm = lbm_reference()
    table = summarise(rows, resolutions, PRIMARY, lbm)
    morris = summarise(rows, sorted({r["resolution"] for r in rows.values()
                                     if r.get("boundary", "morris") == "morris"}), "morris",
                       lbm)
    lines = ["# Sphere lattices (generated by benchmarks/validate_lattices.py)", "",
             f"Wendland C2 (h = 1.5 dx), {BOUNDARY_TEXT[PRIMARY]}, creeping mode, Re = 0.01; "
             f"resolutions "
             f"{', '.join(f'{n}^3' for n in resolutions)} particles per cubic cell. "
             "k from Darcy's law over the whole cell. Richardson: k(N) = k_inf + A N^-p "
             "through the series, error = GCI (1.25 |k_fine - k_mid| / (r^p - 1)). Cost: "
             "seconds of CPU time of the run where it recorded them (one thread, except the "
             "mirror runs of SC 0.4764-0.657 and BCC 0.15-0.45 at every N and of BCC 0.6 and "
             "FCC 0.7 at 24^3 and 32^3: two threads whose CPU times add up, run beside other "
             "jobs), else its wall time (two runs side by side on 2 cores; the FCC 0.4 and BCC "
             "touching rows at 40^3 of the Morris table include time paused for benchmarks). "
             "At the mirror points whose ghost operator the oblique continuation lines leave "
             "unchanged (every solid particle has room along its normal: SC 0.784-0.95, BCC "
             "0.75-0.95, FCC 0.85-0.95 at every N, BCC 0.6 and FCC 0.7 at 40^3) the runs used "
             "tabulated wall normals instead of the exact ones of the lattice geometry, which "
             "move k there by at most 0.02% (checked at 24^3). "
             "Solid pressure: the rows marked p_B adjoint ran with the mirror default (the "
             "extrapolated pressure with its adjoint in the continuity equation, "
             "docs/theory.md), the others with the extrapolated pressure alone; at those "
             "points the adjoint term moves k at 24^3 by 0.01-0.13%, and every point where it "
             "moves k by more than 0.15% ran with it (solid_pressure.md compares the two at "
             "24^3 for every point).",
             "",
             ] + points_table(table)
    lines += ["", "![k/d^2 against porosity](lattices.png)", ""]
    lines += beyond_table(rows)
    lines += literature_table(table)
    lines += wall_model_table(table, morris)
    lines += ["## Morris walls (all porosities)", "",
              "The same points with Morris walls (cap 6); a point without a Richardson value "
              "has runs at fewer than three resolutions.", ""]
    lines += points_table(morris, "morris") + [""]
    lines += boundary_table(rows, morris)
    lines += ["## Error against the resolution of the pores", ""]
    for name, tab in ((PRIMARY, table), ("morris", morris)):
        band = error_band(tab)
        if band:
            lines += [f"**{BOUNDARY_TEXT[name]}.** " + band[0], ""]
    lines += ["![error against R_h/dx](lattices_error.png)", ""]
    (OUT / "lattices.md").write_text("\n".join(lines) + "\n")
    DATA.mkdir(parents=True, exist_ok=True)
    SUMMARY.write_text(json.dumps(
        {"boundary": PRIMARY, "points": table, "morris": morris}, indent=2) + "\n")
    plot(table)
    plot_error(table, morris)


def placement_richardson(boundary=PRIMARY):
    """Richardson on the mean over placements of the spheres against the particle lattice
    (benchmarks/lattice_offsets.py, benchmarks/results/lattice_offsets.json), where on file:
    {(lattice, porosity): (error, error estimate, placements)} relative to the reference."""
    path = OFFSETS
    if not path.exists():
        return {}
    groups = {}
    for r in json.loads(path.read_text())["runs"]:
        if r["boundary"] == boundary:
            groups.setdefault((r["lattice"], round(r["porosity"], 6)), {}) \
                  .setdefault(r["resolution"], []).append(r["k"])
    out = {}
    for (lat, phi), byn in groups.items():
        ns = sorted(byn)
        if len(ns) < 3 or len({len(byn[n]) for n in ns[-3:]}) != 1:
            continue
        ref = reference_permeability(case(lat, phi, 16))[0]
        kinf, p, fitted, err = richardson(ns, [float(np.mean(byn[n])) for n in ns],
                                          ORDER.get(boundary, 1.0))
        out[(lat, phi)] = (kinf / ref - 1, err / ref, len(byn[ns[-1]]))
    return out


def _pressure_mark(e, boundary):
    """Mirror rows whose runs used the adjoint solid pressure (the mirror default; runs without
    a recorded solid pressure used the extrapolated one) say so."""
    sp = e.get("solid_pressure", ["extrapolated"])
    if boundary != "mirror" or sp == ["extrapolated"]:
        return ""
    return " (p_B adjoint)" if sp == ["adjoint"] else " (p_B " + " / ".join(sp) + ")"


def points_table(table, boundary=PRIMARY):
    """One row per point: k at the finest N, Richardson, references, errors, cost."""
    lines = [
             "| lattice | porosity | d/L | k/d^2 at the finest N (N^3) | Richardson k/d^2 (+- est.) | "
             "order | reference k/d^2 | source | LBM k/d^2 (+- est.) | error at the finest N | error Richardson | "
             "error Richardson, placement mean | "
             "Kozeny-Carman k/d^2 | R_h / dx at the finest N | simulated / culled particles, s per resolution |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    pm = placement_richardson(boundary)
    for e in table:
        pr = pm.get((e["lattice"], round(e["porosity"], 6)))
        errp = f"{100 * pr[0]:+.2f}% +- {100 * pr[1]:.2f}% ({pr[2]} placements)" if pr else ""
        d2 = e["diameter"] ** 2
        rich = (f"{e['k_richardson'] / d2:.5g} +- {e['richardson_error'] / d2:.2g}"
                if "k_richardson" in e else "")
        order = (f"{e['order']:.2f}" + ("" if e.get("order_fitted") else " (assumed)")
                 if "order" in e else "")
        ref = f"{e['reference'] / d2:.5g}" if e["reference"] else ""
        err = f"{100 * e['error']:+.2f}%" if "error" in e else ""
        errr = f"{100 * e['error_richardson']:+.2f}%" if "error_richardson" in e else ""
        lbm = (f"{e['lbm'] / d2:.5g} +- {100 * e['lbm_error'] / e['lbm']:.1f}%"
               if "lbm" in e else "")
        cost = "; ".join(f"{n}: {p} / {c} / {w:.0f}" + (f" (cfl {f:g})" if f != 0.25 else "")
                         for n, (p, c, w, f) in e["cost"].items())
        lines.append(f"| {e['lattice'].upper()} | {e['porosity']:.4f}"
                     f"{' (overlap)' if e['overlapping'] else ''}"
                     f"{_pressure_mark(e, boundary)} | {e['diameter'] / 1e-3:.4f} | "
                     f"{e['k_over_d2']:.5g} ({e['resolution']}^3)"
                     f"{'' if e['converged'] else ' (not converged)'} | {rich} | {order} | {ref} | "
                     f"{e.get('reference_source') or ''} | {lbm} | {err} | {errr} | {errp} | "
                     f"{e['kozeny_carman'] / d2:.4g} | {e['hydraulic_radius'] * e['resolution']:.2f} | "
                     f"{cost} |")
    return lines


def wall_model_table(table, morris):
    """The two wall models at the same points: error at the finest N, Richardson error, and
    CPU seconds of the finest run."""
    mo = {(e["lattice"], round(e["porosity"], 6)): e for e in morris}
    out = []
    for e in table:
        m = mo.get((e["lattice"], round(e["porosity"], 6)))
        if not m or "error" not in e or "error" not in m:
            continue

        def cell(x):
            err = f"{100 * x['error']:+.2f}% ({x['resolution']}^3)"
            rich = f"{100 * x['error_richardson']:+.2f}%" if "error_richardson" in x else ""
            return f"{err} | {rich} | {x['cost'][x['resolution']][2]:.0f}"
        out.append(f"| {e['lattice'].upper()} | {e['porosity']:.4f} | {cell(e)} | {cell(m)} |")
    if not out:
        return []
    return ["## Wall models: mirror against Morris", "",
            "Error against the reference at the finest resolution, of the Richardson value, "
            "and CPU seconds of the finest run, for every point run with both.",
            "", f"| lattice | porosity | {PRIMARY}: error | Richardson | s | morris: error | "
            "Richardson | s |", "|---|---|---|---|---|---|---|---|"] + out + [""]


def beyond_table(rows):
    """The points also run finer than the table's resolutions: every resolution's error and
    the Richardson value through the three finest."""
    finer = sorted({(r["lattice"], round(r["porosity"], 6)) for r in rows.values()
                    if r.get("boundary", "morris") == PRIMARY and "k" in r
                    and r["resolution"] > max(TABLE_RESOLUTIONS)})
    if not finer:
        return []
    ns_all = sorted({r["resolution"] for r in rows.values()
                     if r.get("boundary", "morris") == PRIMARY})
    out = []
    lbm = lbm_reference()
    for lat, phi in finer:
        runs = [rows[(lat, phi, n, PRIMARY)] for n in ns_all
                if (lat, phi, n, PRIMARY) in rows and "k" in rows[(lat, phi, n, PRIMARY)]]
        ref = lattice_references(lat, phi, runs[-1]["radius"], runs[-1]["diameter"],
                                 lbm)["reference"]
        if not ref:
            continue
        kinf, p, fitted, err = richardson([x["resolution"] for x in runs],
                                          [x["k"] for x in runs], ORDER[PRIMARY])
        from porosph.geometry.lattice import surface_area_in_cell
        rh = phi / surface_area_in_cell(lat, runs[-1]["radius"] / 1e-3)
        series = " / ".join(f"{100 * (x['k'] / ref - 1):+.2f}%" for x in runs)
        out.append(f"| {lat.upper()} | {phi:.4f} | "
                   f"{'/'.join(str(x['resolution']) for x in runs)} | {series} | "
                   f"{100 * (kinf / ref - 1):+.2f}% +- {100 * err / ref:.2g}% "
                   f"(order {p:.2f}{'' if fitted else ', assumed'}) | "
                   f"{rh * runs[-1]['resolution']:.2f} | {runs[-1]['steps']} | "
                   f"{runs[-1].get('cpu_s', runs[-1]['wall_s']):.0f} |")
    return ["## Beyond 40^3: the hardest points", "",
            "Points run finer than the table's resolutions (the consolidated ones nearest pore "
            "closure, whose series have not settled at 40^3). "
            "Error against the reference of the table at every resolution, and Richardson "
            "through the three finest.", "",
            "| lattice | porosity | N | error at each N | Richardson (3 finest) | "
            "R_h / dx at the finest | steps at the finest | CPU s at the finest |",
            "|---|---|---|---|---|---|---|---|"] + out + [""]


def literature_table(table):
    """Separate spheres of the lattices with a Sangani & Acrivos (1982) series (SC, BCC):
    the series against the reference used above, and the SPH values against the series."""
    from porosph.reference import SA_SERIES, spheres_sa
    out = []
    for e in table:
        lat = e["lattice"]
        if lat not in SA_SERIES or e["overlapping"] or not e.get("reference"):
            continue
        c = 1 - e["porosity"]
        a = e["diameter"] / 2
        k_sa = k_from_K(spheres_sa(lat, c), a, c)
        held = c <= SA_SERIES[lat][1] + 1e-9
        rich = (f"{100 * (e['k_richardson'] / k_sa - 1):+.2f}%" if "k_richardson" in e
                else "")
        out.append(f"| {lat.upper()} | {e['porosity']:.4f} | {k_sa / e['diameter'] ** 2:.5g}"
                   f"{'' if held else ' (truncated series)'} | "
                   f"{100 * (e['reference'] / k_sa - 1):+.2f}% | "
                   f"{100 * (e['k'] / k_sa - 1):+.2f}% ({e['resolution']}^3) | {rich} |")
    if not out:
        return []
    return ["## Against the Sangani & Acrivos series", "",
            "Sangani & Acrivos (1982), Int. J. Multiphase Flow 8, 343-360: K = sum q_s chi^s, "
            "chi = (c / c_max)^(1/3), 31 coefficients per lattice (porosph.reference.SA_SERIES; "
            "SC and BCC, as transcribed in waLBerla's test suite; the FCC coefficients could not "
            "be read here). The truncated series holds to 0.5% up to c = 0.216 (SC, against Zick "
            "& Homsy) and c = 0.45 (BCC, against the Stokes solution here); beyond, the truncated "
            "series departs from K (marked: SC by +0.9% in K at c = 0.343 and -17% at touching, "
            "BCC by -1.6% at c = 0.55 and -5.6% at touching), so the reference stays the one of "
            "the table above.", "",
            "| lattice | porosity | Sangani & Acrivos k/d^2 | reference above against it | "
            "SPH at the finest N against it | Richardson against it |",
            "|---|---|---|---|---|---|"] + out + [""]


def error_band(table, rh_min=4.0, rh_max=20.0):
    """The error of every run with a reference against R_h/dx, fitted as e = C dx / R_h over
    the runs with rh_min <= R_h/dx <= rh_max (a first-order wall error; below rh_min the pores
    are not resolved and the error grows faster; above rh_max, high porosity, the spheres
    span few particles and R_h is not the length that matters)."""
    pts = [(e["hydraulic_radius"] * n, err, e["diameter"] / 1e-3 * n) for e in table
           for n, err in e.get("errors_by_n", {}).items()]
    fit = [(1 / x, err) for x, err, _ in pts if rh_min <= x <= rh_max]
    if len(fit) < 3:
        return []
    C = sum(x * y for x, y in fit) / sum(x * x for x, _ in fit)
    spread = max(abs(y - C * x) for x, y in fit)
    worst = sorted((x, err) for x, err, _ in pts if x < rh_min)
    high = [(err, d) for x, err, d in pts if x > rh_max]
    below = (f" Below R_h/dx = {rh_min:g} the pores are not resolved"
             + (f" ({', '.join(f'{100 * err:+.0f}% at {x:.1f}' for x, err in worst[:4])})"
                if worst else "") + ".")
    if spread >= abs(C) / rh_min:
        ys = [y for _, y in fit]
        rms = math.sqrt(sum(y * y for y in ys) / len(ys))
        return [f"Every run with a reference (all resolutions), its error against the hydraulic "
                f"radius R_h (pore volume over wetted area, Carman 1937) in particle spacings. "
                f"For {rh_min:g} <= R_h/dx <= {rh_max:g} ({len(fit)} runs) the errors show no "
                f"trend with R_h: they lie between {100 * min(ys):+.1f}% and "
                f"{100 * max(ys):+.1f}% (rms {100 * rms:.1f}%), SC, BCC and FCC alike."
                + below]
    return [f"Every run with a reference (all resolutions), its error against the hydraulic "
            f"radius R_h (pore volume over wetted area, Carman 1937) in particle spacings. "
            f"SC, BCC and FCC fall on one band: for {rh_min:g} <= R_h/dx <= {rh_max:g} "
            f"({len(fit)} runs) the error is e = C dx/R_h with C = {100 * C:.1f}% (largest "
            f"deviation from the fit {100 * spread:.1f} points)"
            + (", positive: a first-order wall error, as an effective slip. " if C > 0 else
               ", negative (too much drag). ")
            + f"What sets the error at a given N^3 is how many "
            f"particles span the pores, not the lattice; 3% needs R_h/dx >= "
            f"{abs(C) / 0.03:.1f}. "
            f"Below R_h/dx = {rh_min:g} the pores are not resolved and the error grows faster "
            f"than 1/R_h"
            + (f" ({', '.join(f'{100 * err:+.0f}% at {x:.1f}' for x, err in worst[:4])})"
               if worst else "") + "."
            + (f" Above R_h/dx = {rh_max:g} (high porosity) the pores are wide but the spheres "
               f"span {min(d for _, d in high):.0f}-{max(d for _, d in high):.0f} particles, "
               f"and the error ({100 * min(e for e, _ in high):+.1f}% to "
               f"{100 * max(e for e, _ in high):+.1f}%) is not a function of R_h alone."
               if high else "")]


def plot_error(table, morris=()):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(5.5, 4))
    marks = {24: "^", 32: "s", 40: "o"}
    for tab, alpha, ms in ((morris, 0.3, 4), (table, 1.0, 5)):
        for lat, col in {"sc": "C0", "bcc": "C1", "fcc": "C2"}.items():
            for e in tab:
                if e["lattice"] != lat or "errors_by_n" not in e:
                    continue
                for n, err in sorted(e["errors_by_n"].items()):
                    ax.loglog(e["hydraulic_radius"] * n, abs(err), marks.get(n, "o"),
                              color=col, mfc=col if err > 0 else "none", ms=ms, alpha=alpha)
    for lat, col in {"sc": "C0", "bcc": "C1", "fcc": "C2"}.items():
        ax.plot([], [], "o", color=col, label=lat.upper())
    for n, m in marks.items():
        ax.plot([], [], m, color="grey", label=f"{n}^3")
    ax.axhline(0.03, color="k", lw=0.6, ls="--")
    from matplotlib.ticker import NullFormatter, ScalarFormatter
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("hydraulic radius R_h / dx")
    ax.set_ylabel("|k / k_ref - 1| (filled: SPH high)")
    ax.set_title(f"{PRIMARY} walls; faint: Morris walls", fontsize=8)
    ax.legend(fontsize=7, frameon=False)
    ax.grid(True, which="both", alpha=0.25)
    fig.tight_layout()
    fig.savefig(OUT / "lattices_error.png", dpi=130)
    plt.close(fig)


def boundary_table(rows, table):
    """Rigid solid particles (zero velocity, no extrapolation: the poster's treatment) against
    Morris walls at the same points, both against the reference."""
    ref = {(e["lattice"], round(e["porosity"], 6)): e for e in table}
    out = []
    for key, r in sorted(rows.items()):
        if key[3] == "morris" or "k" not in r:
            continue
        m = rows.get(key[:3] + ("morris",))
        e = ref.get(key[:2])
        if not m or "k" not in m or not e or not e.get("reference"):
            continue
        out.append(f"| {key[0].upper()} | {key[1]:.4f} | {key[2]}^3 | {key[3]} | "
                   f"{100 * (r['k'] / e['reference'] - 1):+.2f}% | "
                   f"{100 * (m['k'] / e['reference'] - 1):+.2f}% | {r['reynolds']:.1e} |")
    if not out:
        return []
    return ["## Where the poster overestimated: the wall model", "",
            "Same points, same resolution, same creeping Re: solid particles held at zero "
            "velocity (`boundary: rigid`, the plain treatment) against Morris walls (the "
            "default: each solid particle mirrors the fluid velocity through the wall).", "",
            "| lattice | porosity | resolution | boundary | error | error with Morris walls | Re |",
            "|---|---|---|---|---|---|---|"] + out + [""]


def plot(table):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    from porosph.reference import ZICK_HOMSY_SC, spheres_sc_sa
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    colours = {"sc": "C0", "bcc": "C1", "fcc": "C2"}
    for lat, col in colours.items():
        sub = [e for e in table if e["lattice"] == lat]
        if not sub:
            continue
        phi = np.array([e["porosity"] for e in sub])
        ax.semilogy(phi, [e["k_over_d2"] for e in sub], "o", color=col, mfc="none",
                    label=f"{lat.upper()} SPH {sub[0]['resolution']}^3")
        rs = [e for e in sub if "k_richardson" in e]
        if rs:
            ax.errorbar([e["porosity"] for e in rs],
                        [e["k_richardson"] / e["diameter"] ** 2 for e in rs],
                        yerr=[e["richardson_error"] / e["diameter"] ** 2 for e in rs],
                        fmt="s", color=col, ms=3, label=f"{lat.upper()} Richardson")
    # references as lines
    c = np.array(sorted(ZICK_HOMSY_SC))
    a = (3 * c / (4 * math.pi)) ** (1 / 3)
    ax.semilogy(1 - c, [k_from_K(ZICK_HOMSY_SC[x], r, x) / (2 * r) ** 2 for x, r in zip(c, a)],
                "-", color="C0", lw=1, label="SC Zick & Homsy 1982")
    cs = np.linspace(0.005, 0.216, 50)
    a = (3 * cs / (4 * math.pi)) ** (1 / 3)
    ax.semilogy(1 - cs, [k_from_K(spheres_sc_sa(x), r, x) / (2 * r) ** 2 for x, r in zip(cs, a)],
                ":", color="C0", lw=1, label="SC Sangani & Acrivos 1982")
    from porosph.geometry.lattice import radius_for_porosity
    from porosph.reference import SA_SERIES, spheres_sa
    cs = np.linspace(0.005, SA_SERIES["bcc"][1], 50)
    a = [radius_for_porosity("bcc", 1 - x) for x in cs]
    ax.semilogy(1 - cs, [k_from_K(spheres_sa("bcc", x), r, x) / (2 * r) ** 2
                         for x, r in zip(cs, a)],
                ":", color="C1", lw=1, label="BCC Sangani & Acrivos 1982")
    from porosph.reference import stokes_table
    for lat, col in colours.items():
        # SC: only below touching (Zick & Homsy above)
        pts = sorted((c, v["k_over_d2"]) for (la, c), v in stokes_table().items() if la == lat
                     and (lat != "sc" or c >= C_MAX["sc"] - 1e-6))
        if len(pts) >= 2:
            ax.semilogy([1 - c for c, _ in pts], [k for _, k in pts], "--", color=col, lw=1,
                        label=f"{lat.upper()} Stokes solution here"
                              + (" (consolidated)" if lat == "sc" else ""))
    lbm = lbm_reference()
    for lat, col in colours.items():
        sub = sorted((e for (la, _), e in lbm.items() if la == lat
                      and e["error_estimate"] < 0.1 * e["k_inf_over_d2"]),
                     key=lambda e: e["porosity"])
        if sub:
            ax.semilogy([e["porosity"] for e in sub], [e["k_inf_over_d2"] for e in sub],
                        "x", color=col, ms=4, label=f"{lat.upper()} LBM here (extrap., est. < 10%)")
    ph = np.linspace(0.03, 0.97, 100)
    ax.semilogy(ph, ph**3 / (180 * (1 - ph) ** 2), "k-", lw=0.8, alpha=0.6,
                label="Kozeny-Carman")
    for lat in C_MAX:
        ax.axvline(TOUCHING[lat], color=colours[lat], lw=0.5, alpha=0.4)
    ax.set_xlabel("porosity")
    ax.set_ylabel("k / d^2")
    ax.legend(fontsize=6.5, frameon=False, ncol=2)
    ax.grid(True, which="both", alpha=0.25)
    fig.tight_layout()
    fig.savefig(OUT / "lattices.png", dpi=130)
    plt.close(fig)


if __name__ == "__main__":
    main()

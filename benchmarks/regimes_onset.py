"""Onset of unsteady flow in 2D cylinder arrays, and the unsteady flow past it: the stability
test of porosph's steady states (run.stability_periods, porosph.solvers.stability).

The steady solver (eulerian mode, inexact Newton) finds the steady flow whether or not it is
stable; the FEM's Picard iteration (porosph.analysis.fem) stops converging somewhere on the
way up in Re, which need not be where the flow turns unsteady. Each point here is one porosph
run with run.stability_periods: the steady state, perturbed by
dv_y = 1e-3 U_peak sin(2 pi x / L) (it breaks the flow's mirror symmetry about the cylinders'
centre line, the symmetry the shedding mode breaks), is marched by the same equations, and
the growth rate sigma of its rms rate of change |dv/dt| decides: sigma < 0 stable, sigma > 0
unstable, and then the run marches on for run.unsteady_periods advective times d / U into the
unsteady flow and reports its time averages over the second half (k_app of the mean
superficial velocity, its fluctuation, the dominant frequency of the transverse superficial
velocity and the Strouhal number f d / U).

The critical Re is where sigma d / U crosses zero (linear interpolation between the two
bracketing points). Since the eulerian mode's central advection is measured within 1% of the
FEM only up to a cell Reynolds number u_max h / nu of about 13.5 (docs/choices.md), each row
gives the steady state's cell Reynolds number, and the onset is measured at two resolutions:
an instability that moves with the resolution is the discretisation's, not the flow's.
The test runs here whatever the steady state's cell Reynolds number (run.eulerian_cell_reynolds
raised to 30; porosph skips the test above 8 by default, for the reason this script measures).
Cell 1 mm, water, Wendland C2 at h = 1.5 dx, mirror walls.

    python benchmarks/regimes_onset.py [--arrays square_0.2 hexagonal_0.2] [--resolution 100]
        [--re 80 150 250] [--periods 30] [--unsteady-periods 80]
    python benchmarks/regimes_onset.py --report      # only docs/validation/regimes_onset.md
    python benchmarks/regimes_onset.py --fem-check   # each steady state's k against the FEM
    python benchmarks/regimes_onset.py --steady-again   # each steady state by today's solver
    python benchmarks/regimes_onset.py --again ...   # the asked points measured again

Writes benchmarks/results/regimes_onset.json after each point and prints one line per point.
--fem-check solves the steady Navier-Stokes flow of each measured point's cell at its force
by the FEM (porosph.analysis.fem, Newton's method continued in the force, the mesh of
validate_regimes) and writes benchmarks/results/regimes_onset_fem.json: the steady state's
k_app against the FEM's over the whole steady branch, up to the onset and past it.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from porosph.plugins import get_manager
from porosph.solvers.callbacks import SimulationUnstable

sys.path.insert(0, str(Path(__file__).resolve().parent))
from validate_regimes import ARRAYS, FLUID, config  # noqa: E402  (the same cases)

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "benchmarks" / "results" / "regimes_onset.json"
FEM_DATA = ROOT / "benchmarks" / "results" / "regimes_onset_fem.json"
STEADY_DATA = ROOT / "benchmarks" / "results" / "regimes_onset_steady.json"
DOC = ROOT / "docs" / "validation" / "regimes_onset.md"
CELL_RE_CAP = 30.0
HISTORY_RECORDS = 3000
AGAIN_TOLERANCE = 1e-5    # run.tolerance of --steady-again
# each point runs in a folder of its own here (its checkpoints: a killed measurement resumes)
WORK = Path(__file__).resolve().parent / "work" / "regimes_onset"


def point_config(arrangement, fraction, n, re, periods, unsteady_periods, threads=2):
    """validate_regimes' case with the stability test."""
    cfg = config(arrangement, fraction, n, re, threads)
    # the test runs above the product's cell-Reynolds limit too (run.eulerian_cell_reynolds
    # skips it there by default): this script measures where the march itself goes unstable
    cfg["run"].update(steady_max_iterations=8000, stability_periods=periods,
                      unsteady_periods=unsteady_periods, eulerian_cell_reynolds=CELL_RE_CAP)
    return cfg


def point(arrangement, fraction, n, re, periods, unsteady_periods, threads=2, work=None):
    """One stability test; ``work``: the folder it runs in (checkpointed, resumed from there
    when run again), None for none."""
    import porosph as pph
    from porosph.plan import resolved_reynolds_for
    cfg = point_config(arrangement, fraction, n, re, periods, unsteady_periods, threads)
    sim = pph.Simulation.from_config(cfg)
    limit = resolved_reynolds_for(sim.config, sim.scene, get_manager())
    row = {"array": f"{arrangement}_{fraction}", "resolution": n, "target_reynolds": re,
           "resolved_reynolds": float(limit), "periods": periods,
           "unsteady_periods": unsteady_periods,
           "reynolds_definition": sim.scene.geometry.flow_scales().definition,
           "nu": FLUID["dynamic_viscosity"] / FLUID["density"]}
    t0 = time.perf_counter()
    try:
        r = sim.run(work, resume=work is not None, quiet=True)
    except SimulationUnstable as e:             # recorded with its diagnosis
        row.update(failed=str(e)[:1200], wall_s=time.perf_counter() - t0)
        s = getattr(e, "stability", None)       # the test's record, when the test ran
        if s is not None:
            row.update(stability=s, reynolds=s["steady_reynolds"],
                       resolved=bool(s["steady_reynolds"] <= limit))
        return row
    s = r.stability or {}
    if s.get("march_failed"):                   # unstable, and its flow could not be marched
        row["failed"] = (f"the steady state is unstable (sigma l/U = "
                         f"{s['growth_rate_advective']:+.3g}); the march into the flow it "
                         f"leads to failed: {s['march_failed']}")[:1200]
    row.update(reynolds=float(r.reynolds), k_app=float(r.permeability),
               steady_converged=bool((r.steady or {}).get("converged")),
               steady_iterations=(r.steady or {}).get("iterations"),
               stability=s, unsteady=r.unsteady, converged=bool(r.converged),
               steps=int(r.steps), wall_s=time.perf_counter() - t0,
               resolved=bool(r.reynolds <= limit))
    if s.get("tested") and not s.get("stable") and not s.get("march_failed") and r.history:
        # the march past an unstable state (the test's records, then the march on), at most
        # HISTORY_RECORDS of them: the figure of the report and a later reanalysis
        h = r.history[::max(1, -(-len(r.history) // HISTORY_RECORDS))]
        row["history"] = {"t": [x["time"] for x in h], "U": [x["U"] for x in h],
                          "U_vector": [x.get("U_vector") for x in h]}
    return row


def measure(arrays, n, reynolds, periods, unsteady_periods, threads=2, again=False,
            work=WORK):
    from porosph.io import atomic_write_text
    data = json.loads(DATA.read_text()) if DATA.exists() else {"rows": []}
    data["rows"] = [r for r in data["rows"] if "stability" in r or "failed" in r]
    # a point is done unless it is unstable and was marched past for fewer advective times
    # than asked now: then it is measured again and replaces its row
    def done(r):
        s = r.get("stability") or {}
        return s.get("stable") is not False or r.get("unsteady_periods", 0) >= unsteady_periods
    key = lambda r: (r["array"], r["resolution"], r["target_reynolds"])
    done = set() if again else {key(r) for r in data["rows"] if done(r)}
    print(f"{'array':<14s} {'N':>4s} {'Re':>7s} {'cell Re':>7s} {'sigma d/U':>10s} "
          f"{'St':>7s} {'k_app/k_steady':>14s} {'s':>6s}", flush=True)
    for name in arrays:
        arr, frac = ARRAYS[name]
        for re in reynolds:
            if (name, n, re) in done:
                continue
            wdir = None if work is None else Path(work) / f"{name}_{n}_{re:g}"
            row = point(arr, frac, n, re, periods, unsteady_periods, threads, wdir)
            data["rows"] = [r for r in data["rows"] if key(r) != key(row)] + [row]
            data["rows"].sort(key=lambda r: (r["array"], r["resolution"], r["target_reynolds"]))
            atomic_write_text(DATA, json.dumps(data, indent=1) + "\n")
            if "failed" in row:
                print(f"{name:<14s} {n:>4d} {re:>7.3g} failed: {row['failed'][:160]}",
                      flush=True)
                continue
            s, u = row["stability"], row["unsteady"]
            print(f"{name:<14s} {n:>4d} {row['reynolds']:>7.3g} "
                  f"{s['steady_cell_reynolds']:>7.3g} {s['growth_rate_advective']:>+10.4f} "
                  f"{(u or {}).get('strouhal', float('nan')):>7.3f} "
                  f"{row['k_app'] / s['steady_permeability']:>14.4f} {row['wall_s']:>6.0f}",
                  flush=True)


# The cell Reynolds number u_max h / nu from which the eulerian march's own instability (the
# central advection's) sets in, as these tests measured it: square_0.2 at 50 across unstable at
# Re 62 (cell Re 10.1) where at 100 and 150 across it is stable at Re 91 and 114; square_0.4 at
# 150 across growing at sigma d/U +1.56 at Re 136 (cell Re 9.24) where the FEM's is about +0.1,
# at 100 across at +3.9 (12.2); every test below 8.9 agrees with the finer resolutions and the
# FEM. A bracket whose unstable side is at or above it does not bracket the flow's onset.
DISCRETISATION_CELL_RE = 9.0


def _sigma(r):
    return r["stability"]["growth_rate_advective"]


def critical(rows):
    """(Re, lo, hi): the last stable and the first unstable tested row by Re, and the Re
    where sigma d / U crosses zero between them (linear in Re) where their sigmas bracket
    zero, else None."""
    rows = sorted(rows, key=lambda r: r["reynolds"])
    for a, b in zip(rows, rows[1:]):
        if a["stability"]["stable"] and not b["stability"]["stable"]:
            sa, sb = _sigma(a), _sigma(b)
            rc = (a["reynolds"] + (b["reynolds"] - a["reynolds"]) * (-sa) / (sb - sa)
                  if sa < 0 <= sb else None)
            return rc, a, b
    return None, None, None


def _discretisations(cell_re):
    """Whether an unstable test at this steady-state cell Reynolds number may show the
    discretisation's instability, not the flow's."""
    return cell_re >= DISCRETISATION_CELL_RE


def _bracket(sub):
    """(Re interval, cell-Re interval) between the last stable and the first unstable tested
    point, or None."""
    _, lo, hi = critical(sub)
    if lo is None:
        return None
    return ((lo["reynolds"], hi["reynolds"]),
            (lo["stability"]["steady_cell_reynolds"], hi["stability"]["steady_cell_reynolds"]))


def _across_resolutions(groups):
    """Where the same array was tested at several resolutions: does the onset stay at one
    Re (the flow's) or at one cell Reynolds number (the discretisation's)?"""
    out = []
    arrays = sorted({a for a, _ in groups})
    for a in arrays:
        res = sorted(n for b, n in groups if b == a)
        if len(res) < 2:
            continue
        out += ["", f"### {a} across resolutions", ""]
        br = {}
        for n in res:
            sub = groups[(a, n)]
            b = _bracket(sub)
            stable = [x for x in sub if x["stability"]["stable"]]
            if b:
                br[n] = b
                out.append(f"- {n} across: stable at Re {b[0][0]:.3g}, unstable at "
                           f"{b[0][1]:.3g}; cell Reynolds numbers {b[1][0]:.3g} and "
                           f"{b[1][1]:.3g}" + (" (the unstable side at or above "
                                               f"{DISCRETISATION_CELL_RE:g})."
                                               if _discretisations(b[1][1]) else "."))
            elif stable:
                top = max(stable, key=lambda x: x["reynolds"])
                out.append(f"- {n} across: stable up to Re {top['reynolds']:.3g} (cell "
                           f"Reynolds number {top['stability']['steady_cell_reynolds']:.3g}), "
                           "the highest tested.")
        ns = sorted(br)
        for n1, n2 in zip(ns, ns[1:]):
            (a1, b1), (c1, d1) = br[n1]
            (a2, b2), (c2, d2) = br[n2]
            lo_re, hi_re = max(a1, a2), min(b1, b2)
            lo_c, hi_c = max(c1, c2), min(d1, d2)
            head = f"- {n1} and {n2} across: "
            if lo_re < hi_re:
                out.append(head + f"the brackets overlap in Re ({lo_re:.3g} to {hi_re:.3g}): "
                           "an onset consistent between the two resolutions.")
            elif lo_c < hi_c:
                out.append(head + "the brackets overlap in cell Reynolds number "
                           f"({lo_c:.3g} to {hi_c:.3g}), not in Re: the instability moves with "
                           "the resolution at a fixed cell Reynolds number, the "
                           "discretisation's.")
            else:
                out.append(head + "the brackets overlap neither in Re nor in cell Reynolds "
                           "number: the onset moves with the resolution, to higher Re as it "
                           "refines; the coarser one's is the discretisation's (the finer "
                           "one's flow is stable there).")
    return out


def _fem_onset(groups):
    """The FEM's linear stability analysis (benchmarks/fem_onset.py) beside porosph's
    brackets: the markdown lines."""
    path = ROOT / "benchmarks" / "results" / "fem_onset.json"
    if not path.exists():
        return []
    fem = json.loads(path.read_text())["rows"]
    out = ["", "## Against the FEM's linear stability analysis", "",
           "benchmarks/fem_onset.py: the steady Navier-Stokes flow of the same cell by "
           "Taylor-Hood FEM (Newton's method, continued in the force), and the eigenvalues of "
           "its linearisation by shift-and-invert Arnoldi; the onset Re_c is where the "
           "largest growth rate crosses zero, St_c = f d / U the frequency of the mode that "
           "crosses there. porosph: the bracket of its stability tests at each resolution "
           "(the last stable and the first unstable Re) and the interpolated zero; in "
           "parentheses, with its cell Reynolds number, an unstable side at or above "
           f"{DISCRETISATION_CELL_RE:g}, which does not bracket the flow's onset (above).", "",
           "| array | FEM mesh | unknowns | FEM Re_c | FEM St_c | FEM wall s | porosph "
           "(N across: stable / unstable Re, interpolated onset) |",
           "|---|---|---|---|---|---|---|"]
    for f in sorted(fem, key=lambda r: (r["array"], r["mesh_div"])):
        o = f.get("onset")
        ours = []
        for (a, n), sub in sorted(groups.items()):
            if a != f["array"]:
                continue
            rc, lo, hi = critical(sub)
            if lo is not None and _discretisations(hi["stability"]["steady_cell_reynolds"]):
                ours.append(f"{n}: {lo['reynolds']:.3g} / ({hi['reynolds']:.3g}, cell Re "
                            f"{hi['stability']['steady_cell_reynolds']:.3g})")
            elif lo is not None:
                ours.append(f"{n}: {lo['reynolds']:.3g} / {hi['reynolds']:.3g}"
                            + (f", {rc:.3g}" if rc else ""))
        top = max(p["reynolds"] for p in f["points"]) if f["points"] else float("nan")
        out.append(f"| {f['array']} | {f['mesh']} | {f['n_dofs']:,} | "
                   + (f"{o['reynolds']:.4g} | {o['strouhal']:.3g}" if o else
                      f"stable up to {top:.3g} | -")
                   + f" | {f.get('wall_s', float('nan')):.0f} | {'; '.join(ours) or '-'} |")
    return out + [""]


def _figure(rows):
    """docs/validation/regimes_onset.png: the march past each unstable state whose history
    was kept: U / U(steady state) and the transverse superficial velocity / U(steady state)
    against t U / d from the perturbation on; the markdown lines that show it."""
    if not rows:
        return []
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 1, figsize=(7.5, 5.5), sharex=True)
    for r in sorted(rows, key=lambda r: (r["array"], r["resolution"], r["reynolds"])):
        h, s = r["history"], r["stability"]
        t = np.asarray(h["t"]) / s["advective_time"]
        U0 = float(h["U"][0])
        V = np.array([v[1] if v else np.nan for v in h["U_vector"]], float)
        lab = f"{r['array']}, {r['resolution']} across, Re {r['reynolds']:.3g}"
        ax[0].plot(t, np.asarray(h["U"]) / U0, lw=0.8, label=lab)
        ax[1].plot(t, V / U0, lw=0.8, label=lab)
        t_test = s["simulated_time"] / s["advective_time"]
        for a in ax:
            a.axvline(t_test, color="0.6", lw=0.6, ls=":")
    ax[0].set_ylabel("U / U(steady state)")
    ax[1].set_ylabel("V / U(steady state)")
    ax[1].set_xlabel("t U / d (from the perturbed steady state; dotted: the test's end)")
    ax[0].legend(fontsize=7)
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(DOC.with_suffix(".png"), dpi=130)
    plt.close(fig)
    return ["", "## The march past the unstable steady states", "",
            "U: the superficial velocity along the force, V across it (the shedding mode's "
            "lift-like part), both over the steady state's U.", "",
            f"![the march past unstable steady states]({DOC.with_suffix('.png').name})", ""]


def report():
    from porosph.io import atomic_write_text
    data = json.loads(DATA.read_text())
    rows = data["rows"]
    fem = {}
    cyl = ROOT / "benchmarks" / "results" / "validate_regimes_cylinders.json"
    if cyl.exists():
        for r in json.loads(cyl.read_text())["rows"]:
            fem.setdefault((r["array"], r["resolution"]), []).append(r)
    ok = [r for r in rows if "failed" not in r]
    tested = [r for r in rows if (r.get("stability") or {}).get("tested", "stability" in r)]
    ups = sorted({r.get("unsteady_periods", 80.0) for r in tested})
    definition = (ok or rows)[0]["reynolds_definition"]
    md = ["# Onset of unsteady flow in cylinder arrays, and the flow past it", "",
          "Generated by `python benchmarks/regimes_onset.py --report` from "
          "benchmarks/results/regimes_onset.json (the command without `--report` measures it).",
          "", "Each point is one porosph run with the stability test of its steady state "
          "(run.stability_periods 30, porosph.solvers.stability, docs/steady_solver.md): the "
          "eulerian steady state (steady solver, run.tolerance 1e-6) perturbed by dv_y = 1e-3 "
          "U_peak sin(2 pi x / L), which breaks its mirror symmetry about the cylinders' "
          "centre line, marched by the same equations; sigma is the growth rate of the "
          "velocity's rms rate of change |dv/dt| (least squares on its logarithm over the "
          "second half of the records above 1e-4 of its largest value), in units of the "
          "advective time d / U. The march stops once the rate has decayed below 1e-4 of its "
          "largest value or the deviation from the steady state has grown tenfold while the "
          "rate grows. An unstable state is marched on for run.unsteady_periods ("
          + " or ".join(f"{v:g}" for v in ups) + ") advective times; the "
          "unsteady flow's k_app is that of the mean superficial velocity over the second "
          "half, its fluctuation the rms of U about its trend over the mean, St = f d / <U> "
          "with f the dominant frequency of the transverse superficial velocity. The cell "
          "Reynolds number u_max h / nu is the steady state's (the eulerian mode's central "
          "advection is measured within 1% of the FEM up to 13.5, docs/choices.md). Its "
          "stability is another matter: from a cell Reynolds number of about "
          f"{DISCRETISATION_CELL_RE:g} the march turns unstable where a finer resolution "
          "and the FEM are stable (square_0.2 at 50 across, Re 62; square_0.4 at 150 across, "
          "Re 136, growing 15 times faster than the FEM's mode), so a test unstable there "
          "does not bracket the flow's onset, and the report says so. "
          f"{definition}. Cell 1 mm, water, Wendland C2 at h = 1.5 dx, mirror walls.", "",
          "The steady state's k_app is checked against the FEM's steady Navier-Stokes "
          "solution at the same force on the same cell (--fem-check, "
          "benchmarks/results/regimes_onset_fem.json: Taylor-Hood P2-P1, mesh L/30, L/90 at "
          "the cylinders, Newton's method continued in the force), stable or not: the state "
          "the test ran from, and the state today's steady solver finds at the same force "
          "(--steady-again, benchmarks/results/regimes_onset_steady.json, run.tolerance "
          f"{AGAIN_TOLERANCE:g}, with its wall time in s on 2 threads). The steady solver's Newton steps take the Oseen preconditioner "
          "(docs/steady_solver.md); states solved before it stopped up to 1.5% off where "
          "its linear solves stalled.", "",
          "| array | N across | Re | cell Re | steady k_app / k_FEM - 1: test's state; "
          "solved again (s) | sigma d/U | "
          "deviation end / start | test "
          "(steps) | the flow past an unstable state: k_app / k_app(steady state), "
          "fluctuation, St, kind | wall s |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    femk = json.loads(FEM_DATA.read_text())["rows"] if FEM_DATA.exists() else {}
    again = json.loads(STEADY_DATA.read_text())["rows"] if STEADY_DATA.exists() else {}
    for r in sorted(tested, key=lambda r: (r["array"], r["resolution"], r["reynolds"])):
        s, u = r["stability"], r.get("unsteady")
        re = f"{r['reynolds']:.3g}" + ("" if r["resolved"] else " (above the resolution "
                                       f"limit {r['resolved_reynolds']:.3g})")
        verdict = ("stable" if s["stable"] else "unstable") + f", {s['stopped']} " \
            f"({s['steps']})"
        if "failed" in r:
            flow = "the march into it failed (below)"
        elif u:
            flow = (f"{r['k_app'] / s['steady_permeability']:.4f}, {u['fluctuation']:.3g}, "
                    f"{u['strouhal']:.3g}, {u['kind']}")
        elif not s["stable"]:
            flow = ("settled to another steady state" if r["converged"] else
                    f"neither settled nor periodic or chaotic after "
                    f"{r.get('unsteady_periods', s.get('unsteady_periods')):g} advective "
                    f"times (k_app / k_app(steady state) of the last state "
                    f"{r['k_app'] / s['steady_permeability']:.4f})")
        else:
            flow = ""
        grow = s["deviation_end"] / s["deviation_start"] if s.get("deviation_start") else \
            float("nan")
        fk = femk.get(_fem_key(r))
        ek = (f"{100 * (s['steady_permeability'] / fk['k_fem'] - 1):+.2f}%"
              if fk and s.get("steady_permeability") else "")
        sa = again.get(_fem_key(r))
        if fk and sa:
            ek += (f"; {100 * (sa['k_app'] / fk['k_fem'] - 1):+.2f}% ({sa['wall_s']:.0f})"
                   + ("" if sa["converged"] else ", not converged"))
        md.append(f"| {r['array']} | {r['resolution']} | {re} | "
                  f"{s['steady_cell_reynolds']:.3g} | {ek} | {_sigma(r):+.3f} | {grow:.3g} | "
                  f"{verdict} | {flow} | {r['wall_s']:.0f} |")
    md.append("")
    drift = [r for r in tested if r["stability"]["stable"]
             and r["stability"]["deviation_end"] > r["stability"]["deviation_start"]]
    for r in drift:
        s = r["stability"]
        md.append(f"- {r['array']} at {r['resolution']} across, Re {r['reynolds']:.3g}: "
                  f"stable by its rate of change (sigma d/U {_sigma(r):+.3f}), but the "
                  f"deviation from the solver's state grew "
                  f"{s['deviation_end'] / s['deviation_start']:.2g}-fold, to "
                  f"{s['deviation_end']:.2g} m/s: the march drifts to a state near, not on, "
                  "the solver's (one that k, on which the solver stops, does not see at "
                  "first order, such as an antisymmetric one), or a mode grows slowly behind "
                  "the decaying rate; the test does not tell them apart.")
    for r in rows:
        if "failed" in r:
            re = f"Re {r['reynolds']:.3g}" if "reynolds" in r else \
                f"target Re {r['target_reynolds']:g}"
            md.append(f"- {r['array']} at {r['resolution']} across, {re} (resolution limit "
                      f"{r['resolved_reynolds']:.3g}): {r['failed'][:700]}")
    fem_onset = {}                    # the finest mesh's onset per array (fem_onset.py)
    lin = ROOT / "benchmarks" / "results" / "fem_onset.json"
    if lin.exists():
        for f in sorted(json.loads(lin.read_text())["rows"], key=lambda f: f["mesh_div"]):
            if f.get("onset"):
                fem_onset[f["array"]] = f
    groups = {}
    for r in tested:
        groups.setdefault((r["array"], r["resolution"]), []).append(r)
    for (a, n), sub in sorted(groups.items()):
        rc, lo, hi = critical(sub)
        f = fem.get((a, n), [])
        fem_fail = sorted(x["reynolds"] for x in f if not x["fem_converged"])
        fem_ok = sorted(x["reynolds"] for x in f if x["fem_converged"])
        line = f"- {a} at {n} across: "
        if lo is None:
            st = all(x["stability"]["stable"] for x in sub)
            line += ("the steady state is stable at every Re measured (up to "
                     f"{max(x['reynolds'] for x in sub):.3g}, cell Reynolds number "
                     f"{max(x['stability']['steady_cell_reynolds'] for x in sub):.3g})" if st
                     else "unstable at every Re measured (from "
                     f"{min(x['reynolds'] for x in sub):.3g}, cell Reynolds number "
                     f"{min(x['stability']['steady_cell_reynolds'] for x in sub):.3g}"
                     + (f", at or above {DISCRETISATION_CELL_RE:g}: the discretisation's "
                        "instability can account for it)"
                        if all(_discretisations(x["stability"]["steady_cell_reynolds"])
                               for x in sub) else ")"))
        else:
            cl, ch = (lo["stability"]["steady_cell_reynolds"],
                      hi["stability"]["steady_cell_reynolds"])
            if _discretisations(ch):
                line += (f"stable at Re {lo['reynolds']:.3g} (cell Reynolds number {cl:.3g}); "
                         f"the next test, unstable at Re {hi['reynolds']:.3g}, has a cell "
                         f"Reynolds number of {ch:.3g}, at or above "
                         f"{DISCRETISATION_CELL_RE:g}, where the central advection's own "
                         "instability can set in: it may be the discretisation's, so the "
                         f"tests bound the flow's onset from below only, above Re "
                         f"{lo['reynolds']:.3g} at this resolution")
            elif rc is not None:
                cre = cl + (ch - cl) * (rc - lo["reynolds"]) / (hi["reynolds"] - lo["reynolds"])
                line += (f"unstable from Re {rc:.3g} (sigma crosses zero between Re "
                         f"{lo['reynolds']:.3g} and {hi['reynolds']:.3g}; cell Reynolds number "
                         f"there {cre:.3g})")
            else:
                line += (f"stable at Re {lo['reynolds']:.3g} (cell Reynolds number {cl:.3g}), "
                         f"unstable at Re {hi['reynolds']:.3g} ({ch:.3g})")
        lin = fem_onset.get(a)
        if lin:
            line += (f"; the FEM's steady flow (Newton) turns unstable at Re "
                     f"{lin['onset']['reynolds']:.4g} ({lin['mesh']}, below)")
        if fem_fail:
            line += (f"; its Picard iteration converged up to Re {max(fem_ok):.3g} and "
                     f"failed at Re {fem_fail[0]:.3g}" if lin else
                     f"; the FEM's Picard iteration converged up to Re {max(fem_ok):.3g} and "
                     f"failed at Re {fem_fail[0]:.3g}")
        md.append(line + ".")
    md += _across_resolutions(groups)
    md += _fem_onset(groups)
    md += _figure([r for r in rows if r.get("history")])
    atomic_write_text(DOC, "\n".join(md) + "\n")
    print(f"wrote {DOC}")


def _fem_key(r):
    return f"{r['array']}/{r['resolution']}/{r['target_reynolds']:g}"


def fem_check():
    """The FEM's steady k_app at the force of every measured point (on the cell porosph
    fits at its resolution), to regimes_onset_fem.json; points already checked are kept."""
    import porosph as pph
    from porosph.analysis.fem import fem_reference
    from porosph.io import atomic_write_text
    from validate_regimes import MESH
    rows = json.loads(DATA.read_text())["rows"]
    out = json.loads(FEM_DATA.read_text()) if FEM_DATA.exists() else {"rows": {}}
    for r in rows:
        if _fem_key(r) in out["rows"]:
            continue
        arr, frac = ARRAYS[r["array"]]
        sim = pph.Simulation.from_config(point_config(
            arr, frac, r["resolution"], r["target_reynolds"], 30.0, 40.0), dry_run=True)
        geo, force = sim.scene.geometry, float(sim.fluid.force_magnitude)
        t = time.perf_counter()
        # Newton directly: past Re 40 Picard's iteration does not converge here
        fem = fem_reference(geo, FLUID["dynamic_viscosity"], FLUID["density"], (force, 0.0),
                            mesh_size=MESH, inertia=True, picard=False)
        k_fem = float(fem.permeability)
        out["rows"][_fem_key(r)] = {"force": force, "k_fem": k_fem, "method": fem.method,
                                    "n_unknowns": fem.n_unknowns,
                                    "reynolds_fem": fem.superficial_velocity
                                    * geo.flow_scales().length / r["nu"],
                                    "wall_s": time.perf_counter() - t}
        s = r.get("stability") or {}
        k = s.get("steady_permeability")
        e = f"{100 * (k / k_fem - 1):+.3f}%" if k else "-"
        print(f"{_fem_key(r):<24s} FEM Re {out['rows'][_fem_key(r)]['reynolds_fem']:.4g} "
              f"({fem.method}): steady k / k_FEM - 1 = {e}", flush=True)
        out["mesh"] = "L/30 (L/90 at the cylinders)"
        atomic_write_text(FEM_DATA, json.dumps(out, indent=1) + "\n")


def steady_again(threads=2):
    """Each measured point's steady state solved again by today's steady solver (no
    stability test), to regimes_onset_steady.json (points already there are kept): the
    k_app, Re and the solve's record, so
    that the report compares both states with the FEM where the rows' tests ran from an
    earlier solver's state."""
    import porosph as pph
    from porosph.io import atomic_write_text
    rows = json.loads(DATA.read_text())["rows"]
    out = json.loads(STEADY_DATA.read_text()) if STEADY_DATA.exists() else {"rows": {}}
    for r in rows:
        if _fem_key(r) in out["rows"]:             # solved already (delete the file to redo)
            continue
        arr, frac = ARRAYS[r["array"]]
        cfg = point_config(arr, frac, r["resolution"], r["target_reynolds"], 0.0, 1.0, threads)
        # k to 1e-5 (the comparison is at 1e-3): near the onset the linear solves stall on
        # the wake's weakly damped modes and the residual acceleration's bound on k's error
        # stays a few 1e-6 (docs/steady_solver.md)
        cfg["run"]["tolerance"] = AGAIN_TOLERANCE
        t = time.perf_counter()
        res = pph.Simulation.from_config(cfg).run(quiet=True)
        st = res.steady or {}
        out["rows"][_fem_key(r)] = {
            "tolerance": AGAIN_TOLERANCE, "threads": threads,
            "k_app": float(res.permeability), "reynolds": float(res.reynolds),
            "converged": bool(res.converged), "iterations": st.get("iterations"),
            "newton_steps": st.get("newton_steps"),
            "momentum_residual": st.get("momentum_residual"),
            "wall_s": time.perf_counter() - t}
        o = out["rows"][_fem_key(r)]
        print(f"{_fem_key(r):<24s} Re {o['reynolds']:.4g} k {o['k_app']:.6g} "
              f"({o['iterations']} iterations, {o['newton_steps']} Newton steps, "
              f"{o['wall_s']:.0f} s)", flush=True)
        atomic_write_text(STEADY_DATA, json.dumps(out, indent=1) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arrays", nargs="+", default=["square_0.2", "hexagonal_0.2"],
                    choices=list(ARRAYS))
    ap.add_argument("--resolution", type=int, default=100)
    ap.add_argument("--re", nargs="+", type=float, default=[80.0, 150.0, 250.0])
    ap.add_argument("--periods", type=float, default=30.0,
                    help="run.stability_periods: the test's march in advective times d / U")
    ap.add_argument("--unsteady-periods", type=float, default=80.0,
                    help="run.unsteady_periods: the march past an unstable steady state")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--work", default=str(WORK),
                    help="the folder each point runs in, checkpointed; run again, a killed "
                         "point resumes from its checkpoint ('' for none)")
    ap.add_argument("--report", action="store_true")
    ap.add_argument("--fem-check", action="store_true",
                    help="each measured steady state's k against the FEM's at its force")
    ap.add_argument("--steady-again", action="store_true",
                    help="each measured point's steady state solved again (no test)")
    ap.add_argument("--again", action="store_true",
                    help="measure the asked points again even where they are done")
    a = ap.parse_args(argv)
    if a.fem_check:
        fem_check()
    elif a.steady_again:
        steady_again(a.threads)
    elif not a.report:
        measure(a.arrays, a.resolution, a.re, a.periods, a.unsteady_periods, a.threads,
                a.again, a.work or None)
    report()
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Study reports: plots named in a study's ``report`` section and a Markdown summary."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from porosph.schema import ConfigError


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _finish(fig, ax, out, spec, default, legend=True):
    """Common end of every plot: legend, grid, layout, save as spec['file'] or default."""
    plt = _plt()
    if legend:
        ax.legend(fontsize=8, frameon=False)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    p = out / spec.get("file", default)
    from porosph.io import atomic_savefig
    try:
        atomic_savefig(fig, p, dpi=130)
    finally:
        plt.close(fig)
    return p


def _f(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def write_all(study, rows, out: Path) -> list[Path]:
    outputs = [summary_markdown(study, rows, out)]
    for i, spec in enumerate(study.spec["report"]):
        kind = spec.get("type")
        fn = PLOTS.get(kind)
        if fn is None:
            raise ConfigError(f"{study.src or 'study'}: report[{i}].type = {kind!r}: allowed: "
                              + ", ".join(PLOTS))
        try:
            outputs.append(fn(study, rows, out, spec))
        except ImportError:
            print("porosph: plots need matplotlib: pip install 'porosph[viz]'")
    return outputs


def summary_markdown(study, rows, out):
    swept = list(study.cases[0].values) if study.cases else []
    lines = [f"# Study {study.spec['name']}", "",
             "k from Darcy's law for force-driven flow, k = mu U / (rho0 |f|), U the superficial "
             "velocity (mean over the whole cell).", "",
             "| case | " + " | ".join(swept) + " | porosity | k (m^2) | k normalised | Re | "
             "reference | error | steps | wall s |",
             "|---|" + "---|" * len(swept) + "---|---|---|---|---|---|---|---|"]
    for r in rows:
        err = _f(r.get("error"))
        lines.append(f"| {r['case']} | " + " | ".join(str(r.get(k, "")) for k in swept)
                     + f" | {_f(r['porosity']):.4f} | {_f(r['permeability']):.4g} | "
                     f"{_f(r['k_normalised']):.4g} {r['k_normalised_by']} | "
                     f"{_f(r['reynolds']):.2g} | {r.get('reference', '')} | "
                     + (f"{100 * err:+.2f}%" if not math.isnan(err) else "") + f" | {r['steps']} | "
                     f"{_f(r['wall_seconds']):.1f} |")
    total = sum(_f(r["wall_seconds"]) for r in rows)
    lines += ["", f"{len(rows)} cases, {total:.0f} s of case wall time in all."]
    p = out / "results.md"
    from porosph.io import atomic_write_text
    atomic_write_text(p, "\n".join(lines) + "\n")
    return p


def permeability_vs_porosity(study, rows, out, spec):
    """k / d^2 against porosity per group (log scale), with Zick & Homsy (SC), the Sangani &
    Acrivos SC series, porosph's Stokes solution for BCC and FCC and Kozeny-Carman as
    reference lines: the seed poster's plot."""
    from porosph.reference import ZICK_HOMSY_SC, kozeny_carman, spheres_sc_sa
    plt = _plt()
    group = spec.get("group")
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    keys = sorted({str(r.get(group, "")) for r in rows}) if group else [""]
    for g in keys:
        sel = [r for r in rows if not group or str(r.get(group, "")) == g]
        sel.sort(key=lambda r: _f(r["porosity"]))
        ax.semilogy([_f(r["porosity"]) for r in sel], [_f(r["k_normalised"]) for r in sel],
                    "o", label=f"SPH {g}".strip())
    phi = np.linspace(0.2, 0.97, 200)
    ax.semilogy(phi, kozeny_carman(1.0, phi), "k--", lw=1, label="Kozeny-Carman")
    c = np.array(sorted(ZICK_HOMSY_SC))
    K = np.array([ZICK_HOMSY_SC[x] for x in c])
    R = (3 * c / (4 * math.pi)) ** (1 / 3)          # SC, cell edge 1
    ax.semilogy(1 - c, 2 * R**2 / (9 * c * K) / (2 * R) ** 2, "k-", lw=1,
                label="Zick & Homsy 1982 (SC)")
    cs = np.linspace(0.005, 0.3, 100)
    Rs = (3 * cs / (4 * math.pi)) ** (1 / 3)
    ax.semilogy(1 - cs, [2 * r * r / (9 * x * spheres_sc_sa(x)) / (2 * r) ** 2
                         for r, x in zip(Rs, cs)], "k:", lw=1,
                label="Sangani & Acrivos 1982 (SC series)")
    # BCC and FCC: porosph's Stokes solution of the lattice (porosph.reference.stokes_table)
    from porosph.reference import stokes_table
    for lat, style in (("bcc", "-."), ("fcc", (0, (1, 1)))):
        pts = sorted((1 - c, v["k_over_d2"]) for (la, c), v in stokes_table().items()
                     if la == lat and 1 - c >= 0.2)
        if len(pts) >= 2:
            ax.semilogy(*zip(*pts), color="0.35", ls=style, lw=1,
                        label=f"Stokes solution, {lat.upper()} (porosph.reference)")
    ax.set_xlabel("porosity")
    ax.set_ylabel("k / d^2")
    return _finish(fig, ax, out, spec, "permeability_vs_porosity.png")


def error_vs_wall_time(study, rows, out, spec):
    plt = _plt()
    group = spec.get("group")
    fig, ax = plt.subplots(figsize=(6, 4))
    keys = sorted({str(r.get(group, "")) for r in rows}) if group else [""]
    for g in keys:
        sel = [r for r in rows if (not group or str(r.get(group, "")) == g)
               and not math.isnan(_f(r.get("error")))]
        if sel:
            ax.loglog([_f(r["wall_seconds"]) for r in sel],
                      [abs(_f(r["error"])) * 100 for r in sel], "o", label=g or None)
    ax.set_xlabel("wall time per case (s)")
    ax.set_ylabel("|k error| against the reference (%)")
    return _finish(fig, ax, out, spec, "error_vs_wall_time.png", legend=bool(group))


def convergence(study, rows, out, spec):
    """Superficial velocity against simulated time for every case (its history.csv)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for r in rows:
        h = out / "cases" / r["case"] / "history.csv"
        if not h.exists():
            continue
        with open(h) as fh:
            d = list(csv.DictReader(fh))
        t = np.array([_f(x["time"]) for x in d])
        U = np.array([_f(x["U"]) for x in d])
        if len(U) and U[-1] != 0:
            ax.plot(t / t[-1], U / U[-1], lw=0.8, label=r["case"] if len(rows) <= 12 else None)
    ax.set_xlabel("t / t_end")
    ax.set_ylabel("U / U_end")
    return _finish(fig, ax, out, spec, "convergence.png", legend=len(rows) <= 12)


PLOTS = {"permeability_vs_porosity": permeability_vs_porosity,
         "error_vs_wall_time": error_vs_wall_time, "convergence": convergence}

"""Engine benchmark: ``porosph bench`` (or ``python -m porosph.bench``).

For each case it runs a fixed number of steps in a fresh process, twice: first with an empty
engine cache (cold: numba compiles) and then again (warm: machine code loaded from the cache).
It prints a table and writes JSON (default docs/benchmarks/engine.json).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MORRIS_LATTICE = {"type": "cylinders", "arrangement": "square", "cell_size": 0.1, "radius": 0.02}
CASES = {
    "poiseuille_40": {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3},
                      "resolution": 40, "fluid": {"body_force": [2e-4, 0.0],
                                                  "dynamic_viscosity": 1e-3}},
    "poiseuille_80": {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3},
                      "resolution": 80, "fluid": {"body_force": [2e-4, 0.0],
                                                  "dynamic_viscosity": 1e-3}},
    # PySPH's lattice_cylinders: the Morris (1997) lattice at 100 x 100 particles (Re ~ 2)
    "morris_lattice_100": {"dimension": 2, "geometry": MORRIS_LATTICE, "resolution": 100,
                           "fluid": {"body_force": [1.5e-7, 0.0], "dynamic_viscosity": 1e-3},
                           "run": {"mode": "dynamic"}},
    # the same case with fixed particles and the advection terms (what run.mode auto picks)
    "morris_lattice_100_eulerian": {"dimension": 2, "geometry": MORRIS_LATTICE,
                                    "resolution": 100,
                                    "fluid": {"body_force": [1.5e-7, 0.0],
                                              "dynamic_viscosity": 1e-3},
                                    "run": {"mode": "eulerian"}},
    "morris_lattice_100_creeping": {"dimension": 2, "geometry": MORRIS_LATTICE,
                                    "resolution": 100,
                                    "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01},
                                    "run": {"mode": "creeping"}},
    "box3d_32": {"dimension": 3, "geometry": {"type": "box", "size": 1e-3},
                 "resolution": 32, "fluid": {"body_force": [2e-4, 0.0, 0.0],
                                             "dynamic_viscosity": 1e-3}},
    "sc_40_dynamic": {"dimension": 3, "geometry": {"type": "lattice", "lattice": "sc",
                      "porosity": 0.875, "cell_size": 1e-3}, "resolution": 40,
                      "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01},
                      "run": {"mode": "dynamic"}},
    "sc_40_creeping": {"dimension": 3, "geometry": {"type": "lattice", "lattice": "sc",
                       "porosity": 0.875, "cell_size": 1e-3}, "resolution": 40,
                       "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01},
                       "run": {"mode": "creeping"}},
}
# float32 storage (run.precision) of the same cases: speed, and U against the float64 run
for _name in ("morris_lattice_100", "morris_lattice_100_creeping", "sc_40_dynamic",
              "sc_40_creeping"):
    _c = json.loads(json.dumps(CASES[_name]))
    _c["run"] = {**_c.get("run", {}), "precision": "float32"}
    CASES[_name + "_f32"] = _c
DEFAULT_CASES = ["poiseuille_80", "morris_lattice_100", "morris_lattice_100_eulerian",
                 "morris_lattice_100_creeping", "sc_40_dynamic", "sc_40_creeping"]


def _pairs_per_step(eng) -> int:
    """Pair interactions a step evaluates: every fluid particle's fluid and solid neighbours
    inside the support (ordered pairs: the gather pass visits each fluid-fluid pair twice)."""
    import numpy as np
    from scipy.spatial import cKDTree
    dim, rc, S = eng.dim, eng.support, eng.S
    box = np.where(eng.periodic, eng.L, eng.L + 10 * rc)[:dim]
    wrap = lambda x: np.mod(x - eng.lo[:dim], box)
    tf = cKDTree(wrap(S.x), boxsize=box)
    n = tf.count_neighbors(tf, rc * (1 - 1e-12)) - S.x.shape[0]
    if eng.n_solid:
        n += tf.count_neighbors(cKDTree(wrap(eng.P.xs), boxsize=box), rc * (1 - 1e-12))
    return int(n)


def _engine_bytes(eng) -> int:
    """Bytes of every array the step loop touches (state, parameters, stencil)."""
    import numpy as np
    tot = 0
    for bundle in (eng.S, eng.P, eng.ST):
        if bundle is None:
            continue
        for v in bundle:
            if isinstance(v, np.ndarray):
                tot += v.nbytes
            elif isinstance(v, tuple):
                tot += sum(x.nbytes for x in v if isinstance(x, np.ndarray))
    return tot


def _one(case, kernel, steps, threads, resolution=None):
    """Run in this process; print one JSON line."""
    import resource
    import porosph as pph
    cfg = json.loads(json.dumps(CASES[case]))
    cfg["kernel"] = kernel
    if resolution:
        cfg["resolution"] = resolution
    cfg["run"] = {**cfg.get("run", {}), "stop": "steps", "max_steps": steps,
                  "chunk_steps": min(steps, 200), "threads": threads}
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    sim = pph.Simulation.from_config(cfg)
    res = sim.run(quiet=True)
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    if steps == 1:      # the warm-start probe: launch to first step, no analysis after it
        print(json.dumps({"case": case, "steps": res.steps}))
        return
    t = res.timings
    npart = res.n_fluid + res.n_solid
    pairs = _pairs_per_step(sim.engine)
    print(json.dumps({
        "case": case, "kernel": kernel, "threads": t["threads"],
        "mode": res.mode + (" (split)" if "split" in res.step_scheme else ""),
        "n_fluid": res.n_fluid, "n_solid": res.n_solid, "steps": res.steps,
        "compile_s": t["compile_or_cache_load_s"], "stepping_s": t["stepping_s"],
        "s_per_step": t["stepping_s"] / res.steps,
        "particle_steps_per_s": t["particle_steps_per_s"],
        "pairs_per_step": pairs,
        "pair_interactions_per_s": pairs * res.steps / t["stepping_s"],
        "engine_bytes_per_particle": _engine_bytes(sim.engine) / npart,
        "rss_growth_bytes_per_particle": (rss1 - rss0) * 1024 / npart,
        "precision": cfg["run"].get("precision", "float64"), "U": res.superficial_velocity,
        "wall_s": res.wall_seconds}))


def _spawn(case, kernel, steps, threads, env, resolution=None):
    cmd = [sys.executable, "-m", "porosph.bench", "--_one", case, kernel, "--steps", str(steps),
           "--threads", str(threads)]
    if resolution:
        cmd += ["--resolution", str(resolution)]
    p = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if p.returncode:
        raise RuntimeError(f"benchmark case {case} failed:\n{p.stderr[-2000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(prog="porosph bench", description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=DEFAULT_CASES, choices=list(CASES))
    ap.add_argument("--kernels", nargs="*", default=["wendland_c2"])
    ap.add_argument("--steps", type=int, default=None,
                    help="steps per case (default: 2000 in 2D, 100 in 3D)")
    ap.add_argument("--threads", type=int, nargs="*", default=[1, 2])
    ap.add_argument("--scaling", type=int, nargs="*",
                    default=[100, 200, 400, 800, 1400, 2000, 2150],
                    help="resolutions of the creeping Morris lattice for the scaling series "
                         "(N^2 particles); empty to skip")
    ap.add_argument("--json", default="docs/benchmarks/engine.json")
    ap.add_argument("--_one", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--resolution", type=int, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a._one:
        _one(a._one[0], a._one[1], a.steps or 2000, a.threads[0] if a.threads else None,
             a.resolution)
        return 0
    rows, scaling = [], []
    hdr = (f"{'case':<28s} {'mode':<8s} {'kernel':<12s} {'thr':>3s} {'particles':>9s} "
           f"{'us/step':>10s} {'Mpart-st/s':>10s} {'Mpairs/s':>9s} {'B/part':>7s} "
           f"{'cold s':>7s} {'warm s':>7s}")
    print(hdr)
    print("-" * len(hdr))
    for case in a.cases:
        steps = a.steps or (2000 if CASES[case]["dimension"] == 2 else 100)
        for kernel in a.kernels:
            with tempfile.TemporaryDirectory() as cache:
                env = dict(os.environ, POROSPH_CACHE_DIR=cache)
                cold = _spawn(case, kernel, 10, max(a.threads), env)     # compiles
                t0 = time.perf_counter()
                _spawn(case, kernel, 1, max(a.threads), env)
                warm_start = time.perf_counter() - t0     # process launch to one step, warm
                for threads in a.threads:
                    warm = _spawn(case, kernel, steps, threads, env)
                    row = {**warm, "compile_cold_s": cold["compile_s"],
                           "compile_warm_s": warm["compile_s"],
                           "process_wall_warm_s": warm["wall_s"],
                           "warm_start_s": warm_start}
                    rows.append(row)
                    print(f"{case:<28s} {row['mode']:<8s} {kernel:<12s} {row['threads']:>3d} "
                          f"{row['n_fluid'] + row['n_solid']:>9d} "
                          f"{1e6 * row['s_per_step']:>10.1f} "
                          f"{row['particle_steps_per_s'] / 1e6:>10.2f} "
                          f"{row['pair_interactions_per_s'] / 1e6:>9.1f} "
                          f"{row['engine_bytes_per_particle']:>7.0f} "
                          f"{row['compile_cold_s']:>7.2f} {row['compile_warm_s']:>7.2f}",
                          flush=True)
    if a.scaling:
        print("\nscaling (morris_lattice_100_creeping geometry, N^2 particles, "
              f"{max(a.threads)} threads)")
        env = dict(os.environ)
        for n in a.scaling:
            steps = max(5, int(2e7 // (n * n)))
            r = _spawn("morris_lattice_100_creeping", a.kernels[0], steps, max(a.threads), env,
                       resolution=n)
            np_ = r["n_fluid"] + r["n_solid"]
            r["ns_per_particle_step"] = 1e9 * r["s_per_step"] / np_
            r["resolution"] = n
            scaling.append(r)
            print(f"  N={n:<5d} particles={np_:>8d} {1e6 * r['s_per_step']:>12.1f} us/step "
                  f"{r['ns_per_particle_step']:>7.1f} ns/particle-step "
                  f"{r['rss_growth_bytes_per_particle']:>6.0f} B/particle (RSS growth)",
                  flush=True)
    meta = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "steps": a.steps or "2000 (2D), 100 (3D)"}
    out = Path(a.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"meta": meta, "rows": rows, "scaling": scaling}, indent=2) + "\n")
    md = write_markdown(out)
    print(f"wrote {out} and {md}")
    return 0


def write_markdown(json_path) -> Path:
    """The Markdown tables of a benchmark JSON file (same name, .md)."""
    json_path = Path(json_path)
    data = json.loads(json_path.read_text())
    m = data["meta"]
    lines = ["# Engine benchmark (generated by `porosph bench`)", "",
             f"{m['cpus']} CPUs ({m['machine']}), Python {m['python']}; each case runs "
             f"{m.get('steps', '?')} steps in a fresh process with a warm engine cache, after "
             "one cold run (empty cache: numba compiles). Particles = fluid + simulated solid; "
             "pairs = ordered neighbour pairs inside the support a step evaluates; bytes = all "
             "arrays the step loop touches, per particle.", "",
             "| case | mode | kernel | threads | particles | us/step | M particle-steps/s | "
             "M pair interactions/s | bytes/particle | compile cold s | compile warm s | "
             "warm start s (launch to 1st step) | U against float64 |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    base = {(r["case"], r["threads"]): r for r in data["rows"]}
    for r in data["rows"]:
        ref = base.get((r["case"].removesuffix("_f32"), r["threads"]))
        dU = (f"{r['U'] / ref['U'] - 1:+.1e}" if r["case"].endswith("_f32") and ref
              and "U" in r and "U" in ref else "")
        lines.append(f"| {r['case']} | {r.get('mode', '')} | {r['kernel']} | {r['threads']} | "
                     f"{r['n_fluid'] + r['n_solid']} | {1e6 * r['s_per_step']:.1f} | "
                     f"{r['particle_steps_per_s'] / 1e6:.2f} | "
                     f"{r.get('pair_interactions_per_s', 0) / 1e6:.1f} | "
                     f"{r.get('engine_bytes_per_particle', 0):.0f} | "
                     f"{r['compile_cold_s']:.2f} | {r['compile_warm_s']:.2f} | "
                     f"{r.get('warm_start_s', float('nan')):.2f} | {dU} |")
    if data.get("scaling"):
        lines += ["", "## Scaling: time per step against particle count",
                  "", "Creeping Morris lattice geometry (square cell, a/L = 0.2) at N x N "
                  "particles.", "",
                  "| N | particles | ms/step | ns per particle-step | RSS growth bytes/particle |",
                  "|---|---|---|---|---|"]
        for r in data["scaling"]:
            lines.append(f"| {r['resolution']} | "
                         f"{r['n_fluid'] + r['n_solid']} | {1e3 * r['s_per_step']:.2f} | "
                         f"{r['ns_per_particle_step']:.1f} | "
                         f"{r['rss_growth_bytes_per_particle']:.0f} |")
    md = json_path.with_suffix(".md")
    md.write_text("\n".join(lines) + "\n")
    return md


if __name__ == "__main__":
    sys.exit(main())

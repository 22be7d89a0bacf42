"""Validation of the ``ct`` geometry source: voxelised sphere lattices against the analytic
``lattice`` geometry and the literature, a random pack and an anisotropic pack against lbmpy
on the same voxels, and the FiberForm micro-CT scan (spacing, threshold, mirroring).

    python benchmarks/validate_ct.py [--parts lattices surface pack pack_fine anisotropic fiberform]
                                     [--fiberform-rows vpp3 vpp2 ...] [--no-lbmpy] [--report]

Each porosph row and each lbmpy row runs in a fresh process, so that its wall time (import,
reading, distance transforms, setup, solves, output) and peak resident memory are its own;
the engine cache is warmed first. porosph runs its defaults for the case (creeping mode,
mirror walls, Wendland C2, the steady solver, run.tolerance 1e-5) with one voxel per particle
unless a row says otherwise. lbmpy: D3Q19 TRT (magic 3/16), halfway bounce-back, the same
periodic voxels (benchmarks/peers/lbmpy_voxels.py). Results: one file per part,
benchmarks/results/validate_ct_<part>.json (merged row by row), and docs/validation/ct.md.
The FiberForm rows need ../shared/ct/fiberform_100.tif (skipped when it is absent).
"""
from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
DOC = ROOT / "docs" / "validation" / "ct.md"
SCAN = ROOT.parent / "shared" / "ct" / "fiberform_100.tif"
FF_VOXEL = 1.3e-6          # m, the value PuMA uses for this file (../shared/ct/README.md)
FLUID = {"density": 1000.0, "dynamic_viscosity": 1e-3, "body_force": [1.0, 0.0, 0.0],
         "reynolds": 0.01}

# lattice part: porosity 0.657 (SC solid fraction 0.343), 48 voxels per cell edge
LATTICE_N, LATTICE_PHI = 48, 0.657
# random pack: 64^3 voxels, overlapping spheres of radius 6 voxels, porosity near 0.4
PACK = {"n": 64, "porosity": 0.4, "radius": 6.0, "seed": 1, "semi_axes": (1.0, 1.0, 1.0)}
# the same pack at twice the resolution: 128^3 voxels of half the size, grains of 12 voxels
PACK_FINE = dict(PACK, n=128, radius=12.0)
# anisotropic pack: ellipsoids stretched 2.5x along z, porosity near 0.5, 48^3
ANISO = {"n": 48, "porosity": 0.5, "radius": 3.0, "seed": 2, "semi_axes": (1.0, 1.0, 2.5)}
# FiberForm rows: name -> geometry options on top of the scan's
FF_ROWS = {
    "vpp3": {"voxels_per_particle": 3, "crop": [[0, 99], [0, 99], [0, 99]]},
    "vpp2": {"voxels_per_particle": 2},
    "vpp2_otsu": {"voxels_per_particle": 2, "threshold": "otsu"},
    "vpp3_mirror": {"voxels_per_particle": 3, "crop": [[0, 99], [0, 99], [0, 99]],
                    "mirror": "flow"},
    "vpp2_mirror": {"voxels_per_particle": 2, "mirror": "flow"},
    "vpp1": {"voxels_per_particle": 1},
}

CHILD = r'''
import json, resource, sys, time
t0 = time.perf_counter()
import porosph as pph
from porosph.analysis.references import reference_permeability
cfg = json.loads(sys.argv[1])
exact = cfg.pop("_exact_lattice_distance", None)
if exact:
    # diagnostic: the ct source with the lattice's exact signed distance tabulated at the
    # voxel centres in place of the distance transforms' estimate (same particles, same
    # tabulation and interpolation): what the voxels' distance estimate costs
    import numpy as np
    from porosph.geometry import ct
    from porosph.geometry.lattice import Lattice
    geo = Lattice(3, exact["lattice"], 1.0, porosity=exact["porosity"])
    def exact_sd(solid, h, margin, n=exact["n"]):
        c = (np.arange(n) + 0.5) / n
        X, Y, Z = np.meshgrid(c, c, c, indexing="ij")
        pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
        return np.ascontiguousarray(geo.signed_distance(pts).reshape(n, n, n) * n * h)
    ct.signed_distance_voxels = exact_sd
    cfg["geometry"]["surface"] = "halfway"     # the tabulated values as they are
exact_pack = cfg.pop("_exact_pack_distance", None)
if exact_pack:
    # diagnostic: the pack's exact signed distance at the voxel centres (exact in the pore,
    # a lower bound of the depth in the solid) in place of the estimate from the voxels
    from porosph.analysis.samples import pack_signed_distance
    from porosph.geometry import ct
    sd_exact = pack_signed_distance(**exact_pack)
    ct.signed_distance_voxels = lambda solid, h, margin: sd_exact * h
    cfg["geometry"]["surface"] = "halfway"     # the tabulated values as they are
r = pph.run(cfg, quiet=True)
t = r.tensor
ref = None
if cfg["geometry"]["type"] == "lattice":
    ref = reference_permeability(pph.load_config(dict(cfg, run={})))
s = r.summary()
dirs = t["directions"] if t else {}
print(json.dumps({"tensor": t["permeability_tensor"] if t else None,
                  "principal": t["principal_permeabilities"] if t else None,
                  "principal_directions": t["principal_directions"] if t else None,
                  "symmetry_error": t["tensor_symmetry_error"] if t else None,
                  "k": r.permeability, "converged": r.converged,
                  "iterations": (r.steady or {}).get("iterations"),
                  "porosity": s.get("porosity"), "connected_porosity": s.get("connected_porosity"),
                  "n_fluid": r.n_fluid, "reference": ref[0] if ref else None,
                  "reference_source": ref[1] if ref else None,
                  "directions": dirs,
                  "wall_s": time.perf_counter() - t0,
                  "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))
'''


def porosph_row(cfg: dict) -> dict:
    p = subprocess.run([sys.executable, "-c", CHILD, json.dumps(cfg)], capture_output=True,
                       text=True)
    if p.returncode:
        raise RuntimeError(f"porosph: {p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def lbmpy_row(solid_npy: Path, voxel: float, directions, threads: int = 1) -> dict:
    p = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "peers" / "lbmpy_voxels.py"),
                        str(solid_npy), "--voxel-size", repr(voxel), "--threads", str(threads),
                        "--directions", *directions], capture_output=True, text=True)
    if p.returncode:
        raise RuntimeError(f"lbmpy: {p.stderr[-3000:]}")
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out["wall_s"] = sum(r["wall_s"] for r in out["runs"])
    return out


def ct_config(path, voxel, directions=("x", "y", "z"), **geo):
    g = {"type": "ct", "path": str(path), "voxel_size": voxel, "threshold": 128, **geo}
    return {"dimension": 3, "geometry": g, "fluid": dict(FLUID),
            "run": {"stop": "steady", "directions": list(directions)}}


def save_image(work: Path, name: str, img: np.ndarray):
    from porosph.analysis.samples import SOLID, write_tiff
    tif, npy = work / f"{name}.tif", work / f"{name}_solid.npy"
    write_tiff(tif, img)
    np.save(npy, img == SOLID)
    return tif, npy


# --------------------------------------------------------------------------------------------

def part_lattices(work, lbmpy, rows):
    from porosph.analysis.samples import lattice_voxels
    n, phi, cell = LATTICE_N, LATTICE_PHI, 1e-3
    for lat in ("sc", "bcc", "fcc"):
        tif, npy = save_image(work, f"{lat}_{n}", lattice_voxels(lat, n, phi))
        geo = {"type": "lattice", "lattice": lat, "cell_size": cell, "porosity": phi}
        fz = dict(FLUID, body_force=[0.0, 0.0, 1.0])
        analytic = porosph_row({"dimension": 3, "geometry": geo, "resolution": n,
                                "fluid": fz, "run": {"stop": "steady"}})
        ct_cfg = dict(ct_config(tif, cell / n, directions=("z",)), fluid=fz)
        ct = porosph_row(ct_cfg)
        halfway = porosph_row(dict(ct_cfg, geometry=dict(ct_cfg["geometry"],
                                                          surface="halfway")))
        ref, src = analytic["reference"], analytic["reference_source"]
        row = {"lattice": lat, "n": n, "porosity": phi, "reference": ref, "reference_source": src,
               "voxel_porosity": ct["porosity"],
               "analytic": analytic, "ct": ct, "halfway": halfway,
               "ct_vs_analytic": ct["k"] / analytic["k"] - 1,
               "halfway_vs_analytic": halfway["k"] / analytic["k"] - 1,
               "ct_vs_reference": ct["k"] / ref - 1 if ref else None,
               "analytic_vs_reference": analytic["k"] / ref - 1 if ref else None}
        if lbmpy:
            lb = lbmpy_row(npy, cell / n, ["z"])
            row["lbmpy"] = lb
            kz = lb["columns"]["z"][2]
            row["lbmpy_vs_reference"] = kz / ref - 1 if ref else None
            row["ct_vs_lbmpy"] = ct["k"] / kz - 1
        rows[lat] = row
        print(f"{lat}: analytic {analytic['k']:.5e} ct {ct['k']:.5e} ({row['ct_vs_analytic']:+.2%})"
              f" reference {ref:.5e}" + (f" lbmpy {row['ct_vs_lbmpy']:+.2%}" if lbmpy else ""),
              flush=True)
        yield


def _distance_error(phi):
    """The wall distance at the voxel centres within 2.5 voxels of the spheres, half-way
    (porosph.geometry.ct.signed_distance_voxels) and smooth (porosph.geometry.surface),
    against the exact one, in voxels, and the angle between the normals of their
    central-difference gradients and the exact ones."""
    from porosph.geometry.ct import signed_distance_voxels
    from porosph.geometry.lattice import Lattice
    from porosph.geometry.surface import smooth_signed_distance
    out = {}
    grad = lambda f: np.stack([(np.roll(f, -1, a) - np.roll(f, 1, a)) / 2 for a in range(3)])
    for lat in ("sc", "bcc", "fcc"):
        for n in (24, 48):
            geo = Lattice(3, lat, 1.0, porosity=phi)
            c = (np.arange(n) + 0.5) / n
            X, Y, Z = np.meshgrid(c, c, c, indexing="ij")
            ex = geo.signed_distance(np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1))
            ex = ex.reshape(n, n, n) * n
            halfway = signed_distance_voxels(ex < 0, 1.0, 10)
            band = np.abs(ex) < 2.5
            row = {}
            for name, est in (("halfway", halfway),
                              ("smooth", smooth_signed_distance(ex < 0, halfway, 5.0))):
                e = (est - ex)[band]
                ga, gb = grad(est), grad(ex)
                cos = (ga * gb).sum(0) / np.maximum(np.linalg.norm(ga, axis=0)
                                                    * np.linalg.norm(gb, axis=0), 1e-12)
                ang = np.degrees(np.arccos(np.clip(cos, -1, 1)))[band]
                row[name] = {"mean_voxels": float(e.mean()),
                             "rms_voxels": float(np.sqrt(np.mean(e * e))),
                             "normal_rms_degrees": float(np.sqrt(np.mean(ang * ang)))}
            # the image's own bias: the wall shift that its voxel count implies against the
            # exact solid volume (voxel porosity - porosity) / (wall area per voxel)
            area = (np.mean(ex > -0.25) - np.mean(ex > 0.25)) / 0.5
            row["image_shift_voxels"] = float((np.mean(ex >= 0) - phi) / area)
            out[f"{lat}_{n}"] = row
    return out


def part_surface(work, lbmpy, rows):
    """The ct runs of the voxelised lattices at 24 voxels per cell with the half-way wall
    (distance transforms), the smooth wall (the default) and the lattice's exact signed
    distance tabulated at the same voxel centres: what each wall estimate costs against the
    analytic lattice at the same particles."""
    from porosph.analysis.samples import lattice_voxels
    phi, cell = LATTICE_PHI, 1e-3
    fz = dict(FLUID, body_force=[0.0, 0.0, 1.0])
    rows["distance_error"] = _distance_error(phi)
    for n in (24,):
        for lat in ("sc", "bcc", "fcc"):
            tif, npy = save_image(work, f"{lat}_{n}", lattice_voxels(lat, n, phi))
            geo = {"type": "lattice", "lattice": lat, "cell_size": cell, "porosity": phi}
            analytic = porosph_row({"dimension": 3, "geometry": geo, "resolution": n,
                                    "fluid": fz, "run": {"stop": "steady"}})
            cfg = dict(ct_config(tif, cell / n, directions=("z",)), fluid=fz)
            smooth = porosph_row(cfg)
            halfway = porosph_row(dict(cfg, geometry=dict(cfg["geometry"], surface="halfway")))
            exact = porosph_row(dict(cfg, _exact_lattice_distance={"lattice": lat,
                                                                   "porosity": phi, "n": n}))
            r = {"lattice": lat, "n": n, "analytic": analytic["k"], "smooth": smooth["k"],
                 "halfway": halfway["k"], "exact_distance": exact["k"]}
            for key in ("smooth", "halfway", "exact_distance"):
                r[f"{key}_vs_analytic"] = r[key] / analytic["k"] - 1
            if lbmpy:
                lb = lbmpy_row(npy, cell / n, ["z"])["columns"]["z"][2]
                r["lbmpy_vs_analytic"] = lb / analytic["k"] - 1
            rows[f"{lat}_{n}"] = r
            print(f"surface {lat} {n}: smooth {r['smooth_vs_analytic']:+.2%} halfway "
                  f"{r['halfway_vs_analytic']:+.2%} exact distance "
                  f"{r['exact_distance_vs_analytic']:+.2%}", flush=True)
            yield


def _pack_part(spec, name, voxel=1e-5):
    def part(work, lbmpy, rows):
        from porosph.analysis.samples import sphere_pack
        img = sphere_pack(spec["n"], spec["porosity"], spec["radius"], spec["seed"],
                          spec["semi_axes"])
        tif, npy = save_image(work, name, img)
        ps = porosph_row(ct_config(tif, voxel))
        row = {"sample": dict(spec, semi_axes=list(spec["semi_axes"])), "voxel_size": voxel,
               "porosph": ps}
        if lbmpy:
            lb = lbmpy_row(npy, voxel, ["x", "y", "z"])
            K = np.array([lb["columns"][a] for a in "xyz"]).T          # columns = directions
            row["lbmpy"] = lb
            row["lbmpy_tensor"] = K.tolist()
            P = np.array(ps["tensor"], float)
            row["diagonal_vs_lbmpy"] = [float(P[i, i] / K[i, i] - 1) for i in range(3)]
            row["tensor_vs_lbmpy"] = float(np.linalg.norm(P - K) / np.linalg.norm(K))
            w = np.linalg.eigvalsh(0.5 * (K + K.T))[::-1]
            row["lbmpy_principal"] = [float(v) for v in w]
        if name == "pack" and list(spec["semi_axes"]) == [1.0, 1.0, 1.0]:
            # the wall estimates against the pack's exact distance, force along x
            ex = porosph_row(dict(ct_config(tif, voxel, directions=("x",)),
                                  _exact_pack_distance={"n": spec["n"],
                                                        "porosity": spec["porosity"],
                                                        "radius": spec["radius"],
                                                        "seed": spec["seed"]}))
            hw = porosph_row(ct_config(tif, voxel, directions=("x",), surface="halfway"))
            row["exact_distance_kxx"] = ex["k"]
            row["halfway_kxx"] = hw["k"]
            row["exact_distance_wall_s"] = ex["wall_s"]
        rows[name] = row
        print(f"{name}: porosph diag {np.diag(np.array(ps['tensor'])).tolist()} "
              + (f"vs lbmpy {row['diagonal_vs_lbmpy']}" if lbmpy else ""), flush=True)
        yield
    return part


def part_fiberform(work, lbmpy, rows, only=None):
    if not SCAN.exists():
        print(f"fiberform: {SCAN} is absent: skipped")
        return
    for name, geo in FF_ROWS.items():
        if only and name not in only:
            continue
        g = {"threshold": 90, "solid": "above", "surface": "smooth", **geo}
        cfg = ct_config(SCAN, FF_VOXEL, **g)
        r = porosph_row(cfg)
        rows[name] = {"geometry": g, "porosph": r}
        d = np.diag(np.array(r["tensor"], float))
        print(f"fiberform {name}: diag {d} wall {r['wall_s']:.0f} s peak "
              f"{r['peak_rss_bytes'] / 2**30:.2f} GiB", flush=True)
        yield
    for key, threads in (("lbmpy", 1), ("lbmpy_2threads", 2)):
        if not lbmpy or (only and key not in only):
            continue
        from porosph.geometry.ct import CT
        geo = CT(3, SCAN, FF_VOXEL, threshold=90, solid="above")
        npy = work / "fiberform_solid.npy"
        np.save(npy, geo.solid.transpose(2, 1, 0))              # (z, y, x), closed pockets out
        rows[key] = lbmpy_row(npy, FF_VOXEL, ["x"], threads)
        print(f"fiberform {key}: {rows[key]['columns']} wall {rows[key]['wall_s']:.0f} s",
              flush=True)
        yield


PARTS = {"lattices": part_lattices, "surface": part_surface, "pack": _pack_part(PACK, "pack"),
         "pack_fine": _pack_part(PACK_FINE, "pack_fine", voxel=0.5e-5),
         "anisotropic": _pack_part(ANISO, "anisotropic"), "fiberform": part_fiberform}


def _path(part):
    return RESULTS / f"validate_ct_{part}.json"


def _save(part, rows):
    import numba
    out = {"machine": platform.processor() or platform.machine(),
           "threads": numba.config.NUMBA_NUM_THREADS, "rows": rows}
    p = _path(part)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=2) + "\n")
    tmp.replace(p)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=list(PARTS), choices=list(PARTS))
    ap.add_argument("--fiberform-rows", nargs="+",
                    choices=[*FF_ROWS, "lbmpy", "lbmpy_2threads"])
    ap.add_argument("--no-lbmpy", action="store_true")
    ap.add_argument("--report", action="store_true", help="only write docs/validation/ct.md")
    a = ap.parse_args(argv)
    if not a.report:
        # warm the engine cache: no row pays for compilation
        porosph_row({"dimension": 3, "geometry": {"type": "lattice", "lattice": "sc",
                                                  "cell_size": 1e-3, "porosity": 0.6},
                     "resolution": 12, "fluid": dict(FLUID),
                     "run": {"stop": "steady", "steady_max_iterations": 2}})
        with tempfile.TemporaryDirectory() as tmp:
            for part in a.parts:
                p = _path(part)
                rows = json.loads(p.read_text())["rows"] if p.exists() else {}
                kw = {"only": a.fiberform_rows} if part == "fiberform" else {}
                for _ in PARTS[part](Path(tmp), not a.no_lbmpy, rows, **kw):
                    _save(part, rows)
    report()


# --------------------------------------------------------------------------------------------

def _load(part):
    p = _path(part)
    return json.loads(p.read_text()) if p.exists() else None


def _mt(v):
    return "" if v is None else f"{v:.4g}"


def _pc(v):
    return "" if v is None else f"{v:+.2%}"


def _wall(row):
    """The wall a FiberForm row ran with (rows measured before geometry.surface existed ran
    the half-way wall)."""
    return row["geometry"].get("surface", "halfway").replace("halfway", "half-way")


def _fiberform_findings(rows):
    """What the FiberForm rows say, from the data."""
    def diag(name):
        r = rows.get(name)
        return None if r is None else np.diag(np.array(r["porosph"]["tensor"], float))
    out = []
    base = diag("vpp2")
    if base is not None:
        for name, what in (("vpp1", "One voxel per particle"),
                           ("vpp3", "Three voxels per particle"),
                           ("vpp2_otsu", "Otsu's threshold (108)"),
                           ("vpp3_mirror", "Mirrored faces (against periodic at three voxels)")):
            other = diag(name)
            if other is None:
                continue
            ref = diag("vpp3") if name == "vpp3_mirror" else base
            if ref is None:
                continue
            ch = other / ref - 1
            ref_name = "vpp3" if name == "vpp3_mirror" else "vpp2"
            w, w_ref = _wall(rows[name]), _wall(rows[ref_name])
            out.append(f"- {what}: k_xx, k_yy, k_zz change by "
                       + ", ".join(_pc(v) for v in ch)
                       + (" against two voxels per particle at threshold 90" if name !=
                          "vpp3_mirror" else "")
                       + ("" if w == w_ref else f" ({w} wall against {w_ref}: not the same "
                          "wall, so not the spacing's effect alone)") + ".")
        r = rows["vpp2"]["porosph"]
        pd = np.array(r["principal_directions"])
        ang = float(np.degrees(np.arccos(min(1.0, abs(pd[-1][0])))))
        out.append(f"- Principal directions (two voxels per particle): the smallest principal "
                   f"value ({r['principal'][-1]:.3g} m^2) lies {ang:.0f} degrees from x, the "
                   "normal of the fibre layering the slices show (long fibres along y in the "
                   "z mid plane and along the y-z diagonal in the x mid plane, cross sections "
                   "in the y mid plane); the two larger values "
                   f"({r['principal'][0]:.3g} and {r['principal'][1]:.3g} m^2) lie in the "
                   "layers.")
    if "lbmpy" in rows:
        lx = rows["lbmpy"]["columns"]["x"][0]
        for name in ("vpp1", "vpp2"):
            d = diag(name)
            if d is not None:
                out.append(f"- k_xx against lbmpy on the scan's voxels: {_pc(d[0] / lx - 1)} at "
                           f"{name[3]} voxel{'s' if name != 'vpp1' else ''} per particle "
                           f"({_wall(rows[name])} wall).")
    out.append("- Mirrored against periodic faces: the plain periodic box joins each face to "
               "the opposite one, where fibres end and pores do not match, a layer that blocks "
               "flow; the mirrored sample is continuous there, and its off-diagonal entries "
               "vanish by the reflection's symmetry, so it gives the diagonal only.")
    return out


def report():
    from porosph.geometry.surface import SIGMA
    L = ["# CT samples: validation of the `ct` geometry source", "",
         "Generated by `python benchmarks/validate_ct.py --report` from "
         "benchmarks/results/validate_ct_*.json (the command without `--report` measures "
         "them). porosph runs its defaults (creeping mode, mirror walls, Wendland C2 at h = "
         "1.5 dx, the steady solver, run.tolerance 1e-5), one voxel per particle unless a row "
         "says otherwise, the smooth wall (`geometry.surface: smooth`, the default: a sub-voxel "
         "surface, porosph.geometry.surface) unless a row says half-way (the voxels' "
         "staircase, where halfway bounce-back puts it). lbmpy 2.0: D3Q19 TRT (magic "
         "parameter 3/16), halfway bounce-back, Guo forcing, on the same periodic voxels "
         "(benchmarks/peers/lbmpy_voxels.py), its kernels serial (lbmpy's default) unless a row "
         "says otherwise, so its wall times are a serial code's against porosph's two threads. "
         "Every row is a fresh process: wall time "
         "includes import, reading, distance transforms, setup, the solves and output; peak "
         "memory is the process's resident peak. 2 cores, one row after another.", ""]
    d = _load("lattices")
    if d:
        L += ["## Voxelised sphere lattices against the analytic geometry",
              "",
              f"One cell, {LATTICE_N} voxels per edge (`porosph.analysis.samples.lattice_voxels`:"
              " a voxel is solid when its centre is inside a sphere of the cell that "
              "`geometry: {type: lattice}` builds), written as a TIFF stack and read by `ct`; "
              f"porosity {LATTICE_PHI}, force along z. At one voxel per particle both runs "
              "have the same particles: they differ only in the wall, exact spheres against the "
              "wall reconstructed from the voxels, smooth (the default) or half-way (the "
              "staircase). Reference: Zick & Homsy (1982) where tabulated, porosph's Stokes "
              "reference otherwise.", "",
              "| lattice | voxel porosity | reference k (m^2) | analytic | ct smooth | "
              "ct smooth - analytic | ct half-way - analytic | lbmpy (same voxels) | "
              "ct smooth - lbmpy | ct wall s |",
              "|---|---|---|---|---|---|---|---|---|---|"]
        for lat, r in d["rows"].items():
            L.append(f"| {lat.upper()} | {r['voxel_porosity']:.4f} | {_mt(r['reference'])} | "
                     f"{_pc(r['analytic_vs_reference'])} | {_pc(r['ct_vs_reference'])} | "
                     f"{_pc(r['ct_vs_analytic'])} | {_pc(r.get('halfway_vs_analytic'))} | "
                     f"{_pc(r.get('lbmpy_vs_reference'))} | "
                     f"{_pc(r.get('ct_vs_lbmpy'))} | {r['ct']['wall_s']:.0f} |")
        dv = [r["ct_vs_analytic"] for r in d["rows"].values()]
        dh = [r["halfway_vs_analytic"] for r in d["rows"].values() if "halfway_vs_analytic" in r]
        el = [r["lbmpy_vs_reference"] for r in d["rows"].values() if "lbmpy_vs_reference" in r]
        cr = [r["ct_vs_reference"] for r in d["rows"].values() if r.get("ct_vs_reference")]
        ok = max(abs(v) for v in dv) <= 0.02
        L += ["", "Columns analytic, ct smooth and lbmpy: the error against the reference.", "",
              f"With the smooth wall the voxelised cells come out {_pc(min(dv))} to "
              f"{_pc(max(dv))} from the analytic geometry at the same particles, "
              + ("within" if ok else "outside") + " the 2% aimed at, and "
              f"{_pc(min(cr))} to {_pc(max(cr))} from the reference"
              + (f"; the staircase (half-way wall) costs {_pc(min(dh))} to {_pc(max(dh))}"
                 if dh else "")
              + f". Halfway bounce-back on the same voxels is {_pc(min(el))} to "
              f"{_pc(max(el))} from the reference." if el else "", ""]
    d = _load("surface")
    if d:
        L += ["## What the wall estimate costs", "",
              "The ct runs of the voxelised cells at 24 voxels per cell (force along z) with "
              "the smooth wall (porosph.geometry.surface: the curvature-corrected level set of "
              f"the segmentation smoothed by a Gaussian of {SIGMA:g} voxel, the exact distance to its "
              "triangulation), with the half-way wall (distance transforms: half a voxel less "
              "than the distance to the nearest voxel centre of the other phase) and with the "
              "lattice's exact signed distance tabulated at the same voxel centres: same "
              "particles, same tabulation and interpolation, only the distance values differ.",
              "",
              "| lattice | voxels per cell | ct smooth | ct half-way | ct exact distance at "
              "the voxel centres | lbmpy (same voxels) | wall shift the image's voxel count "
              "implies |", "|---|---|---|---|---|---|---|"]
        de = d["rows"].get("distance_error", {})
        for key, r in d["rows"].items():
            if key == "distance_error":
                continue
            shift = de.get(f"{r['lattice']}_{r['n']}", {}).get("image_shift_voxels")
            L.append(f"| {r['lattice'].upper()} | {r['n']} | {_pc(r['smooth_vs_analytic'])} | "
                     f"{_pc(r['halfway_vs_analytic'])} | "
                     f"{_pc(r['exact_distance_vs_analytic'])} | "
                     f"{_pc(r.get('lbmpy_vs_analytic'))} | "
                     + ("" if shift is None else f"{shift:+.3f} voxel") + " |")
        L += ["", "Each k column: against the analytic lattice run at the same resolution. The "
              "last column: (voxel porosity - porosity) / (wall area per voxel), how far the "
              "voxel count alone moves the wall (positive: into the solid).", ""]
        if de:
            L += ["Wall distance at the voxel centres within 2.5 voxels of the spheres against "
                  "the exact one (voxels; normals of the central-difference gradients, rms "
                  "degrees):", "",
                  "| cell | half-way rms | half-way mean | half-way normals | smooth rms | "
                  "smooth mean | smooth normals |", "|---|---|---|---|---|---|---|"]
            for k, v in de.items():
                h, sm = v["halfway"], v["smooth"]
                L.append(f"| {k.replace('_', ' ').upper()} | {h['rms_voxels']:.3f} | "
                         f"{h['mean_voxels']:+.3f} | {h['normal_rms_degrees']:.1f} | "
                         f"{sm['rms_voxels']:.3f} | {sm['mean_voxels']:+.3f} | "
                         f"{sm['normal_rms_degrees']:.1f} |")
            L.append("")
        ex = [abs(r["exact_distance_vs_analytic"]) for k, r in d["rows"].items()
              if k != "distance_error"]
        L += [f"The exact distance tabulated at the same voxel centres brings ct within "
              f"{max(ex):.2%} of the analytic run: the ct - analytic gap is the wall distance "
              "estimate, not the particles, the tabulation or the interpolation."]
        if de:
            hr = [v["halfway"]["rms_voxels"] for v in de.values()]
            sr = [v["smooth"]["rms_voxels"] for v in de.values()]
            L += [f"The smooth wall's distance is off by {min(sr):.2f} to {max(sr):.2f} voxel "
                  f"(rms), the half-way wall's by {min(hr):.2f} to {max(hr):.2f}."]
            rows24 = [r for k, r in d["rows"].items() if k != "distance_error"]
            same = all(np.sign(r["smooth_vs_analytic"])
                       == np.sign(de[f"{r['lattice']}_{r['n']}"]["image_shift_voxels"])
                       for r in rows24)
            if same:
                L += ["What the smooth wall leaves at 24 voxels per cell follows the image "
                      "itself: each cell's k error has the sign of the wall shift its voxel "
                      "count implies (a sphere's voxel count differs from its volume by a "
                      "lattice-point discrepancy that no reconstruction from the image can "
                      "know)."]
        L.append("")
    for part, title in (("pack", "Random pack of overlapping spheres against lbmpy"),
                        ("pack_fine", "The same pack at twice the resolution"),
                        ("anisotropic", "Anisotropic pack (ellipsoids stretched along z)")):
        d = _load(part)
        if not d:
            continue
        r = d["rows"][part]
        s, ps = r["sample"], r["porosph"]
        L += [f"## {title}", "",
              f"`porosph.analysis.samples.sphere_pack(n={s['n']}, porosity={s['porosity']}, "
              f"radius={s['radius']}, seed={s['seed']}, semi_axes={s['semi_axes']})`: a "
              "periodic Boolean model (grain centres uniform, overlaps allowed), "
              f"{s['n']}^3 voxels of {r['voxel_size']:g} m, image porosity "
              f"{ps['porosity']:.4f} (connected {ps['connected_porosity']:.4f}). The whole "
              "tensor, one solve per axis.", "",
              "| | k_xx | k_yy | k_zz | principal values | symmetry error | wall s | peak GiB |",
              "|---|---|---|---|---|---|---|---|"]
        P = np.array(ps["tensor"], float)
        L.append(f"| porosph | {P[0, 0]:.4g} | {P[1, 1]:.4g} | {P[2, 2]:.4g} | "
                 + ", ".join(f"{v:.4g}" for v in ps["principal"])
                 + f" | {ps['symmetry_error']:.1e} | {ps['wall_s']:.0f} | "
                 f"{ps['peak_rss_bytes'] / 2**30:.2f} |")
        if "lbmpy" in r:
            K = np.array(r["lbmpy_tensor"], float)
            sym = float(np.linalg.norm(K - K.T) / np.linalg.norm(K))
            L.append(f"| lbmpy | {K[0, 0]:.4g} | {K[1, 1]:.4g} | {K[2, 2]:.4g} | "
                     + ", ".join(f"{v:.4g}" for v in r["lbmpy_principal"])
                     + f" | {sym:.1e} | {r['lbmpy']['wall_s']:.0f} | "
                     f"{r['lbmpy']['peak_rss_bytes'] / 2**30:.2f} |")
            worst = max(abs(v) for v in r["diagonal_vs_lbmpy"])
            L += ["", "porosph against lbmpy: diagonal "
                  + ", ".join(_pc(v) for v in r["diagonal_vs_lbmpy"])
                  + f"; whole tensor |K_porosph - K_lbmpy| / |K_lbmpy| = "
                  f"{r['tensor_vs_lbmpy']:.2%} (Frobenius): "
                  + ("within" if worst <= 0.05 else "outside") + " the 5% aimed at."]
        if r.get("shared_cores"):
            L += ["", "Other jobs shared the cores during porosph's run of this sample: its "
                  "wall time is an upper bound."]
        if r.get("lbmpy_shared_cores"):
            L += ["", "A one-thread job shared the cores during lbmpy's run of this sample: "
                  "lbmpy's wall time is an upper bound."]
        if "exact_distance_kxx" in r:
            P = np.array(ps["tensor"], float)
            kx, kh = r["exact_distance_kxx"], r["halfway_kxx"]
            L += ["", "The wall estimate, force along x, against the run with the pack's exact "
                  "signed distance at the same voxel centres (porosph.analysis.samples."
                  "pack_signed_distance: exact in the pore, the deepest grain's depth in the "
                  f"solid): exact distance k_xx = {kx:.4g} m^2"
                  + (f" ({_pc(kx / r['lbmpy_tensor'][0][0] - 1)} from lbmpy)"
                     if "lbmpy_tensor" in r else "")
                  + f"; smooth wall {_pc(P[0, 0] / kx - 1)}, half-way wall "
                  f"{_pc(kh / kx - 1)} from it."]
        coarse = _load("pack")
        if part == "pack_fine" and coarse and "lbmpy_tensor" in r \
                and "lbmpy_tensor" in coarse["rows"]["pack"]:
            c = coarse["rows"]["pack"]
            Pc = np.array(c["porosph"]["tensor"], float)
            Kc, K = np.array(c["lbmpy_tensor"], float), np.array(r["lbmpy_tensor"], float)
            P = np.array(ps["tensor"], float)
            L += ["", f"The same sample (same grains, {s['n']}^3 voxels of half the size) against "
                  f"{c['sample']['n']}^3: porosph's diagonal moves by "
                  + ", ".join(_pc(P[i, i] / Pc[i, i] - 1) for i in range(3))
                  + ", lbmpy's by " + ", ".join(_pc(K[i, i] / Kc[i, i] - 1) for i in range(3))
                  + "; the gap between them goes from "
                  + ", ".join(_pc(v) for v in c["diagonal_vs_lbmpy"]) + " to "
                  + ", ".join(_pc(v) for v in r["diagonal_vs_lbmpy"])
                  + "."]
            dp = [P[i, i] / Pc[i, i] - 1 for i in range(3)]
            dk = [K[i, i] / Kc[i, i] - 1 for i in range(3)]
            if all(a < 0 and b < 0 and a < b for a, b in zip(dp, dk)):
                L += ["Both fall with the resolution, porosph faster: the gap at "
                      f"{c['sample']['n']}^3 is mostly what grains of {c['sample']['radius']:g} "
                      "voxels of radius cost porosph, the wall's share of it given above."]
        if part == "anisotropic" and "lbmpy_tensor" in r:
            stretch = int(np.argmax(s["semi_axes"]))
            def tilt(T):                 # degrees between the largest principal axis and it
                w, V = np.linalg.eigh(0.5 * (T + T.T))
                return float(np.degrees(np.arccos(min(1.0, abs(V[stretch, -1])))))
            P = np.array(ps["tensor"], float)
            K = np.array(r["lbmpy_tensor"], float)
            order = lambda T: "".join("xyz"[i] for i in np.argsort(-np.diag(T)))
            L += ["", f"The grains are stretched along {'xyz'[stretch]}: the largest principal "
                  f"value lies {tilt(P):.1f} degrees from {'xyz'[stretch]} (lbmpy: "
                  f"{tilt(K):.1f}), and the diagonal ranks {order(P)} (lbmpy: {order(K)}); "
                  "the two others, across the grains, differ by "
                  f"{_pc(ps['principal'][1] / ps['principal'][2] - 1)} (lbmpy: "
                  f"{_pc(r['lbmpy_principal'][1] / r['lbmpy_principal'][2] - 1)})."]
        pd = ps["principal_directions"]
        L += ["", "porosph's principal directions (rows, largest value first): "
              + "; ".join("(" + ", ".join(f"{x:+.3f}" for x in v) + ")" for v in pd) + ".", ""]
    d = _load("fiberform")
    if d:
        L += ["## FiberForm micro-CT scan", "",
              "../shared/ct/fiberform_100.tif: 100^3 voxels of 1.3 um, grey values 90-255 "
              "solid unless a row says otsu; the rows at 3 voxels per particle use the first "
              "99^3 voxels (a multiple of 3). Mirror flow: the sample reflected along each "
              "solve's flow axis (200 x 100 x 100 voxels per solve).", "",
              "| row | voxels per particle | threshold | faces | wall | porosity | connected | "
              "fluid particles | k_xx | k_yy | k_zz | k_xy | k_xz | k_yz | symmetry error | "
              "wall s | peak GiB |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for name, r in d["rows"].items():
            if name.startswith("lbmpy"):
                continue
            g, ps = r["geometry"], r["porosph"]
            P = np.array(ps["tensor"], float)
            faces = "mirrored along flow" if g.get("mirror") else "periodic"
            L.append(f"| {name} | {g['voxels_per_particle']} | {g['threshold']} | {faces} | "
                     f"{_wall(r)} | "
                     f"{ps['porosity']:.4f} | {ps['connected_porosity']:.4f} | "
                     f"{ps['n_fluid']:,} | {P[0, 0]:.4g} | {P[1, 1]:.4g} | {P[2, 2]:.4g} | "
                     f"{P[0, 1]:.2g} | {P[0, 2]:.2g} | {P[1, 2]:.2g} | "
                     f"{_mt(ps['symmetry_error'])} | {ps['wall_s']:.0f}"
                     + (" (shared)" if r.get("shared_cores") else "") + " | "
                     f"{ps['peak_rss_bytes'] / 2**30:.2f} |")
        if any(r.get("shared_cores") for r in d["rows"].values()):
            L += ["", "(shared): a one-thread job shared the cores for part of that row's run: "
                  "its wall time is an upper bound."]
        if "lbmpy" in d["rows"]:
            lb = d["rows"]["lbmpy"]
            cols = lb["columns"]
            L += ["", "lbmpy on the same voxels (threshold 90, closed pockets made solid as "
                  "porosph does, periodic): "
                  + ", ".join(f"k_{a}{a} = {cols[a]['xyz'.index(a)]:.4g} m^2 "
                              f"({next(x for x in lb['runs'] if x['direction'] == a)['steps']}"
                              f" steps, {next(x for x in lb['runs'] if x['direction'] == a)['wall_s']:.0f} s)"
                              for a in cols)
                  + f"; peak {lb['peak_rss_bytes'] / 2**30:.2f} GiB (serial, lbmpy's default)"
                  + ("; measured in an earlier run of this part, on the same voxels and "
                     "machine (lbmpy does not read porosph's wall)" if lb.get("earlier_run")
                     else "") + "."]
            if "lbmpy_2threads" in d["rows"]:
                l2 = d["rows"]["lbmpy_2threads"]
                L.append(f"With its kernels compiled for OpenMP on 2 threads: k_xx = "
                         f"{l2['columns']['x'][0]:.4g} m^2, {l2['runs'][0]['steps']} steps, "
                         f"{l2['runs'][0]['wall_s']:.0f} s.")
        L += [""] + _fiberform_findings(d["rows"])
        L.append("")
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text("\n".join(L) + "\n")
    print(f"wrote {DOC}")


if __name__ == "__main__":
    main()

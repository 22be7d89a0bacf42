"""Configuration: YAML or dict -> validated, fully resolved nested dict.

Every error names the source (file), the dotted key path, the value and what is allowed
(porosph.schema). The schema is assembled from the registered plugins, so a third-party kernel,
boundary model or geometry source declares its own options and gets the same checks.
"""
from __future__ import annotations

import copy
from pathlib import Path

from porosph.plugins import CATEGORIES, get_manager
from porosph.schema import (_REQUIRED, ConfigError, Field, _fail, _tname,  # noqa: F401
                            in_range, positive, short_repr, validate_mapping)


# --------------------------------------------------------------------------------------------
# The case schema (`porosph run CONFIG.yaml`)
# --------------------------------------------------------------------------------------------

def _component_field(category: str, default: str):
    # A component is a name or a mapping {type: name, option: value, ...}; resolved in resolve().
    return Field((str, dict), default, doc=f"{category} name or mapping with 'type'")


def case_schema() -> dict:
    return {
        "dimension": Field(int, 2, choices=(2, 3), doc="spatial dimension"),
        "geometry": Field(dict, doc="geometry source: mapping with 'type' and its options"),
        "resolution": Field((int, type(None)), None, check=lambda v: 4 <= v <= 100_000,
                            allowed="in [4, 100000]",
                            doc="particles across the geometry's reference length (required, "
                                "except for a geometry whose image sets it: ct)"),
        "fluid": _fluid_schema(),
        "cull_solids": Field(bool, True, doc="skip solid particles farther than the kernel "
                             "support from the pore space (they never interact)"),
        "scheme": Field(str, "morris1997", doc="named recipe of default components"),
        "kernel": Field((str, dict, type(None)), None,
                        doc="kernel name or mapping; null or auto: the scheme's measured "
                            "choice for the mode that runs (morris1997: wendland_c2 with "
                            "fixed particles and with moving ones; docs/choices.md)"),
        "boundary": Field((str, dict, type(None)), None,
                          doc="boundary model name or mapping; null or auto: the scheme's "
                              "measured choice for the mode that runs (morris1997: mirror with "
                              "fixed particles, morris with moving ones; docs/choices.md)"),
        "integrator": Field((str, dict, type(None)), None, doc="integrator name or mapping"),
        "eos": Field((str, dict, type(None)), None, doc="equation of state name or mapping"),
        "viscous_eta": Field(float, 1.0e-4, check=lambda v: 0 < v < 1, allowed="in (0, 1)",
                             doc="eta^2 = viscous_eta * h^2 in the Morris viscous denominator"),
        "transport_velocity": Field(str, "auto", choices=("auto", "on", "off"),
                                    doc="moving particles (dynamic mode): on moves them with "
                                        "the transport velocity of Adami, Hu & Adams (2013), "
                                        "the velocity plus a background pressure's push "
                                        "towards an even arrangement, with its stress in the "
                                        "momentum equation; off with the velocity (Morris "
                                        "1997); auto: on (docs/choices.md). Fixed particles "
                                        "do not move: no effect there"),
        "transport_correction": Field(str, "none", choices=("none", "stress", "advective"),
                                      doc="the transport velocity's term in the momentum "
                                          "equation: none; stress, Adami, Hu & Adams' "
                                          "div(rho v (vt - v)) / rho; advective, "
                                          "((vt - v) . grad) v; none by measurement "
                                          "(docs/choices.md, 'Transport velocity')"),
        "transport_pressure": Field(float, 1.0, **in_range(
            1e-6, 100.0, "the background pressure p_b that pushes the transport velocity, "
                         "over rho0 c^2 (Adami, Hu & Adams 2013 take p_b = rho0 c^2); it "
                         "acts on the particles' motion only, unlike eos.background")),
        "time_step": _time_step_schema(),
        "run": _run_schema(),
        "output": _output_schema(),
    }


def _fluid_schema() -> dict:
    return {
        "density": Field(float, 1000.0, **in_range(1e-6, 1e6, "rest density rho0, kg/m^3")),
        "dynamic_viscosity": Field(float, 1.0e-3, **in_range(1e-10, 1e10,
                                                              "dynamic viscosity mu, Pa s")),
        "body_force": Field(list, doc="volume force per unit mass along each axis, m/s^2"),
        "sound_speed": Field((float, type(None)), None, **in_range(1e-12, 1e12,
            "artificial sound speed c, m/s; null: Morris 1997 rule")),
        "reynolds": Field((float, type(None)), None, **in_range(1e-12, 1e6,
            "target Reynolds number: sets |body_force| from the geometry's a-priori "
            "permeability (body_force then gives the direction)")),
        "density_variation": Field(float, 0.01, check=lambda v: 1e-6 <= v < 0.2,
                                   allowed="in [1e-6, 0.2)",
                                   doc="target relative density variation delta of the "
                                       "sound-speed rule"),
    }


def _time_step_schema() -> dict:
    return {
        "dt": Field((float, type(None)), None, **in_range(1e-20, 1e6, "fixed time step, s")),
        "cfl": Field(float, 0.25, **in_range(1e-6, 10, "dt <= cfl h / c (Morris 1997)")),
        "viscous": Field(float, 0.125, **in_range(1e-6, 10,
                                                  "dt <= viscous h^2 / nu (Morris 1997)")),
        "force": Field(float, 0.25, **in_range(1e-6, 10,
                                               "dt <= force sqrt(h / |f|) (Morris 1997)")),
        "split_step": Field(str, "auto", choices=("auto", "on", "off"),
                            doc="off: one pass per step gives the velocity and density "
                                "rates, so the acoustic pair (v, rho) is stepped by "
                                "forward Euler, stable while dt c^2 / nu stays below "
                                "about 1; on: the density is advanced from the "
                                "new velocities (symplectic Euler on fixed particles, "
                                "the density drifted with the positions for moving "
                                "ones), stable to the CFL limit, one more density-only "
                                "pass per step; auto: on where dt c^2 / nu > 0.75"),
        "damping": Field(float, 1.0, check=lambda v: 1e-6 <= v < 2, allowed="in [1e-6, 2)",
                         doc="dt <= damping / max_i lambda_i, lambda_i the diagonal of the "
                             "viscous operator with the wall factors (explicit stability "
                             "needs dt lambda < 2); binds near curved walls"),
    }


def _axes_ok(v):
    return len(v) > 0 and len(set(v)) == len(v) and all(a in ("x", "y", "z") for a in v)


def _run_schema() -> dict:
    return {
        "mode": Field(str, "auto", choices=("auto", "dynamic", "creeping", "eulerian"),
                      doc="dynamic: Lagrangian SPH (particles move with the flow); "
                          "creeping: Stokes limit Re -> 0, particles fixed at their "
                          "lattice sites, pairs from the lattice stencil; eulerian: "
                          "particles fixed as in creeping, with the advection terms "
                          "(v . grad) v and v . grad rho (Navier-Stokes at finite Re); "
                          "auto: creeping when the a-priori Reynolds number is at most "
                          "run.creeping_reynolds, else eulerian while the a-priori cell "
                          "Reynolds number is at most run.eulerian_cell_reynolds, else "
                          "dynamic (docs/theory.md)"),
        "eulerian_cell_reynolds": Field(float, 8.0, **positive(
            "a-priori cell Reynolds number U_peak h / nu up to which auto mode picks the "
            "eulerian mode (measured within 1% of the steady Navier-Stokes FEM up to 13 on "
            "cylinder arrays, where moving particles went unstable at 2.4; docs/choices.md); "
            "an eulerian run whose measured value exceeds it warns")),
        "creeping_reynolds": Field(float, 0.1, **positive(
            "Reynolds number up to which a flow counts as creeping: auto mode picks "
            "creeping below it, and a run whose measured Re exceeds it warns that "
            "inertia matters")),
        "start_from": Field((str, type(None)), None,
                            doc="coarse-to-fine start: a finished run's output directory "
                                "(final.vtu + summary.json) of the same geometry, whose "
                                "velocity and pressure are interpolated onto this run's "
                                "particles (Shepard kernel average)"),
        "directions": Field((list, type(None)), None, item_type=str, check=_axes_ok,
                            allowed="a list of distinct axes among x, y, z",
                            doc="the permeability tensor: one solve per listed axis, the force "
                                "along it with the same magnitude (fluid.reynolds or "
                                "|fluid.body_force|); null: one solve along fluid.body_force"),
        "stop": Field(str, "steady", choices=("steady", "end_time", "steps"),
                      doc="stop criterion"),
        "tolerance": Field(float, 1.0e-5, **in_range(1e-15, 1,
            "steady when |dU/dt| * window / |U| < tolerance")),
        "extrapolate": Field(bool, False, doc="transient extrapolation: fit the approach "
                             "U(t) = U_inf + A exp(-t/tau) to three samples one window "
                             "apart (Aitken), stop when U_inf changes by less than "
                             "tolerance per window, report k from U_inf with an error "
                             "estimate (docs/theory.md)"),
        "window": Field((float, type(None)), None, **in_range(1e-20, 1e12,
            "steady-state window, s; null: 0.05 l^2 / nu of the geometry")),
        "end_time": Field((float, type(None)), None, **in_range(1e-20, 1e12, "simulated time, s")),
        "snapshots": Field(list, [], item_type=float,
                           check=lambda v: all(0 <= t <= 1e12 for t in v),
                           allowed="a list of times in [0, 1e12] s",
                           doc="times (s) at which to keep the fluid state in the Result"),
        "max_time": Field((float, type(None)), None, **in_range(1e-20, 1e12,
            "give up on steady state after this simulated time, s")),
        "max_steps": Field(int, 2_000_000, check=lambda v: 1 <= v <= 10**15,
                           allowed="in [1, 1e15]"),
        "chunk_steps": Field((int, type(None)), None,
                             check=lambda v: 1 <= v <= 10**9, allowed="in [1, 1e9]",
                             doc="steps per compiled chunk between Python work"),
        "checkpoint_seconds": Field(float, 120.0, **positive(
            "wall seconds between checkpoints")),
        "progress_seconds": Field(float, 10.0, **positive("wall seconds between progress lines")),
        "threads": Field((int, type(None)), None, check=lambda v: 1 <= v <= 2**16,
                         allowed="in [1, 65536]",
                         doc="numba threads; null: all cores allowed to this process"),
        "precision": Field(str, "float64", choices=("float64", "float32"),
                           doc="storage of the fluid fields (velocity, density, pressure, "
                               "accelerations); pair sums accumulate in float64 and "
                               "positions stay float64. float32 measured no faster and "
                               "less accurate in transients "
                               "(docs/benchmarks/engine_precision.md)"),
        "max_density_deviation": Field(float, 0.2, **positive(
            "stop as unstable when max |rho - rho0| / rho0 exceeds this")),
        "solver": Field(str, "auto", choices=("auto", "march", "steady"),
                        doc="march: time marching to the stop criterion; steady: the creeping "
                            "mode's equations linearised about rest and solved by "
                            "preconditioned restarted GMRES, and the eulerian mode's by "
                            "Newton steps of the same solve (porosph.solvers.steady, "
                            "docs/steady_solver.md); auto: steady for a creeping run to steady "
                            "state with mirror walls whose march is expected to take at least "
                            "1,250 steps, that has at least 5,000 fluid particles or whose "
                            "geometry is an image (where the "
                            "steady solver is faster, docs/benchmarks/steady_scaling.md) and "
                            "whose steady solver takes at most half the available memory; "
                            "march otherwise (the choice and its reason are in the run header "
                            "and summary.json plan.solver_reason)"),
        "steady_max_iterations": Field(int, 3000, check=lambda v: 1 <= v <= 10000,
                                       allowed="in [1, 10000]",
                                       doc="the steady solver's Krylov iterations at most "
                                           "(each one rate evaluation)"),
        "steady_restart": Field(int, 100, check=lambda v: 2 <= v <= 10000,
                                allowed="in [2, 10000]",
                                doc="the steady solver's GMRES restart length: its Krylov basis "
                                    "holds this many + 1 vectors of (d + 1) values per particle"),
        "stability_periods": Field(float, 0.0, **in_range(0, 1e6,
            "eulerian mode with the steady solver: test the steady state's stability by "
            "marching it, perturbed, for at most this many advective times l / U (0: no "
            "test); an unstable one is marched on into the unsteady flow, whose time "
            "averages the run reports (porosph.solvers.stability, docs/steady_solver.md)")),
        "unsteady_periods": Field(float, 100.0, **in_range(1, 1e6,
            "advective times l / U of the march past an unstable steady state "
            "(run.stability_periods); the run reports the averages over its second half")),
        "steady_check_every": Field(int, 10, check=lambda v: 1 <= v <= 10**9,
                                    allowed="in [1, 1e9]",
                                    doc="iterations between the steady solver's k checks"),
    }


def _output_schema() -> dict:
    return {
        "vtu": Field(bool, True, doc="write final.vtu (the particles)"),
        "vti": Field(bool, True, doc="write final.vti in the fixed-particle modes: velocity, "
                                    "speed, pressure and the pore mask on the particle "
                                    "lattice as a VTK image (for a voxel image at one voxel "
                                    "per particle, the voxel grid)"),
        "profile": Field(bool, True, doc="write profile.csv where the geometry defines one"),
    }


def load_yaml(path) -> dict:
    import yaml
    p = Path(path)
    try:
        kind = "file" if p.is_file() else "folder" if p.is_dir() else "other" if p.exists() \
            else None
        text = p.read_text(encoding="utf-8") if kind == "file" else None
    except UnicodeDecodeError as e:
        raise ConfigError(f"{p}: not UTF-8 text ({e}); a config is a YAML text file") from None
    except (OSError, ValueError) as e:     # unreadable, a name too long, a NUL in the name
        raise ConfigError(f"{p}: cannot be read ({type(e).__name__}: {e})") from None
    if kind is None:
        raise ConfigError(f"{p}: file not found")
    if kind != "file":
        raise ConfigError(f"{p}: is a {'folder' if kind == 'folder' else 'device or special file'}"
                          ", not a YAML file")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"{p}: not valid YAML: {e}") from None
    except (ValueError, TypeError, OverflowError, RecursionError) as e:
        # what PyYAML's constructors raise beyond YAMLError: an integer of more than 4300
        # digits (Python's limit), nesting deeper than the recursion limit
        raise ConfigError(f"{p}: not valid YAML: {type(e).__name__}: "
                          f"{str(e)[:200]}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: top level must be a mapping of config keys")
    return data


def load_config(source, overrides: dict | None = None) -> dict:
    """Load and fully resolve a case config from a YAML path or a dict.

    Returns a new nested dict in which every key has a value (defaults filled in) and every
    component is a mapping ``{"type": name, options...}`` with its options validated.
    """
    if isinstance(source, (str, Path)):
        src = str(source)
        data = anchor_paths(load_yaml(source), Path(source).parent)
    else:
        src = None
        data = copy.deepcopy(source)
    if overrides:
        for k, v in overrides.items():
            try:
                set_dotted(data, k, v)
            except ConfigError as e:
                raise ConfigError(f"{src + ': ' if src else ''}override (--set) {e}") from None
    return resolve(data, src)


def anchor_paths(data, folder: Path):
    """A relative ``geometry.path`` (an image) of a config read from a file is relative to
    that file's folder, not to the working directory: a config and its image move together.
    Absolute paths are kept."""
    g = data.get("geometry") if isinstance(data, dict) else None
    if isinstance(g, dict) and isinstance(g.get("path"), str) and g["path"]:
        p = Path(g["path"]).expanduser()
        g["path"] = str(p if p.is_absolute() else Path(folder).resolve() / p)
    return data


def set_dotted(d: dict, key: str, value):
    """``d[a][b][c] = value`` for ``key = "a.b.c"``; a missing or null level becomes a mapping,
    any other non-mapping on the way is refused (ConfigError naming the key)."""
    if not isinstance(key, str) or not key or "" in key.split("."):
        raise ConfigError(f"key {short_repr(key)}: must be a dotted config key, e.g. "
                          "fluid.density")
    parts = key.split(".")
    for i, p in enumerate(parts[:-1]):
        if d.get(p) is None:
            d[p] = {}
        elif not isinstance(d[p], dict):
            where = ".".join(parts[:i + 1])
            raise ConfigError(f"key '{key}': {where} = {short_repr(d[p])} is not a mapping, so "
                              f"it has no key '{parts[i + 1]}'" + (
                                  f" (write {where} as a mapping, e.g. {{type: {d[p]}, ...}})"
                                  if isinstance(d[p], str) else ""))
        d = d[p]
    d[parts[-1]] = value


def resolve(data: dict, src: str | None = None) -> dict:
    pm = get_manager()
    cfg = validate_mapping(data, case_schema(), "", src)
    dim = cfg["dimension"]
    bf = cfg["fluid"]["body_force"]
    if len(bf) != dim:
        _fail(src, "fluid.body_force", bf, f"must be a list of {dim} numbers (one per axis, dimension = {dim})")
    if not any(abs(b) > 0 for b in bf):
        _fail(src, "fluid.body_force", bf, "must be non-zero along at least one axis")
    if not 1e-30 <= max(abs(b) for b in bf) <= 1e30:
        _fail(src, "fluid.body_force", bf, "its largest component must be in [1e-30, 1e30] "
              "m/s^2 (with fluid.reynolds only its direction counts)")
    dirs = cfg["run"]["directions"]
    if dirs and any("xyz".index(a) >= dim for a in dirs):
        _fail(src, "run.directions", dirs, f"a {dim}D case has the axes "
              + ", ".join("xyz"[:dim]))

    scheme = pm.lookup("scheme", cfg["scheme"], src=src, key="scheme")
    for cat in ("kernel", "boundary", "integrator", "eos"):
        spec = cfg[cat] if cfg[cat] is not None else scheme.defaults[cat]
        cfg[cat] = resolve_component(pm, cat, spec, src, scheme)

    geo = cfg["geometry"]
    gtype = geo.get("type")
    if gtype is None:
        _fail(src, "geometry", geo, "needs a 'type'; registered: "
              + ", ".join(pm.names("geometry")))
    gspec = pm.lookup("geometry", gtype, src=src, key="geometry.type")
    gopts = validate_mapping({k: v for k, v in geo.items() if k != "type"},
                             gspec.params, "geometry", src)
    cfg["geometry"] = {"type": gspec.name, **gopts}
    if cfg["resolution"] is None and not getattr(gspec.cls, "image_resolution", False):
        raise ConfigError(f"{src + ': ' if src else ''}missing required key 'resolution' "
                          "(particles across the geometry's reference length)")
    gspec.cls.check_config(cfg, src)
    if cfg["run"]["stop"] == "end_time" and cfg["run"]["end_time"] is None:
        _fail(src, "run.end_time", None, "is required when run.stop is 'end_time'")
    return cfg


def config_of_objects(scene, fluid, scheme="morris1997", kernel=None, boundary=None, eos=None,
                      integrator=None, run=None, time_step=None, output=None,
                      viscous_eta=None) -> dict:
    """The resolved config of a case built from objects (a Scene, a Fluid, component names or
    mappings). A geometry object that is not registered keeps its own description; everything
    else is validated (the box stands in for it: it has no cross-key checks of its own)."""
    raw = {"dimension": scene.dim, "geometry": scene.geometry.describe(),
           "resolution": scene.resolution,
           "fluid": {"density": fluid.density, "dynamic_viscosity": fluid.dynamic_viscosity,
                     "body_force": list(fluid.body_force), "sound_speed": fluid.sound_speed,
                     "density_variation": fluid.density_variation, "reynolds": fluid.reynolds},
           "scheme": scheme, "kernel": kernel, "boundary": boundary, "eos": eos,
           "integrator": integrator, "run": run or {}, "time_step": time_step or {},
           "output": output or {}}
    if viscous_eta is not None:
        raw["viscous_eta"] = viscous_eta
    if scene.geometry.name in get_manager().names("geometry"):
        return resolve(raw)
    geo = raw.pop("geometry")
    raw["geometry"] = {"type": "box", "size": 1.0}
    cfg = resolve(raw)
    cfg["geometry"] = geo
    return cfg


def resolve_component(pm, category, spec, src, scheme=None):
    key = category
    if isinstance(spec, str):
        name, opts = spec, {}
    else:
        if "type" not in spec:
            _fail(src, key, spec, "a mapping needs 'type'; registered: "
                  + ", ".join(pm.names(category)))
        name = spec["type"]
        opts = {k: v for k, v in spec.items() if k != "type"}
    if name == "auto" and scheme is not None and category in scheme.mode_defaults:
        # chosen for the mode that runs (porosph.plan.choose_components), which needs the scene
        if opts:
            _fail(src, key, spec, f"'auto' takes no options (it picks the {category} for the "
                  "mode that runs); name the component to set options, e.g. {type: "
                  f"{scheme.mode_defaults[category]['fixed']}, ...}}")
        return {"type": "auto"}
    comp = pm.lookup(category, name, src=src, key=f"{key}" if isinstance(spec, str)
                     else f"{key}.type")
    schema = dict(comp.params)
    if category == "kernel":
        default_h = comp.h_over_dx
        if scheme is not None and comp.name in scheme.h_over_dx:
            default_h = scheme.h_over_dx[comp.name]
        schema["h_over_dx"] = Field(float, default_h, check=lambda v: 0.5 <= v <= 4,
                                    allowed="in [0.5, 4]", doc="smoothing length h / dx")
    if scheme is not None and category in scheme.options and comp.name == scheme.defaults[category]:
        for k, v in scheme.options[category].items():
            if k in schema:
                schema[k] = Field(schema[k].type, v, schema[k].check, schema[k].allowed,
                                  schema[k].doc, schema[k].choices)
    out = validate_mapping(opts, schema, key, src)
    return {"type": comp.name, **out}


def schema_markdown() -> str:
    """Markdown reference of every case key (``porosph schema``), components included."""
    lines = ["# Case configuration reference (generated by `porosph schema`)", "",
             "| key | type | default | allowed / meaning |", "|---|---|---|---|"]

    def walk(schema, prefix):
        for k, f in schema.items():
            path = f"{prefix}{k}"
            if isinstance(f, dict):
                walk(f, path + ".")
                continue
            default = "required" if f.required else repr(f.default)
            allowed = f.allowed or (", ".join(map(str, f.choices)) if f.choices else "")
            lines.append(f"| `{path}` | {_tname(f.type if isinstance(f.type, tuple) else (f.type,))}"
                         f" | {default} | {' '.join(x for x in (allowed, f.doc) if x)} |")
    walk(case_schema(), "")
    pm = get_manager()
    for cat in CATEGORIES:
        if cat == "scheme":
            continue
        lines += ["", f"## {cat} options", ""]
        for name in pm.names(cat):
            spec = pm.lookup(cat, name)
            params = dict(spec.params)
            if cat == "kernel":
                params["h_over_dx"] = Field(float, spec.h_over_dx, doc="smoothing length h / dx")
            opts = ", ".join(f"`{k}` ({'required' if p.default is _REQUIRED else f'default {p.default!r}'}"
                             f"{': ' + p.doc if p.doc else ''})"
                             for k, p in params.items()) or "no options"
            lines.append(f"- `{name}`: {getattr(spec, 'description', '')}. Options: {opts}")
    return "\n".join(lines) + "\n"

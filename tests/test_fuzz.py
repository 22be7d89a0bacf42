"""Bad input is refused with porosph's ConfigError, never another exception (issue 19).

Property tests mutate the valid configs and studies of examples/ (delete keys, values of every
YAML type, non-finite and extreme numbers, unknown keys, keys moved to another nesting level,
component and geometry types, study sweeps and bases) and pass each mutant, as a YAML file,
through what the command line does before anything runs. The regression tests below them pin
each failure that benchmarks/fuzz_inputs.py found, by the key its message must name.
"""
from __future__ import annotations

import copy
import math
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings, strategies as st

from porosph import ConfigError, load_config
from porosph.plugins import get_manager
from porosph.scene import Scene
from porosph.study import Study, plan_workers

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _seeds():
    cases, studies = [], []
    for p in sorted(EXAMPLES.glob("*.yaml")):
        data = yaml.safe_load(p.read_text())
        if "sweep" in data or "base" in data:
            if isinstance(data.get("base"), str):       # a study of a case file beside it
                from porosph.config import anchor_paths
                data["base"] = anchor_paths(yaml.safe_load((p.parent / data["base"])
                                                           .read_text()), p.parent)
            studies.append(data)
            if isinstance(data.get("base"), dict):
                cases.append(data["base"])
        else:
            cases.append(data)
    return cases, studies


CASES, STUDIES = _seeds()
TMP = Path(tempfile.mkdtemp(prefix="porosph-test-fuzz-"))
(TMP / "a_folder").mkdir(exist_ok=True)
(TMP / "case.yaml").write_text(yaml.safe_dump(CASES[0]))
(TMP / "list.yaml").write_text("[1, 2]\n")
(TMP / "binary.yaml").write_bytes(b"dimension: \xff\xfe\n")

NAMES = sorted({n for cat in ("kernel", "boundary", "integrator", "eos", "geometry", "scheme")
                for n in get_manager().names(cat)})
PATHS = ["", ".", "/", "a_folder", str(TMP / "a_folder"), "missing.yaml", "case.yaml",
         str(TMP / "case.yaml"), "list.yaml", "binary.yaml", "/dev/null", "/dev/zero",
         "x" * 300, "a\x00b"]
KEYS = ["type", "gap", "cell_size", "porosity", "radius", "lattice", "resolution", "fluid",
        "density", "body_force", "reynolds", "kernel", "boundary", "run", "stop", "tolerance",
        "h_over_dx", "cap", "product", "zip", "base", "sweep", "workers", "group", "file"]

numbers = st.one_of(
    st.integers(), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 4, 64, 10**30, 10**400, 0.0, -0.0, 5e-324, 1e-300, 1e300,
                     1.7976931348623157e308, math.nan, math.inf, -math.inf]))
scalars = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=8),
                    st.sampled_from(NAMES + PATHS + ["auto", "otsu", "flow", "1e-3", "nan",
                                                     "{resolution}", "{x}", ".."]),
                    st.dates(), st.binary(max_size=4))
keys = st.one_of(st.sampled_from(KEYS), st.text(max_size=5), st.integers(-2, 2), st.none())
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(keys, inner, max_size=3)), max_leaves=8)


def _fields():
    """(dotted key, Field) of the case schema and of every geometry's options."""
    from porosph.config import case_schema
    out = []

    def walk(schema, prefix):
        for k, f in schema.items():
            if isinstance(f, dict):
                walk(f, prefix + k + ".")
            else:
                out.append((prefix + k, f))
    walk(case_schema(), "")
    pm = get_manager()
    for g in ("plates", "cylinders", "lattice"):
        out += [(f"geometry.{k}", f) for k, f in pm.lookup("geometry", g).params.items()]
    return out


FIELDS = _fields()


def near(f):
    """Values a field nearly takes: its choices, its default, a number scaled from it."""
    d = 1.0 if f.required or not isinstance(f.default, (int, float)) or \
        isinstance(f.default, bool) or not f.default else f.default
    scaled = st.sampled_from([0.1, 10, 1e-6, 1e6, -1, 1e-300, 1e300]).map(
        lambda m: type(d)(d * m) if isinstance(d, float) else int(d * m))
    opts = [scaled, st.just(copy.deepcopy(f.default)) if not f.required else scaled]
    if f.choices:
        opts.append(st.sampled_from(f.choices))
    return st.one_of(*opts)


def _entries(tree, path=()):
    """(parent, key) of every entry of every mapping and list in the tree."""
    out = []
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) \
        if isinstance(tree, list) else ()
    for k, v in list(items):
        out.append((tree, k))
        out += _entries(v, path + (k,))
    return out


def _mappings(tree):
    return [tree] + [p[k] for p, k in _entries(tree) if isinstance(p[k], dict)]


def mutate(data, tree):
    """One mutation of ``tree`` (in place), drawn from ``data``."""
    op = data.draw(st.sampled_from(["delete", "replace", "number", "unknown", "move", "type",
                                    "near", "near", "near"]))
    entries = _entries(tree)
    if op == "near":
        key, f = data.draw(st.sampled_from(FIELDS))
        d = tree
        for p in key.split(".")[:-1]:
            if not isinstance(d.get(p), dict):
                d[p] = {"type": d[p]} if isinstance(d.get(p), str) else {}
            d = d[p]
        d[key.split(".")[-1]] = data.draw(near(f))
    elif op == "type":
        where = data.draw(st.sampled_from([m for m in (tree, tree.get("base"))
                                           if isinstance(m, dict)]))
        key = data.draw(st.sampled_from(["geometry", "kernel", "boundary", "integrator", "eos"]))
        new = data.draw(st.one_of(st.sampled_from(NAMES), values))
        if isinstance(where.get(key), dict) and data.draw(st.booleans()):
            where[key]["type"] = new
        else:
            where[key] = new if data.draw(st.booleans()) else {"type": new}
    elif op == "unknown" or not entries:
        data.draw(st.sampled_from(_mappings(tree)))[data.draw(keys)] = data.draw(values)
    else:
        parent, k = data.draw(st.sampled_from(entries))
        if op == "delete" and isinstance(parent, dict):
            del parent[k]
        elif op == "number":
            old = parent[k]
            scale = data.draw(st.sampled_from([0, -1, 1e-300, 1e-12, 1e12, 1e300, math.inf]))
            parent[k] = old * scale if isinstance(old, float) else data.draw(numbers)
        elif op == "move" and isinstance(parent, dict):
            v = parent.pop(k)
            data.draw(st.sampled_from(_mappings(tree)))[k] = v
        else:
            parent[k] = data.draw(values)


def write(name, tree):
    p = TMP / name
    p.write_text(yaml.safe_dump(tree, allow_unicode=True))
    return p


def check_case(path):
    """load_config, then (for a small case that is no ct volume) the Simulation that builds
    the particles; a ConfigError of load_config names the file."""
    from porosph.simulation import Simulation
    try:
        cfg = load_config(path)
    except ConfigError as e:
        assert str(path) in str(e), str(e)
        event("refused by load_config")
        return
    res = cfg["resolution"]
    if cfg["geometry"]["type"] == "ct" or res is None or res > 64:
        event("valid, too large or ct for the Simulation step")
        return
    scene = Scene.from_config(cfg)
    if math.prod(int(n) for n in scene.box(12 * scene.dx)[3]) > 300_000:
        event("valid, too large or ct for the Simulation step")
        return
    try:
        Simulation.from_config(cfg)
        event("accepted")
    except ConfigError:
        event("refused by Simulation")


def check_study(path):
    try:
        s = Study.from_yaml(path)
    except ConfigError as e:
        assert str(path) in str(e), str(e)
        event("refused")
        return
    event("accepted")
    ex = s.spec["executor"]
    plan_workers(len(s.cases), ex["workers"], ex["threads"])
    assert all(len(c.hash) == 12 for c in s.cases)


FUZZ = settings(max_examples=300, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@FUZZ
@given(seed=st.sampled_from(range(len(CASES))), data=st.data())
def test_mutated_configs_are_accepted_or_refused_with_config_error(seed, data):
    tree = copy.deepcopy(CASES[seed])
    for _ in range(data.draw(st.integers(1, 2))):
        mutate(data, tree)
    check_case(write("mutant.yaml", tree))


@FUZZ
@given(seed=st.sampled_from(range(len(STUDIES))), data=st.data())
def test_mutated_studies_are_accepted_or_refused_with_config_error(seed, data):
    tree = copy.deepcopy(STUDIES[seed])
    for _ in range(data.draw(st.integers(1, 2))):
        what = data.draw(st.sampled_from(["study", "base", "sweep", "sweep", "base path"]))
        if what == "base" and isinstance(tree.get("base"), dict):
            mutate(data, tree["base"])
        elif what == "sweep":
            sw = tree.setdefault("sweep", {})
            part = sw.setdefault(data.draw(st.sampled_from(["product", "zip"])), {}) \
                if isinstance(sw, dict) else None
            if isinstance(part, dict) and data.draw(st.booleans()):
                key, f = data.draw(st.sampled_from(FIELDS))
                part[key] = data.draw(st.lists(near(f), min_size=1, max_size=3))
            elif isinstance(part, dict):
                key = data.draw(st.one_of(st.sampled_from(
                    ["fluid.density", "geometry.gap", "kernel.h_over_dx", "fluid.body_force.0",
                     "geometry.type", "a.b", "", "resolution", "geometry.porosity"]), keys))
                part[key] = data.draw(st.one_of(st.lists(values, max_size=3), values))
        elif what == "base path":
            tree["base"] = data.draw(st.sampled_from(PATHS))
        else:
            mutate(data, tree)
    check_study(write("study.yaml", tree))


# --------------------------------------------------------------------------------------------
# Regressions: each failure class the fuzz benchmark found, refused naming its key
# --------------------------------------------------------------------------------------------

PLATES = {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3}, "resolution": 10,
          "fluid": {"body_force": [2e-4, 0.0]}}
LATTICE = {"dimension": 3, "resolution": 16, "fluid": {"body_force": [0.0, 0.0, 1.0],
                                                        "reynolds": 0.01},
           "geometry": {"type": "lattice", "lattice": "sc", "cell_size": 1e-3, "porosity": 0.6}}
CYLINDERS = {"dimension": 2, "resolution": 25, "fluid": {"body_force": [1.0, 0.0],
                                                          "reynolds": 0.01},
             "geometry": {"type": "cylinders", "cell_size": 0.1, "solid_fraction": 0.1}}


def changed(base, **kv):
    c = copy.deepcopy(base)
    for k, v in kv.items():
        d = c
        parts = k.split("__")
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = v
    return c


def refused(source, *fragments):
    """The ConfigError of load_config(source); every fragment appears in its message."""
    with pytest.raises(ConfigError) as e:
        load_config(source)
    msg = str(e.value)
    for f in fragments:
        assert f in msg, msg
    return msg


@pytest.mark.parametrize("key,value,named", [
    ("geometry", {"type": ["sc"]}, "geometry.type = ['sc']"),
    ("geometry", {"type": {"name": "plates"}}, "geometry.type"),
    ("kernel", {"type": ["wendland_c2"]}, "kernel.type"),
    ("boundary", {"type": {"a": 1}}, "boundary.type"),
    ("eos", {"type": 3}, "eos.type = 3"),
])
def test_a_type_that_is_not_a_name_is_refused(tmp_path, key, value, named):
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(changed(PLATES, **{key: value})))
    msg = refused(p, str(p), named, "must be a")
    assert "registered:" in msg


def test_lookup_of_an_unhashable_name_is_a_config_error():
    with pytest.raises(ConfigError, match=r"kernel\.type = \['x'\]: must be a kernel name"):
        get_manager().lookup("kernel", ["x"], key="kernel.type")


def test_unreadable_config_files_are_refused(tmp_path):
    refused(tmp_path, str(tmp_path), "is a folder")
    refused(tmp_path / "missing.yaml", "file not found")
    refused("/dev/zero", "/dev/zero", "device or special file")
    refused("x" * 300 + ".yaml", "cannot be read")
    refused("a\x00b.yaml", "file not found")
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"dimension: 2\n\xff\xfe\n")
    refused(bad, str(bad), "not UTF-8")
    bad.write_text("resolution: " + "9" * 5000 + "\n")        # Python's 4300-digit limit
    refused(bad, str(bad), "not valid YAML")
    bad.write_text("a: " + "[" * 3000 + "]" * 3000 + "\n")     # past the recursion limit
    refused(bad, str(bad), "not valid YAML")


@pytest.mark.parametrize("key,value,named", [
    ("fluid__density", 10**400, "fluid.density"),              # int beyond the float range
    ("fluid__body_force", [math.inf, 0.0], "fluid.body_force[0]"),
    ("fluid__body_force", [10**400, 0.0], "fluid.body_force[0]"),
    ("fluid__body_force", [1e-200, 0.0], "fluid.body_force"),  # |f| underflows to 0
    ("fluid__body_force", [1e200, 0.0], "fluid.body_force"),
    ("geometry__gap", 1e200, "geometry.gap"),                  # gap**2 overflowed
    ("geometry__gap", 1e-300, "geometry.gap"),                 # dx = 0: ZeroDivisionError
    ("geometry__length", 1e300, "geometry.length"),
    ("fluid__density_variation", 5e-324, "fluid.density_variation"),
    ("fluid__dynamic_viscosity", 1e-320, "fluid.dynamic_viscosity"),
    ("fluid__density", 1e300, "fluid.density"),
    ("fluid__sound_speed", 5e-324, "fluid.sound_speed"),
    ("time_step__cfl", 2.5e299, "time_step.cfl"),              # OverflowError in make_plan
    ("time_step__force", 5e-324, "time_step.force"),           # int(inf) in default_chunk
    ("time_step__viscous", 1e-300, "time_step.viscous"),
    ("time_step__damping", 5e-324, "time_step.damping"),
    ("time_step__dt", 5e-324, "time_step.dt"),
    ("run__tolerance", 5e-324, "run.tolerance"),               # plan.expected_steps
    ("run__snapshots", [1e300], "run.snapshots"),
    ("run__end_time", 1e300, "run.end_time"),
    ("run__max_steps", 10**30, "run.max_steps"),
    ("run__steady_max_iterations", 10**9, "run.steady_max_iterations"),
    ("resolution", 10**400, "resolution"),
    ("run__directions", ["z"], "run.directions"),
])
def test_extreme_numbers_are_refused_with_a_range(tmp_path, key, value, named):
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(changed(PLATES, **{key: value})))
    refused(p, str(p), named)


@pytest.mark.parametrize("base,key,value,named", [
    (LATTICE, "geometry__cell_size", 1e-303, "geometry.cell_size"),   # force_for_reynolds / 0
    (LATTICE, "geometry__radius_over_cell", 1e-300, "geometry.radius_over_cell"),
    (LATTICE, "geometry__radius_over_cell", 1e-5, "geometry.radius_over_cell"),
    (CYLINDERS, "geometry__height", 5e-324, "geometry.height"),      # ZeroDivisionError
    (CYLINDERS, "geometry__solid_fraction", 1e-300, "geometry.solid_fraction"),
    (CYLINDERS, "geometry__cell_size", 1e300, "geometry.cell_size"),
])
def test_geometries_refuse_what_their_formulas_cannot_represent(tmp_path, base, key, value,
                                                                 named):
    cfg = changed(base, **{key: value})
    if key.endswith("radius_over_cell"):
        cfg["geometry"].pop("porosity")
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(cfg))
    refused(p, str(p), named)


def test_overlapping_cylinders_are_refused_at_validation_naming_the_file(tmp_path):
    cfg = changed(CYLINDERS)
    cfg["geometry"] = {"type": "cylinders", "cell_size": 1e-3, "radius": 0.6e-3}
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(cfg))
    refused(p, str(p), "overlap")


def test_ct_mirror_axes_are_whole_axis_names():
    cfg = {"dimension": 3, "fluid": {"body_force": [1.0, 0.0, 0.0]},
           "geometry": {"type": "ct", "path": "x.tif", "voxel_size": 1e-5, "threshold": 1,
                        "mirror": ["xy"]}}
    refused(cfg, "geometry.mirror")


def test_list_items_of_int_lists_are_not_booleans():
    cfg = {"dimension": 3, "fluid": {"body_force": [1.0, 0.0, 0.0]},
           "geometry": {"type": "ct", "path": "x.tif", "voxel_size": 1e-5,
                        "solid_labels": [True]}}
    refused(cfg, "geometry.solid_labels[0]")


def study_file(tmp_path, **kw):
    spec = copy.deepcopy(STUDIES[0])
    for k, v in kw.items():
        if v is None:
            spec.pop(k, None)
        else:
            spec[k] = v
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(spec))
    return p


def study_refused(p, *fragments):
    with pytest.raises(ConfigError) as e:
        Study.from_yaml(p)
    msg = str(e.value)
    assert str(p) in msg, msg
    for f in fragments:
        assert f in msg, msg
    return msg


@pytest.mark.parametrize("fluid", [3.5, [1, 2], "water"])
def test_sweep_into_a_base_value_that_is_not_a_mapping(tmp_path, fluid):
    base = changed(CYLINDERS, fluid=fluid)
    p = study_file(tmp_path, base=base, sweep={"product": {"fluid.density": [1000.0]}},
                   case_name=None)
    study_refused(p, "sweep key 'fluid.density'", "fluid = ", "is not a mapping")


def test_sweep_into_a_null_base_value_makes_it_a_mapping(tmp_path):
    p = study_file(tmp_path, base=changed(CYLINDERS, fluid=None),
                   sweep={"product": {"fluid.density": [1000.0]}}, case_name=None)
    study_refused(p, "fluid.body_force")           # fluid is {density: 1000}: no force


def test_sweep_into_a_list_item_and_bad_sweep_keys(tmp_path):
    p = study_file(tmp_path, sweep={"product": {"fluid.body_force.0": [1.0]}}, case_name=None)
    study_refused(p, "fluid.body_force", "is not a mapping")
    for key in (1, None, "", "fluid.", "a..b"):
        p = study_file(tmp_path, sweep={"product": {key: [1.0]}}, case_name=None)
        study_refused(p, "sweep.product", "dotted config key")


@pytest.mark.parametrize("base,fragment", [
    ("", "base = ''"), (".", "is a folder"), ("/dev/zero", "device or special file"),
    ("missing.yaml", "file not found"), ("x" * 300, "cannot be read"),
    ("a\x00b", "file not found")])
def test_study_base_paths_that_cannot_be_read(tmp_path, base, fragment):
    study_refused(study_file(tmp_path, base=base), "base", fragment)


def test_study_base_path_to_a_case_file_is_read(tmp_path):
    (tmp_path / "case.yaml").write_text(yaml.safe_dump(STUDIES[0]["base"]))
    assert Study.from_yaml(study_file(tmp_path, base="case.yaml")).cases


@pytest.mark.parametrize("case_name,fragment", [("", "case name ''"), ("..", "'..'"),
                                                (".", "'.'")])
def test_case_names_that_are_no_folder_name(tmp_path, case_name, fragment):
    p = study_file(tmp_path, case_name=case_name, sweep={"product": {"resolution": [16]}})
    study_refused(p, "case_name", fragment)


def test_a_swept_component_with_a_list_type_names_the_key(tmp_path):
    p = study_file(tmp_path, case_name="{kernel}",
                   sweep={"product": {"kernel": [{"type": ["wendland_c2"]}]}})
    study_refused(p, "kernel.type", "must be a kernel name")


@pytest.mark.parametrize("executor,named", [
    ({"workers": "two"}, "executor.workers"), ({"workers": 0}, "executor.workers"),
    ({"threads": "many"}, "executor.threads"), ({"workers": 1.5}, "executor.workers")])
def test_executor_counts(tmp_path, executor, named):
    study_refused(study_file(tmp_path, executor=executor), named)


@pytest.mark.parametrize("report,named", [
    ([{"type": "scatter"}], "report[0].type"), ([{"type": ["convergence"]}], "report[0].type"),
    ([{"type": "convergence", "file": "../x.png"}], "report[0].file"),
    ([{"type": "convergence", "colour": "red"}], "report[0].colour"),
    (["convergence"], "report[0]")])
def test_report_entries_are_checked_before_anything_runs(tmp_path, report, named):
    study_refused(study_file(tmp_path, report=report), named)


def test_cli_set_with_bad_yaml_or_a_non_mapping_parent(capsys):
    from porosph.cli import main
    cfg = str(EXAMPLES / "poiseuille.yaml")
    assert main(["run", cfg, "--dry-run", "--set", "resolution=["]) == 2
    assert "--set 'resolution=['" in capsys.readouterr().err
    assert main(["run", cfg, "--dry-run", "--set", "fluid.density.x=3"]) == 2
    err = capsys.readouterr().err
    assert "fluid.density" in err and "not a mapping" in err and "Traceback" not in err


def test_a_sweep_too_large_to_expand_is_refused_before_expanding(tmp_path):
    p = study_file(tmp_path, case_name=None, sweep={"product": {
        "resolution": list(range(16, 116)), "fluid.density": [1000.0] * 100,
        "run.tolerance": [1e-4] * 100}})
    study_refused(p, "sweep: 1000000 cases", "at most 100000")


def test_a_case_name_too_long_for_a_folder(tmp_path):
    p = study_file(tmp_path, case_name="{resolution}" * 120,
                   sweep={"product": {"resolution": [16]}})
    study_refused(p, "case_name", "1 to 200 characters")


@pytest.mark.parametrize("change,named", [
    ({"dtype": "S1"}, "geometry.dtype"), ({"dtype": "V1"}, "geometry.dtype"),
    ({"shape": [-24, -24, 24]}, "geometry.shape"), ({"npy": "S1"}, "values"),
])
def test_raw_and_npy_images_that_hold_no_grey_values(tmp_path, change, named):
    import numpy as np
    img = np.ones((24, 24, 24), np.uint8)
    img[6:18, 6:18, :] = 0
    img.tofile(tmp_path / "v.raw")
    geo = {"type": "ct", "path": str(tmp_path / "v.raw"), "voxel_size": 1e-5, "threshold": 1,
           "shape": [24, 24, 24], "dtype": "uint8"}
    if "npy" in change:
        np.save(tmp_path / "s.npy", np.zeros((24, 24, 24), change["npy"]))
        geo.update(path=str(tmp_path / "s.npy"), shape=None, dtype=None)
    else:
        geo.update(change)
    with pytest.raises(ConfigError, match=named):
        Scene.from_config(load_config({"dimension": 3, "geometry": geo,
                                       "fluid": {"body_force": [1.0, 0.0, 0.0]}}))


def test_start_from_a_folder_that_is_no_finished_run(tmp_path):
    from porosph.solvers.start import read_source
    with pytest.raises(ConfigError, match=r"run\.start_from = .*not a finished run"):
        read_source(tmp_path, 2)


def test_cli_names_the_file_for_errors_found_after_load_config(tmp_path, capsys):
    from porosph.cli import main
    p = tmp_path / "fast.yaml"          # mirror walls at a Reynolds number that moves particles
    p.write_text(yaml.safe_dump(changed(CYLINDERS, fluid__reynolds=1000.0, boundary="mirror")))
    assert main(["run", str(p), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert f"config error: {p}: boundary: mirror" in err, err

import pytest
from hypothesis import given, settings, strategies as st

from porosph import ConfigError, load_config

BASE = {
    "dimension": 2,
    "geometry": {"type": "plates", "gap": 1e-3},
    "resolution": 10,
    "fluid": {"density": 1000.0, "dynamic_viscosity": 1e-3, "body_force": [2e-4, 0.0]},
}


def cfg(**changes):
    import copy
    c = copy.deepcopy(BASE)
    for k, v in changes.items():
        d = c
        parts = k.split("__")
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = v
    return c


def test_defaults_are_filled_and_components_resolved():
    c = load_config(BASE)
    # kernel and walls follow the mode that runs (porosph.plan.choose_components)
    assert c["kernel"] == {"type": "auto"} and c["boundary"] == {"type": "auto"}
    named = load_config(dict(BASE, kernel="cubic_spline", boundary="morris"))
    assert named["kernel"] == {"type": "cubic_spline", "h_over_dx": 2.0}
    assert named["boundary"] == {"type": "morris", "cap": 6.0, "pressure": "extrapolated"}
    assert c["eos"]["type"] == "linear"
    assert c["run"]["stop"] == "steady"


def test_unknown_key_is_refused_naming_it():
    with pytest.raises(ConfigError, match=r"unknown key 'fluid\.viscosity'.*dynamic_viscosity"):
        load_config(cfg(fluid__viscosity=1e-3))


def test_wrong_type_is_refused_naming_the_key():
    with pytest.raises(ConfigError, match=r"resolution = 'forty'"):
        load_config(cfg(resolution="forty"))


def test_negative_viscosity_is_refused_naming_the_key():
    with pytest.raises(ConfigError, match=r"fluid\.dynamic_viscosity = -0\.001: must be in \[1e-10, 1e\+10\]"):
        load_config(cfg(fluid__dynamic_viscosity=-1e-3))


def test_unknown_kernel_lists_registered():
    with pytest.raises(ConfigError, match=r"unknown kernel; registered: .*cubic_spline.*"
                                          r"wendland_c2.*did you mean 'wendland_c[24]'"):
        load_config(cfg(kernel="wendland"))


def test_unknown_component_option_is_refused():
    with pytest.raises(ConfigError, match=r"unknown key 'boundary\.capp'"):
        load_config(cfg(boundary={"type": "morris", "capp": 2}))


def test_body_force_length_and_direction_checked():
    with pytest.raises(ConfigError, match=r"body_force.*3 numbers"):
        load_config(cfg(dimension=3))
    with pytest.raises(ConfigError, match=r"parallel to them"):
        load_config(cfg(fluid__body_force=[0.0, 1e-4]))


def test_file_errors_name_the_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("dimension: 2\ngeometry: {type: plates, gap: -1}\nresolution: 10\n"
                 "fluid: {body_force: [1.0e-4, 0]}\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: geometry\.gap = -1: must be in \[1e-09, 1000\]"):
        load_config(p)


_junk = st.one_of(st.text(max_size=5), st.integers(-5, 5), st.floats(allow_nan=True),
                  st.lists(st.integers(), max_size=3), st.none(), st.booleans(),
                  st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


@settings(max_examples=150, deadline=None)
@given(key=st.sampled_from(["resolution", "dimension", "fluid__density",
                            "fluid__dynamic_viscosity", "fluid__body_force", "geometry__gap",
                            "kernel", "boundary", "run__tolerance", "run__stop",
                            "time_step__cfl", "viscous_eta", "run__max_steps"]),
       value=_junk)
def test_bad_values_give_config_errors_never_tracebacks(key, value):
    """Any value either validates or raises ConfigError naming the key; nothing else."""
    try:
        load_config(cfg(**{key: value}))
    except ConfigError as e:
        leaf = key.split("__")[-1]
        assert leaf in str(e) or key.split("__")[0] in str(e)

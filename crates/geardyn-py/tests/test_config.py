"""Configurations from files, dicts and overrides, and their errors."""

from __future__ import annotations

import pickle
import subprocess

import pytest

import geardyn
from conftest import SIM1, cli_binary


def test_load_to_dict_from_dict_round_trip(sim1):
    d = sim1.to_dict()
    assert d["pinion"]["teeth"] == 21
    assert d["operating"]["pinion_speed_rad_s"] == 628.32
    # Defaults are written out.
    assert d["integrator"]["kernel"] == "specialised"
    again = geardyn.Config.from_dict(d, path=sim1.path)
    assert again == sim1
    assert geardyn.Config.from_dict(d).to_dict() == d
    assert sim1.path == str(SIM1)


def test_to_toml_parses_back(sim1):
    assert geardyn.Config.from_toml(sim1.to_toml(), path=sim1.path) == sim1


def test_with_values_sets_dotted_keys_on_a_copy(sim1):
    c = sim1.with_values({"operating.pinion_speed_rad_s": 900.0, "pinion.teeth": 23.0, "gear.mass_kg": 12.5})
    assert c.get("operating.pinion_speed_rad_s") == 900.0
    assert c.get("pinion.teeth") == 23 and isinstance(c.get("pinion.teeth"), int)
    assert c.get("gear.mass_kg") == 12.5
    assert sim1.get("operating.pinion_speed_rad_s") == 628.32
    assert c.path == sim1.path
    assert c.get("gear.nothing", None) is None
    with pytest.raises(KeyError):
        c.get("gear.nothing")


def test_numpy_values_are_accepted(sim1):
    np = pytest.importorskip("numpy")
    c = sim1.with_values({"operating.pinion_speed_rad_s": np.float64(700.0), "pinion.teeth": np.int64(22)})
    assert c.get("operating.pinion_speed_rad_s") == 700.0 and c.get("pinion.teeth") == 22
    c = sim1.with_values({"operating.gravity_m_s2": np.array([0.0, -9.8])})
    assert c.get("operating.gravity_m_s2") == [0.0, -9.8]


def test_pickle_keeps_text_and_path(sim1):
    c = sim1.with_values({"integrator.dt_s": 1e-7})
    again = pickle.loads(pickle.dumps(c))
    assert again == c and again.path == c.path


def test_misspelt_key_in_a_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(SIM1.read_text().replace("module_mm = 5.0", "modul_mm = 5.0"))
    with pytest.raises(geardyn.ConfigError) as info:
        geardyn.Config.load(bad)
    e = info.value
    assert isinstance(e, ValueError)
    assert e.key == "pair.modul_mm"
    assert e.suggestion == "pair.module_mm"
    assert e.path == str(bad)
    line = SIM1.read_text().splitlines().index("module_mm = 5.0") + 1
    assert str(e).startswith(f"{bad}: line {line}: unknown key `pair.modul_mm`; did you mean `pair.module_mm`?")
    assert "(allowed in this table: `module_mm`, " in str(e)


def test_misspelt_key_in_an_override(sim1):
    with pytest.raises(geardyn.ConfigError) as info:
        sim1.with_values({"operating.pinion_sped_rad_s": 1.0})
    e = info.value
    assert e.suggestion == "operating.pinion_speed_rad_s"
    assert "did you mean `operating.pinion_speed_rad_s`?" in str(e)
    assert str(e).startswith(f"{SIM1}: ")


def test_a_bad_value_names_key_value_and_allowed_range(sim1):
    c = sim1.with_values({"mesh.damping_ratio": -0.5})
    with pytest.raises(geardyn.ConfigError) as info:
        c.validate()
    e = info.value
    assert e.key == "mesh.damping_ratio"
    assert e.value == "-0.5"
    assert e.allowed and e.reason
    assert str(e) == f"{SIM1}: invalid input `mesh.damping_ratio` = -0.5: {e.reason} (allowed: {e.allowed})"
    # A run raises the same error.
    with pytest.raises(geardyn.ConfigError) as again:
        geardyn.simulate(c)
    assert str(again.value) == str(e)


def test_a_value_in_si_units_says_so(sim1):
    with pytest.raises(geardyn.ConfigError) as info:
        sim1.with_values({"pair.module_mm": -1.0}).validate()
    assert info.value.key == "pair.module_mm"
    assert "(in SI units)" in info.value.value


def test_wrong_type_in_a_dict(sim1):
    d = sim1.to_dict()
    d["pinion"]["teeth"] = "many"
    with pytest.raises(geardyn.ConfigError) as info:
        geardyn.Config.from_dict(d)
    assert info.value.key == "pinion.teeth"
    assert "line" not in str(info.value)


def test_unknown_section_in_a_dict(sim1):
    d = sim1.to_dict()
    d["integrater"] = d.pop("integrator")
    with pytest.raises(geardyn.ConfigError) as info:
        geardyn.Config.from_dict(d)
    assert info.value.suggestion == "integrator"


def test_a_missing_file(tmp_path):
    missing = tmp_path / "nothing.toml"
    with pytest.raises(geardyn.ConfigError) as info:
        geardyn.Config.load(missing)
    assert str(info.value).startswith(f"cannot read {missing}: ")


def test_a_value_that_cannot_be_toml(sim1):
    with pytest.raises(TypeError):
        sim1.with_values({"operating.pinion_speed_rad_s": object()})


@pytest.mark.parametrize(
    "edit",
    [
        ("module_mm = 5.0", "modul_mm = 5.0"),
        ("damping_ratio = 0.07", "damping_ratio = -0.07"),
        ('law = "paper"', 'law = "papr"'),
    ],
)
def test_same_text_as_the_cli(tmp_path, edit):
    """The message is the text the CLI prints for the same file."""
    cli = cli_binary()
    if cli is None:
        pytest.skip("no geardyn CLI binary (cargo build --release -p geardyn-cli)")
    bad = tmp_path / "bad.toml"
    bad.write_text(SIM1.read_text().replace(*edit))
    with pytest.raises(geardyn.ConfigError) as info:
        geardyn.Config.load(bad).validate()
    run = subprocess.run([cli, "simulate", str(bad), "--out", str(tmp_path / "out"), "--quiet"], capture_output=True, text=True)
    assert run.returncode == 2, run.stderr
    assert str(info.value) in run.stderr, run.stderr


def test_steps_that_miss_the_mesh_period_are_refused(sim1):
    # dt = 1e-6 s against the mesh period 2 pi / (21 x 5e4 rad/s) = 6.0e-6 s.
    c = sim1.with_values({"integrator.dt_s": 1e-6, "operating.pinion_speed_rad_s": 5.0e4})
    with pytest.raises(geardyn.ConfigError) as info:
        c.validate()
    e = info.value
    assert e.key == "integrator.dt_s"
    assert "steps per mesh period" in e.reason and "50000 rad/s" in e.reason
    with pytest.raises(geardyn.ConfigError) as again:
        geardyn.simulate(c)
    assert str(again.value) == str(e)

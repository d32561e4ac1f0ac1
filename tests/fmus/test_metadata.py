"""FMI metadata of every FMU, Python and native: UnitDefinitions in SI base units, a unit on
every Real variable that is the one its description states, and the DefaultExperiment of the
Figure 2 run (0 to 40 s at 1 ms)."""

import pytest
from fmpy import read_model_description

from orchestrator.building import build, build_c
from orchestrator.building import model_description
from orchestrator.errors import BuildError

ALL = tuple(build.PYTHON_FMUS) + tuple(build_c.built_twins().values())

# SI base-unit exponents of every unit the FMUs use, written out by hand (N = kg.m/s2),
# an independent route to what the build derives from the unit strings
EXPECTED_UNITS = {
    "1": {}, "m": {"m": 1}, "rad": {"rad": 1}, "s": {"s": 1}, "kg": {"kg": 1},
    "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "rad/s": {"rad": 1, "s": -1},
    "1/s": {"s": -1}, "1/m": {"m": -1}, "m2": {"m": 2}, "kg/m3": {"kg": 1, "m": -3},
    "kg.m2": {"kg": 1, "m": 2}, "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m.s/m": {"kg": 1, "m": 1, "s": -1}, "N.m/m": {"kg": 1, "m": 1, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "rad/(s.m)": {"rad": 1, "s": -1, "m": -1}, "rad/(s2.m)": {"rad": 1, "s": -2, "m": -1},
    "rad/m": {"rad": 1, "m": -1},
}
BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@pytest.mark.parametrize("name", ALL)
def test_every_real_variable_has_the_unit_of_its_description(fmu_dir, name):
    md = read_model_description(str(fmu_dir / name))
    defined = {u.name: u for u in md.unitDefinitions}
    reals = [v for v in md.modelVariables if v.type == "Real"]
    assert reals
    for v in reals:
        stated = v.description.rsplit("[", 1)[1].rstrip("]").strip()
        assert v.unit == stated, (v.name, v.unit, v.description)
        assert v.unit in defined, v.unit
        exps = {b: getattr(defined[v.unit].baseUnit, b) or 0 for b in BASE}
        assert {b: e for b, e in exps.items() if e} == EXPECTED_UNITS[v.unit], v.unit
    assert set(defined) == {v.unit for v in reals}  # no unused definitions


@pytest.mark.parametrize("name", ALL)
def test_default_experiment_is_the_figure2_run(fmu_dir, name):
    de = read_model_description(str(fmu_dir / name)).defaultExperiment
    assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0.0, 40.0, 0.001)


def test_unit_strings_are_parsed_into_base_units():
    for unit, exps in EXPECTED_UNITS.items():
        assert model_description.base_units(unit) == exps, unit
    assert model_description.base_units("N") == {"kg": 1, "m": 1, "s": -2}
    assert model_description.base_units("kg.m/s2") == model_description.base_units("N")
    for bad in ("furlong", "m/s/s", "m^2"):
        with pytest.raises(BuildError, match="unit"):
            model_description.base_units(bad)


def test_a_real_variable_without_a_unit_fails_the_build():
    xml = (b'<fmiModelDescription fmiVersion="2.0" modelName="X" guid="g"><ModelVariables>'
           b'<ScalarVariable name="q" valueReference="0" description="no unit here" '
           b'causality="output"><Real start="0"/></ScalarVariable></ModelVariables>'
           b'</fmiModelDescription>')
    with pytest.raises(BuildError, match="q has no \\[unit\\]"):
        model_description.add_metadata(xml)

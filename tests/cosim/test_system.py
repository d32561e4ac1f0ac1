"""The system as data: parsing and validation of --set values and scenario files,
including property-based hostile input (hypothesis). Validation happens before any
FMU is instantiated; every bad input is a ConfigError with a one-line message."""

import math
import string

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orchestrator.cli import make_parser
from orchestrator.commands.options import system_options
from orchestrator.config import make_system
from orchestrator.cosim.system import topological_order, validate
from orchestrator.cosim.figure2 import figure2_system
from orchestrator.errors import ConfigError


def check(*argv, trajectory="circle"):
    """``run [trajectory] argv`` as the CLI parses it, through the configuration layer and
    validation: a System, or a ConfigError with a one-line message."""
    try:
        a = make_parser().parse_args(["run", *([trajectory] if trajectory else []), *argv])
        s = make_system(a.trajectory, **system_options(a))
        validate(s)
        return s
    except ConfigError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg
        return exc


def test_gauss_seidel_order_follows_figure_2(fmu_dir):
    # planner and plant outputs feed the tracker; the plant breaks the loop and goes last
    assert topological_order(figure2_system("lemniscate")) == [
        "planner", "tracker", "ik", "pi_left", "pi_right", "plant"]


def test_algebraic_loop_without_breaker_is_rejected(fmu_dir):
    s = figure2_system("circle")
    s.loop_breakers = ()
    with pytest.raises(ConfigError, match="algebraic loop among"):
        topological_order(s)


def test_valid_overrides_reach_the_system(fmu_dir):
    s = check("--set", "plant.L_b=1.2", "--set", "tracker.K=1", "--set", "plant.gamma_max=inf",
              "--stop", "2.0")
    assert s.components["plant"].parameters["L_b"] == 1.2
    assert s.components["tracker"].parameters["K"] == 1.0
    assert s.components["plant"].parameters["gamma_max"] == math.inf
    assert s.stop == 2.0


@pytest.mark.parametrize("assignment,message", [
    ("plant.L_b", "--set expects NAME=VALUE"),
    ("L_b=1", "parameter name must be written component.variable"),
    ("plant.x_h=1", "has no parameter 'x_h'"),  # an output is not a parameter
    ("planner.curve=1.5", "contradicts the trajectory circle"),  # the trajectory chooses it
    ("plant.m=1e400", "plant.m must be finite"),
    ("plant.m=1e20", "out of range"),
])
def test_bad_assignments(fmu_dir, assignment, message):
    out = check("--set", assignment)
    assert isinstance(out, ConfigError) and message in str(out), out


def test_an_integer_parameter_takes_no_fraction(fmu_dir):
    out = check("--controller", "pid", "--set", "tracker.error_signal=1.5")
    assert isinstance(out, ConfigError) and "tracker.error_signal is an Integer, got 1.5" in str(out), out


values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10**30, max_value=10**30),
    st.text(alphabet=string.printable, max_size=12),
    st.sampled_from(["nan", "-inf", "inf", "1e-320", "1e308", "", " ", "0x10", "1_000", "--1"]),
)
names = st.sampled_from(["plant.m", "plant.L_b", "tracker.K", "tracker.a", "pi_left.Kp",
                         "planner.curve", "planner.omega_v", "plant.gamma_max", "ik.L_h",
                         "plant.", ".m", "plant", "x.y", "plant.m.m", "plant.v_L"])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=names, value=values)
def test_hostile_set_values_give_a_config_error_or_a_valid_system(fmu_dir, name, value):
    out = check(f"--set={name}={value}")
    if not isinstance(out, ConfigError):
        comp, var = name.split(".")
        v = out.components[comp].parameters[var]
        assert isinstance(v, (int, float)) and (math.isfinite(v) or var == "gamma_max")


toml_values = st.one_of(st.floats(allow_nan=True), st.integers(), st.text(max_size=5), st.booleans(),
                        st.lists(st.integers(), max_size=2))
scenario = st.dictionaries(
    st.sampled_from(["trajectory", "controller", "stop", "step", "coupling", "parameters", "fmus",
                     "every", "speed", "Parameters"]),
    st.one_of(toml_values, st.dictionaries(st.sampled_from(["plant", "tracker", "nobody"]),
                                           st.one_of(toml_values, st.dictionaries(
                                               st.sampled_from(["m", "K", "zz"]), toml_values,
                                               max_size=2)), max_size=2)),
    max_size=4)


def _toml(d):
    """A tiny TOML writer for the generated dicts (strings quoted, floats via repr)."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
        if isinstance(v, float):
            return "nan" if math.isnan(v) else ("inf" if v == math.inf else
                                                "-inf" if v == -math.inf else repr(v))
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f'"{k}" = {val(x)}' for k, x in v.items()) + "}"
        return str(v)
    return "\n".join(f'"{k}" = {val(v)}' for k, v in d.items()) + "\n"


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=scenario)
def test_hostile_scenario_files(fmu_dir, tmp_path_factory, data):
    path = tmp_path_factory.mktemp("scen") / "s.toml"
    path.write_text(_toml(data))
    out = check("--scenario", str(path), trajectory=None)
    if not isinstance(out, ConfigError):
        assert out.stop > 0 and out.step > 0


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(blob=st.binary(max_size=200))
def test_binary_garbage_scenario_files(fmu_dir, tmp_path_factory, blob):
    path = tmp_path_factory.mktemp("bin") / "s.toml"
    path.write_bytes(blob)
    out = check("--scenario", str(path), trajectory="circle")
    assert isinstance(out, (ConfigError, type(figure2_system("circle"))))


def test_empty_scenario_needs_a_trajectory(fmu_dir, tmp_path):
    path = tmp_path / "empty.toml"
    path.write_text("")
    out = check("--scenario", str(path), trajectory=None)
    assert isinstance(out, ConfigError) and "no trajectory given" in str(out)


def test_fast_outer_loop_preset_sets_the_rates(fmu_dir):
    from orchestrator.paths import ROOT
    s = check("--scenario", str(ROOT / "scenarios" / "fast_outer_loop.toml"), trajectory=None)
    assert {n: c.every for n, c in s.components.items()} == {
        "planner": 10, "tracker": 10, "ik": 10, "pi_left": 1, "pi_right": 1, "plant": 1}


def test_a_self_loop_is_a_loop_unless_the_block_breaks_loops(fmu_dir):
    """Issue #30, item 18: tracker.u -> tracker.x_d was accepted while every other loop
    without a breaker is refused; the plant (a breaker) may still feed itself."""
    from orchestrator.cosim.wiring import Connection
    s = figure2_system("circle")
    s.connections = [c for c in s.connections if (c.dst, c.dst_var) != ("tracker", "x_d")]
    s.connections.append(Connection("tracker", "u", "tracker", "x_d"))
    with pytest.raises(ConfigError, match="^algebraic loop: tracker feeds its own input; declare "
                                          "tracker a loop breaker$"):
        topological_order(s)
    s.loop_breakers = ("plant", "tracker")
    assert topological_order(s)[-1] == "plant"

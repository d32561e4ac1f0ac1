"""The FMI 3.0 AgvPlant as Model Exchange (issue #32, point 4).

The plant's FMI 3.0 FMU declares ModelExchange beside CoSimulation: fmpy validates it, its
derivatives are the law the RK4 integrates (agv_laws.plant), fmpy's simulate_fmu integrates
it (the steering stop as a state event), and the master runs the closed loop with it
(``plant="me"``: orchestrator.cosim.model_exchange) within a stated tolerance of the
co-simulation run. docs/fmi3.md, "Model Exchange", has the figures.
"""

import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from agv_laws import plant as law
from orchestrator import simulate
from orchestrator.building import fmi3
from orchestrator.cosim import model_exchange
from orchestrator.errors import ConfigError

STATES = ("V_h", "phi_h_dot", "x_h", "y_h", "phi_h", "x_b", "y_b", "phi_b")  # the state x's order
TORQUES = {"M_L": 0.2, "M_R": 0.6}  # [N m] held: the plant turns left and speeds up


@pytest.fixture(scope="module")
def plant3(fmu_dir):
    """fmus/fmi3/AgvPlant.fmu, built and up to date."""
    assert not fmi3.stale(fmu_dir / "fmi3", fmu_dir)
    return str(fmu_dir / "fmi3" / "AgvPlant.fmu")


def test_the_plant_declares_model_exchange_and_validates(plant3, fmu_dir):
    """ModelExchange beside CoSimulation, 8 states (the outputs of the RK4's state, in its
    order, each with its der()), no event indicator; fmpy finds no problem; no other FMI 3.0
    FMU declares it but its native twin (tests/fmi3/test_fmi3_me_native.py)."""
    assert validate_fmu(plant3) == []
    md = read_model_description(plant3)
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "AgvPlant"
    assert md.numberOfContinuousStates == 8 and md.numberOfEventIndicators == 0
    assert [d.variable.derivative.name for d in md.derivatives] == list(STATES)
    assert [d.variable.name for d in md.derivatives] == [f"der({s})" for s in STATES]
    others = [p for p in (fmu_dir / "fmi3").glob("*.fmu") if p.name not in ("AgvPlant.fmu", "AgvPlantC.fmu")]
    assert others and all(ET.fromstring(zipfile.ZipFile(p).read("modelDescription.xml"))
                          .find("ModelExchange") is None for p in others)


def _me_instance(path, parameters=None):
    from fmpy import extract
    from fmpy.fmi3 import FMU3Model
    md = read_model_description(path)
    fmu = FMU3Model(guid=md.guid, unzipDirectory=extract(path), modelIdentifier="AgvPlant",
                    instanceName="me")
    fmu.instantiate()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    for name, value in (parameters or {}).items():
        fmu.setFloat64([vr[name]], [value])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, vr


def test_the_derivatives_are_the_law_the_rk4_integrates(plant3):
    """fmi3GetContinuousStateDerivatives at a state and torques set through FMI is
    agv_laws.plant.derivatives there, bit for bit (no limit set: me_derivatives adds nothing)."""
    from ctypes import c_double
    fmu, vr = _me_instance(plant3)
    x = [0.7, -0.4, 1.0, 2.0, 0.3, 0.4, 1.8, 0.1]
    fmu.setFloat64([vr["M_L"], vr["M_R"]], [1.5, -0.5])
    fmu.enterContinuousTimeMode()
    fmu.setContinuousStates((c_double * 8)(*x), 8)
    got = (c_double * 8)()
    fmu.getContinuousStateDerivatives(got, 8)
    assert list(got) == list(law.derivatives(law.PlantParams(), x, 1.5, -0.5))
    assert fmu.getFloat64([vr["x_h"], vr["phi_b"]]) == [1.0, 0.1]  # the states are these outputs
    fmu.terminate()
    fmu.freeInstance()


def test_with_limits_the_speed_states_relax_to_the_saturated_speeds():
    """With a limit the right-hand side moves at effective() speeds, and the speed states
    relax to them with the time constant tau (no wind-up); without one it is derivatives()."""
    p = law.PlantParams(v_wheel_max=0.5)
    x = [0.6, 0.0, 0.0, 0.0, 0.0, -0.5, 0.0, 0.0]  # V_h above the wheel limit
    d = law.me_derivatives(p, x, 0.0, 0.0, 1e-3)
    base = law.derivatives(p, x, 0.0, 0.0)
    assert d[2:] == list(base[2:]) and base[2] == 0.5  # moves at the limit
    assert d[0] == pytest.approx(base[0] + (0.5 - 0.6) / 1e-3, rel=1e-12)  # relaxes down
    free = law.PlantParams()
    assert law.me_derivatives(free, x, 0.3, 0.1, 1e-3) == list(law.derivatives(free, x, 0.3, 0.1))


def test_a_finite_steering_stop_is_refused_in_model_exchange_only(plant3):
    """The stop has no Model Exchange form (agv_laws.plant.me_refusal): the initial event
    iteration, which only an ME host runs, fails with the reason; the master says it in one
    line; the co-simulation plant runs the same parameters."""
    assert law.me_refusal(law.PlantParams()) is None
    assert law.me_refusal(law.PlantParams(gamma_rate_max=1.0, v_wheel_max=0.5)) is None
    assert "steering stop" in law.me_refusal(law.PlantParams(gamma_max=0.3))
    assert "steering stop" in law.me_refusal(law.PlantParams(gamma_min=-0.3))
    sv = {**TORQUES, "gamma_max": 0.3}
    with pytest.raises(Exception, match="fmi3UpdateDiscreteStates failed"):
        simulate_fmu(plant3, fmi_type="ModelExchange", stop_time=0.1, start_values=sv)
    cs = simulate_fmu(plant3, fmi_type="CoSimulation", stop_time=0.1, start_values=sv)
    assert len(cs) > 1
    with pytest.raises(ConfigError, match="plant rejected its parameters: the steering stop"):
        _closed_loop(0.01, plant="me", parameters={"plant.gamma_max": 0.3})


@pytest.mark.parametrize("limits", [{}, {"gamma_rate_max": 1.0, "v_wheel_max": 0.3}])
def test_simulate_fmu_integrates_it_as_the_rk4_does(plant3, limits):
    """fmpy's simulate_fmu (CVODE, rtol 1e-10) on the ME plant and its co-simulation with RK4
    sub-steps of 0.1 ms converge to one solution: positions within 1e-7 m / rad, without
    limits and with the rate and wheel limits (the speeds saturated in the right-hand side,
    the speed states relaxed with tau = dt_max against the RK4's projection after every
    sub-step); measured 8.5e-9 and 3.5e-10."""
    sv = {**TORQUES, **limits}
    out = ["x_h", "y_h", "phi_h", "gamma"]
    me = simulate_fmu(plant3, fmi_type="ModelExchange", stop_time=2.0, start_values=sv,
                      output=out, output_interval=0.01, relative_tolerance=1e-10,
                      record_events=False)
    cs = simulate_fmu(plant3, fmi_type="CoSimulation", stop_time=2.0,
                      start_values=dict(sv, dt_max=1e-4), output=out, output_interval=0.01)
    assert len(me) == len(cs) == 201
    diff = {c: float(np.max(np.abs(me[c] - cs[c]))) for c in out}
    assert max(diff.values()) < 1e-7, diff
    if limits:
        assert np.max(np.abs(np.diff(me["gamma"]) / 0.01)) <= 1.0 + 1e-3  # the rate limit holds


def _closed_loop(stop, **kw):
    return simulate("lemniscate", fmi=3, stop=stop, **kw)


def _difference(a, b):
    ra, rb = a.result, b.result
    dxy = max(float(np.max(np.abs(ra.column(c) - rb.column(c)))) for c in ("plant.x_h", "plant.y_h"))
    return dxy, abs(a.metrics["MAE"] - b.metrics["MAE"])


def test_the_closed_loop_with_the_me_plant_stays_near_the_cs_run(plant3):
    """The lemniscate with the LPC, 2 s, the plant as Model Exchange (CVODE at RTOL = 1e-10)
    against the co-simulation plant (RK4, 1 ms sub-steps; 0.1 ms ones differ from it by 4e-8
    m). The solver restarts at every communication point (the torques jump), so its global
    error is about the number of restarts times its local tolerance: the difference scales
    with RTOL (measured 4.0e-4, 2.4e-5, 4.2e-7 m at 1e-6, 1e-8, 1e-10). Stated tolerance:
    |x_h|, |y_h| within 1e4 RTOL = 1e-6 m, the guidance MAE within 1e-6 m (measured 4.2e-7 m
    and 8.7e-8 m; docs/fmi3.md has the 40 s run)."""
    assert model_exchange.RTOL == 1e-10
    me = _closed_loop(2.0, plant="me")
    assert me.completed and me.result.loop == "python" and me.system.label.endswith("-fmi3-me")
    assert me.system.settings["plant"] == "me"
    cs = _closed_loop(2.0)
    dxy, dmae = _difference(me, cs)
    assert dxy < 1e4 * model_exchange.RTOL and dmae < 1e-6, (dxy, dmae)
    assert "plant" not in cs.system.settings  # recorded only when chosen


def test_me_needs_an_fmi3_plant_and_the_python_loop(plant3):
    with pytest.raises(ConfigError, match="has no FMI 3.0 Model Exchange interface"):
        simulate("lemniscate", stop=0.01, plant="me")
    with pytest.raises(ConfigError, match="stepped by the Python loop only"):
        simulate("lemniscate", fmi=3, stop=0.01, plant="me", loop="c")
    with pytest.raises(ConfigError, match="unknown plant"):
        simulate("lemniscate", fmi=3, stop=0.01, plant="rk4")


def test_the_guard_refuses_a_fixed_parameter_of_an_me_instance(plant3):
    """The ME instance is registered by the fixed-parameter guard like a co-simulation one:
    a write to a fixed parameter after initialisation is fmi3Error and the instance runs on."""
    from fmpy.fmi1 import FMICallException
    fmu, vr = _me_instance(plant3)
    with pytest.raises(FMICallException) as err:
        fmu.setFloat64([vr["L_b"]], [1.0])
    assert err.value.status == 3
    fmu.enterContinuousTimeMode()
    assert fmu.getFloat64([vr["L_b"]]) == [law.PlantParams().L_b]
    fmu.terminate()
    fmu.freeInstance()

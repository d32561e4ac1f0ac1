"""The native FMI 3.0 plant as Model Exchange (issue #32, point 4): fmus/fmi3/AgvPlantC.fmu.

It declares the Python FMI 3.0 AgvPlant's ModelExchange beside CoSimulation (the same
derivatives and structure, from the same code: orchestrator.building.fmi3.translate), fmpy
validates it, its right-hand side is agv_laws.plant.me_derivatives bit for bit at random
states (sources/c/AgvPlantC.c on the RK4's stage), fmpy's simulate_fmu integrates it as it
integrates the Python plant (the same bits) and near its co-simulation, the master's closed
loop with it is the Python Model Exchange plant's, calls in the wrong mode are refused with
fmi3Error and a line (sources/c/agv_fmi3.c), a finite steering stop is refused with the
Python plant's reason, and the FMU state restores bitwise in Model Exchange too.
docs/fmi3.md, "The native twins" and "Model Exchange", has the figures.
"""

import ctypes
import json
import random
import struct
import xml.etree.ElementTree as ET
import zipfile
from contextlib import contextmanager

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu

from agv_laws import plant as law
from conftest import cli
from orchestrator import simulate
from orchestrator.building import build_c3
from orchestrator.cosim import model_exchange
from orchestrator.cosim.fmi import FmuFile, extraction_for
from orchestrator.errors import ConfigError

STATES = ("V_h", "phi_h_dot", "x_h", "y_h", "phi_h", "x_b", "y_b", "phi_b")  # the state x's order
TORQUES = {"M_L": 0.2, "M_R": 0.6}  # [N m] held: the plant turns left and speeds up
LIMITS = {"gamma_rate_max": 1.0, "v_wheel_max": 0.3}  # the limits Model Exchange supports
FMI3_ERROR = 3


@pytest.fixture(scope="module")
def plants(fmu_dir):
    """(native, Python) FMI 3.0 plants, built and up to date."""
    assert not build_c3.stale(fmu_dir / "fmi3", fmu_dir)
    return str(fmu_dir / "fmi3" / "AgvPlantC.fmu"), str(fmu_dir / "fmi3" / "AgvPlant.fmu")


def _root(path):
    return ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))


def test_it_declares_the_python_plants_model_exchange_and_validates(plants, fmu_dir):
    """ModelExchange beside CoSimulation with the Python plant's capability flags, the same
    8 states and der() variables (names, value references, descriptions, derivative=) and
    ModelStructure elements; fmpy finds no problem; fmu_vars.h has the state table; no
    other native twin declares it, and the FMI 2.0 twin has no derivative."""
    native, python = plants
    assert validate_fmu(native) == []
    md = read_model_description(native)
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "AgvPlantC"
    assert md.numberOfContinuousStates == 8 and md.numberOfEventIndicators == 0
    assert [d.variable.derivative.name for d in md.derivatives] == list(STATES)
    n3, p3 = _root(native), _root(python)
    me = lambda root: {k: v for k, v in root.find("ModelExchange").attrib.items()  # noqa: E731
                       if k != "modelIdentifier"}
    assert me(n3) == me(p3) and me(n3)["needsCompletedIntegratorStep"] == "false"
    der = lambda root: [v.attrib for v in root.find("ModelVariables") if v.get("name").startswith("der(")]  # noqa: E731
    assert der(n3) == der(p3) and [d["valueReference"] for d in der(n3)] == [str(v) for v in range(41, 49)]
    tags = ("ContinuousStateDerivative", "InitialUnknown", "EventIndicator")
    structure = lambda root: [(u.tag, u.attrib) for u in root.find("ModelStructure") if u.tag in tags]  # noqa: E731
    assert structure(n3) == structure(p3)
    header = zipfile.ZipFile(native).read("sources/fmu_vars.h").decode()
    assert "#define AGV_N_STATES 8" in header
    assert "#define AGV_STATES {" + ", ".join(f"VR_{s}" for s in STATES) + "}" in header
    others = [p for p in (fmu_dir / "fmi3").glob("*C.fmu") if p.name != "AgvPlantC.fmu"]
    assert others and all(_root(p).find("ModelExchange") is None for p in others)
    assert not any("der(" in v.get("name", "") for v in _root(fmu_dir / "AgvPlantC.fmu").iter("ScalarVariable"))


@contextmanager
def _me(path, parameters=None, log=None, kind=FMU3Model):
    """An instantiated ``kind`` (FMU3Model: Model Exchange) of ``path`` with ``parameters``
    set, its log lines going to the list ``log``; yields (fmu, value references)."""
    md = read_model_description(path)
    fmu = kind(guid=md.guid, unzipDirectory=extraction_for(FmuFile(path)).dir,
               modelIdentifier=md.coSimulation.modelIdentifier, instanceName="me")
    sink = log if log is not None else []
    fmu.instantiate(logMessage=lambda env, status, category, message: sink.append((status, message.decode())))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    try:
        for name, value in (parameters or {}).items():
            fmu.setFloat64([vr[name]], [value])
        yield fmu, vr
    finally:
        fmu.fmi3FreeInstance(fmu.component)  # the library stays loaded (extraction_for)


def _continuous(fmu):
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    assert fmu.updateDiscreteStates() == (False, False, False, False, False, 0.0)
    fmu.enterContinuousTimeMode()


def _rhs(fmu, x):
    """fmi3SetContinuousStates(x), then fmi3GetContinuousStateDerivatives: the bits."""
    fmu.setContinuousStates((ctypes.c_double * 8)(*x), 8)
    dx = (ctypes.c_double * 8)()
    fmu.getContinuousStateDerivatives(dx, 8)
    return struct.pack("<8d", *dx)


def _bits(values):
    return struct.pack(f"<{len(values)}d", *values)


def _random_state(rng):
    ph = rng.uniform(-np.pi, np.pi)
    return [rng.uniform(-2.0, 2.0), rng.uniform(-4.0, 4.0), rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0),
            ph, rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0), ph + rng.uniform(-1.5, 1.5)]


@pytest.mark.parametrize("parameters", [{}, LIMITS, {**LIMITS, "dt_max": 2.5e-4, "m": 40.0}])
def test_the_derivatives_are_the_python_law_bit_for_bit(plants, parameters):
    """At 300 random states and torques (speeds beyond the limits among them), the native
    right-hand side is agv_laws.plant.me_derivatives(p, x, M_L, M_R, tau = dt_max), bit for
    bit (the relaxation of the limited speeds included); the der() variables read the same
    bits; the states read back as set, and the outputs follow them."""
    native, _ = plants
    p = law.PlantParams(**{k: v for k, v in parameters.items() if k != "dt_max"})
    tau = parameters.get("dt_max", law.params.DT_MAX)
    rng = random.Random(32)
    with _me(native, parameters) as (fmu, vr):
        _continuous(fmu)
        der = [vr[f"der({s})"] for s in STATES]
        for _ in range(300):
            x, torques = _random_state(rng), [rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0)]
            fmu.setFloat64([vr["M_L"], vr["M_R"]], torques)
            got = _rhs(fmu, x)
            assert got == _bits(law.me_derivatives(p, x, *torques, tau)), (x, torques)
            assert _bits(fmu.getFloat64(der)) == got
            back = (ctypes.c_double * 8)()
            fmu.getContinuousStates(back, 8)
            assert _bits(list(back)) == _bits(x) == _bits(fmu.getFloat64([vr[s] for s in STATES]))
            assert _bits(fmu.getFloat64([vr["gamma"], vr["hitch"]])) == _bits(
                [law.output_values(p, x)[k] for k in (10, 14)])


def test_a_co_simulation_instance_reads_the_derivatives_too(plants):
    """The der() variables are the model description's in both interfaces: after 100 steps
    with random torques, a co-simulation instance's read me_derivatives at its state, bit
    for bit (the limits' relaxation is 0 there: the RK4 projects the state's speeds)."""
    native, _ = plants
    p = law.PlantParams(**LIMITS)
    rng = random.Random(7)
    with _me(native, LIMITS, kind=FMU3Slave) as (fmu, vr):
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        for k in range(100):
            torques = [rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0)]
            fmu.setFloat64([vr["M_L"], vr["M_R"]], torques)
            fmu.doStep(k * 1e-3, 1e-3)
            x = fmu.getFloat64([vr[s] for s in STATES])
            assert _bits(fmu.getFloat64([vr[f"der({s})"] for s in STATES])) == _bits(
                law.me_derivatives(p, x, *torques, law.params.DT_MAX))


def _simulate(path, interface, parameters, **kw):
    return simulate_fmu(path, fmi_type=interface, stop_time=2.0, start_values={**TORQUES, **parameters},
                        output=["x_h", "y_h", "phi_h", "gamma", "V_h"], output_interval=0.01, **kw)


@pytest.mark.parametrize("parameters", [{}, LIMITS])
def test_simulate_fmu_integrates_it_as_the_python_plant_and_the_rk4(plants, parameters):
    """fmpy's simulate_fmu (CVODE, rtol 1e-10) gives the Python ME plant's result bit for bit
    (the same right-hand side, states and outputs), and within 1e-7 m / rad of the native
    co-simulation with 0.1 ms RK4 sub-steps, as tests/fmi3/test_fmi3_me.py states for the
    Python plant (measured 8.5e-9 and 3.5e-10)."""
    native, python = plants
    me = _simulate(native, "ModelExchange", parameters, relative_tolerance=1e-10, record_events=False)
    py = _simulate(python, "ModelExchange", parameters, relative_tolerance=1e-10, record_events=False)
    assert len(me) == 201 and me.tobytes() == py.tobytes()
    cs = _simulate(native, "CoSimulation", {**parameters, "dt_max": 1e-4})
    diff = max(float(np.max(np.abs(me[c] - cs[c]))) for c in ("x_h", "y_h", "phi_h", "gamma"))
    assert diff < 1e-7, diff


def _closed_loop(stop, **kw):
    return simulate("lemniscate", fmi=3, stop=stop, **kw)


@pytest.mark.slow  # 8 s: the Python ME plant's run
def test_the_closed_loop_is_the_python_me_plants_and_near_the_cs_run(plants):
    """The lemniscate with the LPC, 2 s, on the native set with the plant as Model Exchange
    (the master's CVODE at RTOL = 1e-10): the Python ME plant's run bit for bit (the same
    right-hand side, so the same solver steps), and within the Python ME plant's stated
    tolerance of the native co-simulation run (tests/fmi3/test_fmi3_me.py: |x_h|, |y_h|
    within 1e4 RTOL = 1e-6 m, the guidance MAE within 1e-6 m; measured 4.2e-7 m and 8.7e-8 m)."""
    me = _closed_loop(2.0, fmus="native", plant="me")
    assert me.completed and me.result.loop == "python" and me.system.label == "lemniscate-lpc-native-fmi3-me"
    assert me.result.fmus["plant"][0].endswith("fmi3/AgvPlantC.fmu")
    python = _closed_loop(2.0, plant="me")
    columns = python.result.columns
    assert me.result.columns == columns
    assert all(_bits(me.result.column(c)) == _bits(python.result.column(c)) for c in columns)
    cs = _closed_loop(2.0, fmus="native")
    dxy = max(float(np.max(np.abs(me.result.column(c) - cs.result.column(c)))) for c in ("plant.x_h", "plant.y_h"))
    assert dxy < 1e4 * model_exchange.RTOL and abs(me.metrics["MAE"] - cs.metrics["MAE"]) < 1e-6


@pytest.mark.subprocess
def test_the_command_runs_it_and_says_why_the_python_loop(plants, tmp_path):
    """``run lemniscate --fmus native --fmi 3 --plant me`` (0.2 s) runs on the native ME plant
    and says the Python loop steps it because of the Model Exchange plant (not a missing
    kernel)."""
    proc = cli("run", "lemniscate", "--fmus", "native", "--fmi", "3", "--plant", "me", "--stop", "0.2",
               "--no-plot", "--out", str(tmp_path / "me"))
    assert proc.returncode == 0, proc.stderr
    assert ("note: stepped with the Python loop (same results, slower): a Model Exchange plant is "
            "stepped by the Python loop only") in proc.stderr
    metrics = json.loads((tmp_path / "me" / "metrics.json").read_text())
    assert metrics["loop"] == "python" and metrics["fmus"]["plant"]["path"].endswith("fmi3/AgvPlantC.fmu")


def _refused(call, log, text):
    """``call`` is fmi3Error with a logged line containing ``text``."""
    log.clear()
    with pytest.raises(FMICallException) as err:
        call()
    assert err.value.status == FMI3_ERROR, text
    assert any(s == FMI3_ERROR and text in m for s, m in log), (text, log)


def test_calls_in_the_wrong_mode_are_refused(plants):
    """Each Model Exchange call outside its modes, a wrong count, a time that is not finite
    and fmi3DoStep are fmi3Error with a line, and the instance runs on; the Model Exchange
    calls on a co-simulation instance are refused too."""
    native, _ = plants
    log = []
    x = (ctypes.c_double * 8)(*[0.1] * 8)
    with _me(native, log=log) as (fmu, vr):
        assert fmu.getNumberOfContinuousStates() == 8 and fmu.getNumberOfEventIndicators() == 0
        _refused(lambda: fmu.getContinuousStates(x, 8), log,
                 "fmi3GetContinuousStates is not allowed in the instantiated phase")
        fmu.enterInitializationMode(startTime=0.0)
        _refused(lambda: fmu.getContinuousStateDerivatives(x, 8), log,
                 "fmi3GetContinuousStateDerivatives is not allowed in initialization mode")
        fmu.exitInitializationMode()  # event mode
        for text, call in {
            "fmi3SetContinuousStates is not allowed in event mode": lambda: fmu.setContinuousStates(x, 8),
            "fmi3CompletedIntegratorStep is not allowed in event mode": lambda: fmu.completedIntegratorStep(),
            "fmi3EnterEventMode is not allowed in event mode": lambda: fmu.enterEventMode(),
            "fmi3DoStep: a Model Exchange instance does not step": lambda: fmu.fmi3DoStep(
                fmu.component, 0.0, 1e-3, True, *(ctypes.byref(ctypes.c_bool()) for _ in range(3)),
                ctypes.byref(ctypes.c_double())),
        }.items():
            _refused(call, log, text)
        fmu.updateDiscreteStates()
        fmu.enterContinuousTimeMode()
        for text, call in {
            "fmi3UpdateDiscreteStates is not allowed in continuous-time mode": lambda: fmu.updateDiscreteStates(),
            "fmi3EnterContinuousTimeMode is not allowed in continuous-time mode":
                lambda: fmu.enterContinuousTimeMode(),
            "fmi3SetContinuousStates: 7 continuous states given, the model has 8":
                lambda: fmu.setContinuousStates(x, 7),
            "fmi3GetEventIndicators: 1 event indicators given, the model has 0": lambda: fmu.getEventIndicators(x, 1),
            "fmi3SetTime: the time must be finite": lambda: fmu.setTime(float("nan")),
            "fmi3SetFloat64: V_h is an output": lambda: fmu.setFloat64([vr["V_h"]], [1.0]),
        }.items():
            _refused(call, log, text)
        fmu.setTime(0.5)
        assert fmu.getFloat64([vr["time"]]) == [0.5]
        assert fmu.completedIntegratorStep() == (False, False)
        dx = (ctypes.c_double * 8)()
        fmu.getContinuousStateDerivatives(dx, 8)  # runs on
        nominals = (ctypes.c_double * 8)()
        fmu.getNominalsOfContinuousStates(nominals, 8)
        assert list(nominals) == [1.0] * 8
        fmu.enterEventMode()
        fmu.enterContinuousTimeMode()
    with _me(native, log=log, kind=FMU3Slave) as (cs, _):
        _refused(lambda: cs.fmi3SetContinuousStates(cs.component, x, 8), log,
                 "fmi3SetContinuousStates is not supported by a co-simulation instance")
        _refused(lambda: cs.fmi3EnterEventMode(cs.component), log, "fmi3EnterEventMode is not supported")


def test_a_finite_steering_stop_is_refused_with_the_python_plants_reason(plants):
    """gamma_max or gamma_min finite: the initial event iteration (fmi3UpdateDiscreteStates)
    is fmi3Error with agv_laws.plant.me_refusal's text, the instance is then in the error
    state; simulate_fmu fails; the master says it in one line; co-simulation runs them."""
    native, _ = plants
    for sv in ({"gamma_max": 0.3}, {"gamma_min": -0.25, **LIMITS}):
        log = []
        with _me(native, sv, log) as (fmu, _):
            fmu.enterInitializationMode(startTime=0.0)
            fmu.exitInitializationMode()
            _refused(fmu.updateDiscreteStates, log, law.me_refusal(law.PlantParams(**sv)))
            assert [m for s, m in log] == [law.me_refusal(law.PlantParams(**sv))]
            _refused(fmu.enterContinuousTimeMode, log, "not allowed in the error state")
        with pytest.raises(Exception, match="fmi3UpdateDiscreteStates failed"):
            simulate_fmu(native, fmi_type="ModelExchange", stop_time=0.1, start_values={**TORQUES, **sv})
        assert len(simulate_fmu(native, fmi_type="CoSimulation", stop_time=0.1, start_values={**TORQUES, **sv})) > 1
    with pytest.raises(ConfigError, match="plant rejected its parameters: the steering stop gamma_min = "):
        _closed_loop(0.01, fmus="native", plant="me", parameters={"plant.gamma_max": 0.3})


def _euler(fmu, vr, n, seed):
    """``n`` explicit Euler steps of 1 ms through the Model Exchange calls with random
    torques: the states' bits after each."""
    rng = random.Random(seed)
    x, dx, out = (ctypes.c_double * 8)(), (ctypes.c_double * 8)(), []
    for _ in range(n):
        fmu.setFloat64([vr["M_L"], vr["M_R"]], [rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0)])
        fmu.getContinuousStates(x, 8)
        fmu.getContinuousStateDerivatives(dx, 8)
        fmu.setContinuousStates((ctypes.c_double * 8)(*(a + 1e-3 * b for a, b in zip(x, dx))), 8)
        out.append(_bits(list(x)))
    return out


def test_the_fmu_state_restores_bitwise_in_model_exchange(plants):
    """Saved in continuous-time mode: restored from the handle and from the serialised bytes
    into a fresh Model Exchange instance, the same calls give the same bits; the state of a
    Model Exchange instance is refused by a co-simulation one, and the reverse."""
    native, _ = plants
    log = []
    with _me(native, LIMITS, log) as (a, vr):
        _continuous(a)
        _euler(a, vr, 50, seed=1)
        a.setTime(0.05)
        state = a.getFMUState()
        data = a.serializeFMUState(state)
        first = _euler(a, vr, 100, seed=2)
        a.setFMUState(state)
        assert a.getFloat64([vr["time"]]) == [0.05]
        assert _euler(a, vr, 100, seed=2) == first
        a.freeFMUState(state)
        with _me(native, log=log) as (b, _):
            restored = b.deserializeFMUState(data)
            b.setFMUState(restored)
            b.freeFMUState(restored)
            assert _euler(b, vr, 100, seed=2) == first
        with _me(native, log=log, kind=FMU3Slave) as (cs, _):
            _refused(lambda: cs.deserializeFMUState(data), log,
                     "fmi3DeserializeFMUState: refused, the state is a Model Exchange instance's "
                     "(continuous-time mode), this instance is co-simulation")
            cs.enterInitializationMode(startTime=0.0)
            cs.exitInitializationMode()
            cs_state = cs.getFMUState()
            cs_data = cs.serializeFMUState(cs_state)
            cs.freeFMUState(cs_state)
        _refused(lambda: a.deserializeFMUState(cs_data), log,
                 "refused, the state is a co-simulation instance's (step mode), this instance is Model Exchange")

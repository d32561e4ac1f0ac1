"""The native FMI 3.0 plant as Model Exchange (issue #32, point 4): fmus/fmi3/AgvPlantC.fmu.

It declares the Python FMI 3.0 AgvPlant's ModelExchange beside CoSimulation (the same
derivatives and structure, from the same code: orchestrator.building.fmi3.translate), fmpy
validates it, its right-hand side is agv_laws.plant.me_derivatives bit for bit at random
states (sources/c/AgvPlantC.c on the RK4's stage), fmpy's simulate_fmu integrates it as it
integrates the Python plant (the same bits) and near its co-simulation, the master's closed
loop with it is the Python Model Exchange plant's, calls in the wrong mode are refused with
fmi3Error and a line (sources/c/agv_fmi3.c), and the FMU state restores bitwise in Model
Exchange too. The steering stop is the Python plant's hybrid mode ``at_stop``: the event
indicators and the discrete update are agv_laws.plant.me_indicators and me_event bit for bit
at random states and modes, simulate_fmu and the closed loop with a stop give the Python ME
plant's bits, and the mode is part of the FMU state.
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
    assert md.numberOfContinuousStates == 8 and md.numberOfEventIndicators == 2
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
    assert "#define AGV_N_EVENT_INDICATORS 2" in header
    assert "#define AGV_EVENT_INDICATORS {VR_z_gamma_max, VR_z_gamma_min}" in header
    indicators = [v.attrib for v in n3.find("ModelVariables") if v.get("name").startswith("z_gamma")]
    assert indicators == [v.attrib for v in p3.find("ModelVariables") if v.get("name").startswith("z_gamma")]
    assert [v["valueReference"] for v in indicators] == ["49", "50"]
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


def _continuous(fmu, changed=False):
    """Initialised, the initial event iteration done (``changed``: whether it moves the
    states, as a locked steering's impact does), in continuous-time mode."""
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    assert fmu.updateDiscreteStates() == (False, False, False, changed, False, 0.0)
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
        assert fmu.getNumberOfContinuousStates() == 8 and fmu.getNumberOfEventIndicators() == 2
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
            "fmi3GetEventIndicators: 1 event indicators given, the model has 2": lambda: fmu.getEventIndicators(x, 1),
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


STOPS = {"gamma_max": 0.3, "gamma_min": -0.2}  # [rad] tests/fmi3/test_fmi3_me.py's
# [N m] tests/fmi3/test_fmi3_me.py's torque reversal: a left turn into gamma_max, then (an
# input event at 1 s) a right turn out of it into gamma_min
REVERSAL = np.array([(0.0, 0.2, 0.6), (1.0, 0.2, 0.6), (1.0, 0.6, 0.2), (4.0, 0.6, 0.2)],
                    dtype=[("time", float), ("M_L", float), ("M_R", float)])
STATE_SIZE, AT_STOP = 240, 172  # [bytes] AgvPlantC.c's State, and its field at_stop's offset


def _mode_field(data):
    """The offset in the serialised FMU state ``data`` of the State's at_stop: the State is
    the last STATE_SIZE bytes, after its recorded size (sources/c/agv_fmu.c, agv_snapshot)."""
    assert struct.unpack_from("<Q", data, len(data) - STATE_SIZE - 8) == (STATE_SIZE,)
    return len(data) - STATE_SIZE + AT_STOP


def _mode(fmu):
    """The mode at_stop of the instance ``fmu``, read from its serialised FMU state."""
    state = fmu.getFMUState()
    data = fmu.serializeFMUState(state)
    fmu.freeFMUState(state)
    return struct.unpack_from("<i", data, _mode_field(data))[0]


def _set_mode(fmu, mode):
    """The instance ``fmu`` with its mode at_stop set to ``mode`` (through its FMU state)."""
    state = fmu.getFMUState()
    data = bytearray(fmu.serializeFMUState(state))
    fmu.freeFMUState(state)
    struct.pack_into("<i", data, _mode_field(data), mode)
    restored = fmu.deserializeFMUState(bytes(data))
    fmu.setFMUState(restored)
    fmu.freeFMUState(restored)


def _near_stop_state(rng, p):
    """A random state whose steering is anywhere, or on a stop, within STOP_TOL of it or just
    beyond it: every branch of me_event."""
    x = _random_state(rng)
    stop = rng.choice([s for s in (p.gamma_max, p.gamma_min) if abs(law.params.as_limit(s)) != float("inf")])
    gamma = rng.choice([rng.uniform(-1.5, 1.5), stop, stop + rng.uniform(-2e-9, 2e-9),
                        stop + rng.uniform(-0.05, 0.05)])
    x[4] = x[7] + gamma
    return x


def _indicators(fmu):
    z = (ctypes.c_double * 2)()
    fmu.getEventIndicators(z, 2)
    return _bits(list(z))


@pytest.mark.parametrize("parameters", [STOPS, {**STOPS, **LIMITS}, {"gamma_max": 0.25, **LIMITS, "dt_max": 2.5e-4},
                                        {"gamma_min": 0.1, "gamma_max": 0.1}])
def test_the_indicators_and_events_are_the_python_law_bit_for_bit(plants, parameters):
    """At 300 random states, torques and modes (set through the FMU state; steerings on, near
    and beyond the stops among them), the native event indicators (fmi3GetEventIndicators and
    the variables z_gamma_max, z_gamma_min) are agv_laws.plant.me_indicators and the
    derivatives me_derivatives of the mode, bit for bit; fmi3UpdateDiscreteStates is
    me_event: the states after it, the mode and valuesOfContinuousStatesChanged, bit for bit;
    a second update changes nothing. One stop only, both, limits, a locked steering."""
    native, _ = plants
    p = law.PlantParams(**{k: v for k, v in parameters.items() if k != "dt_max"})
    tau = parameters.get("dt_max", law.params.DT_MAX)
    modes = [law.FREE] + [m for m, s in ((law.AT_MAX, p.gamma_max), (law.AT_MIN, p.gamma_min))
                          if abs(law.params.as_limit(s)) != float("inf")]  # the stops set
    rng = random.Random(4)
    seen = set()
    rest = law.initial_state(p, 0.0, 0.0, 0.0)
    with _me(native, parameters) as (fmu, vr):
        _continuous(fmu, changed=law.me_event(p, rest, 0.0, 0.0, law.FREE)[2])  # the locked one's impact
        for _ in range(300):
            x, torques, mode = _near_stop_state(rng, p), [rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0)], \
                rng.choice(modes)
            fmu.setFloat64([vr["M_L"], vr["M_R"]], torques)
            fmu.setContinuousStates((ctypes.c_double * 8)(*x), 8)
            _set_mode(fmu, mode)
            assert _mode(fmu) == mode
            z = _bits(law.me_indicators(p, x, *torques, mode))
            assert _indicators(fmu) == z == _bits(fmu.getFloat64([vr["z_gamma_max"], vr["z_gamma_min"]])), \
                (x, torques, mode)
            dx = (ctypes.c_double * 8)()
            fmu.getContinuousStateDerivatives(dx, 8)
            assert _bits(list(dx)) == _bits(law.me_derivatives(p, x, *torques, tau, mode)), (x, torques, mode)
            y, new, changed = law.me_event(p, x, *torques, mode)
            fmu.enterEventMode()
            assert fmu.updateDiscreteStates() == (False, False, False, changed, False, 0.0), (x, torques, mode)
            assert fmu.updateDiscreteStates() == (False, False, False, False, False, 0.0)  # idempotent
            fmu.enterContinuousTimeMode()
            back = (ctypes.c_double * 8)()
            fmu.getContinuousStates(back, 8)
            assert _bits(list(back)) == _bits(y) and _mode(fmu) == new, (x, torques, mode)
            assert _indicators(fmu) == _bits(law.me_indicators(p, y, *torques, new))
            seen.add((mode, new, changed))
    assert {(law.FREE, law.FREE, False), (law.FREE, law.AT_MAX, True)} <= seen, seen  # events happened


def test_simulate_fmu_with_the_stops_is_the_python_plant_bit_for_bit(plants):
    """tests/fmi3/test_fmi3_me.py's torque reversal (stops +0.3 / -0.2 rad: hits, holds and
    leaves gamma_max, then hits gamma_min) with simulate_fmu (CVODE, rtol 1e-10, the state
    events located on the indicators): the Python ME plant's result bit for bit, the same
    events included; the steering never beyond a stop by more than 1e-12 rad."""
    native, python = plants
    out = ["x_h", "y_h", "phi_h", "x_b", "y_b", "phi_b", "gamma", "V_h", "phi_h_dot"]
    run = {path: simulate_fmu(path, fmi_type="ModelExchange", stop_time=4.0, start_values=STOPS, input=REVERSAL,
                              output=out, output_interval=0.01, relative_tolerance=1e-10)
           for path in (native, python)}
    me, py = run[native], run[python]
    assert len(me) == len(py) > 401 and me.tobytes() == py.tobytes()  # > 401: the events' rows
    gamma = me["gamma"]
    assert gamma.max() <= 0.3 + 1e-12 and gamma.min() >= -0.2 - 1e-12
    assert np.any(np.abs(gamma - 0.3) < 1e-12) and np.any(np.abs(gamma + 0.2) < 1e-12)  # both reached


def test_the_stop_mode_round_trips_through_the_fmu_state(plants):
    """The mode set at an event (AT_MAX) is in the FMU state: after an event that frees it,
    fmi3SetFMUState and the serialised bytes into a fresh instance give AT_MAX back, with the
    mode's derivatives (der(phi_h) == der(phi_b)); a state with a mode out of range, or a
    stop's mode without that stop, is refused naming the field, and the instance runs on."""
    native, _ = plants
    p = law.PlantParams(**STOPS)
    x = [0.5, 3.0, 1.0, 2.0, 0.35, 0.6, 1.8, 0.03]  # beyond gamma_max, turning out
    log = []

    def rates(fmu):
        dx = (ctypes.c_double * 8)()
        fmu.getContinuousStateDerivatives(dx, 8)
        return list(dx)

    def event(fmu, vr, torques):
        fmu.setFloat64([vr["M_L"], vr["M_R"]], torques)
        fmu.enterEventMode()
        fmu.updateDiscreteStates()
        fmu.enterContinuousTimeMode()
        fmu.setFloat64([vr["M_L"], vr["M_R"]], [0.2, 0.6])

    with _me(native, STOPS, log) as (a, vr):
        _continuous(a)
        a.setContinuousStates((ctypes.c_double * 8)(*x), 8)
        event(a, vr, [0.2, 0.6])
        y, _, _ = law.me_event(p, x, 0.2, 0.6, law.FREE)
        held = rates(a)
        assert _mode(a) == law.AT_MAX and held == law.me_derivatives(p, y, 0.2, 0.6, law.params.DT_MAX, law.AT_MAX)
        assert held[4] == held[7]
        state = a.getFMUState()
        data = a.serializeFMUState(state)
        event(a, vr, [0.6, 0.2])  # pulls out: free
        assert _mode(a) == law.FREE and rates(a) != held
        a.setFMUState(state)
        a.freeFMUState(state)
        assert _mode(a) == law.AT_MAX and rates(a) == held
        with _me(native, STOPS, log) as (b, _):
            restored = b.deserializeFMUState(data)
            b.setFMUState(restored)
            b.freeFMUState(restored)
            assert _mode(b) == law.AT_MAX and rates(b) == held
        bad = bytearray(data)
        for mode, text in ((2, "field at_stop is 2 (must be -1, 0 or 1)"),):
            struct.pack_into("<i", bad, _mode_field(data), mode)
            _refused(lambda: a.deserializeFMUState(bytes(bad)), log, text)
    with _me(native, {"gamma_max": 0.3}, log) as (c, _):
        _continuous(c)
        state = c.getFMUState()
        bad = bytearray(c.serializeFMUState(state))
        c.freeFMUState(state)
        struct.pack_into("<i", bad, _mode_field(bad), law.AT_MIN)
        _refused(lambda: c.deserializeFMUState(bytes(bad)), log, "field at_stop is -1, a stop that is not set")
        assert rates(c) == law.me_derivatives(law.PlantParams(gamma_max=0.3), law.initial_state(p, 0, 0, 0),
                                              0.0, 0.0, law.params.DT_MAX)  # runs on


@pytest.mark.slow  # 25 s: the Python ME plant's run
def test_the_closed_loop_with_a_stop_is_the_python_me_plants(plants):
    """tests/fmi3/test_fmi3_me.py's lemniscate with a steering stop of +-0.88 rad for 3.5 s
    (the hitch reaches it at 2.28 s, is held 1.03 s and leaves it), the plant as Model
    Exchange on the native set: the Python ME plant's run bit for bit, every column."""
    stop = {"plant.gamma_max": 0.88, "plant.gamma_min": -0.88}
    me = _closed_loop(3.5, fmus="native", plant="me", parameters=stop)
    python = _closed_loop(3.5, plant="me", parameters=stop)
    assert me.completed and python.completed and me.result.columns == python.result.columns
    assert all(_bits(me.result.column(c)) == _bits(python.result.column(c)) for c in python.result.columns)
    held = np.abs(me.result.column("plant.gamma")) >= 0.88 - 1e-9
    assert held.sum() > 1000 and not held[-1]  # the stop held, and left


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

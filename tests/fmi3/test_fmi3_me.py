"""The FMI 3.0 AgvPlant as Model Exchange (issue #32, point 4).

The plant's FMI 3.0 FMU declares ModelExchange beside CoSimulation: fmpy validates it, its
derivatives are the law the RK4 integrates (agv_laws.plant), fmpy's simulate_fmu integrates
it, the steering stop is a discrete mode set at state events (hitting, holding and leaving
it as the co-simulation plant does; the mode is part of the FMU state), and the master runs
the closed loop with it (``plant="me"``: orchestrator.cosim.model_exchange) within a stated
tolerance of the co-simulation run, with and without the stop. docs/fmi3.md, "Model
Exchange", has the figures.
"""

import math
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
    order, each with its der()), the steering stop's two event indicators; fmpy finds no
    problem; no other FMI 3.0 FMU declares it but its native twin
    (tests/fmi3/test_fmi3_me_native.py)."""
    assert validate_fmu(plant3) == []
    md = read_model_description(plant3)
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "AgvPlant"
    assert md.numberOfContinuousStates == 8 and md.numberOfEventIndicators == 2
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


STOPS = {"gamma_max": 0.3, "gamma_min": -0.2}  # [rad] the hitch reaches both within 4 s
# [N m] a left turn into gamma_max, then (an input event at 1 s) a right turn out of it into
# gamma_min: hits, holds and leaves a stop, on both sides
REVERSAL = np.array([(0.0, 0.2, 0.6), (1.0, 0.2, 0.6), (1.0, 0.6, 0.2), (4.0, 0.6, 0.2)],
                    dtype=[("time", float), ("M_L", float), ("M_R", float)])


def test_at_the_stop_the_hitch_moves_as_one_body():
    """The law of the mode (agv_laws.plant): at a stop d(phi_h - phi_b)/dt is exactly 0 and
    the other rates are derivatives() where the RK4's effective() clamps at the stop; the
    impact of me_event is the RK4's clamp_steering then constrain, bit for bit; a stop holds
    while me_push > 0 and me_event leaves it when the torques pull out; a second me_event
    changes nothing; no stop: no event, indicators 1."""
    p = law.PlantParams(**STOPS)
    x = [0.5, 3.0, 1.0, 2.0, 0.35, 0.6, 1.8, 0.03]  # 0.02 rad beyond gamma_max, turning out
    y, mode, changed = law.me_event(p, x, 0.2, 0.6, law.FREE)
    assert changed and mode == law.AT_MAX and law.me_push(p, y, 0.2, 0.6, law.AT_MAX) > 0.0
    assert y == law.constrain(p, law.clamp_steering(p, list(x)))  # the RK4's impact
    assert y[4] - y[7] == pytest.approx(0.3, abs=1e-15) and y[:4] == [0.5, y[1], 1.0, 2.0]
    assert law.me_event(p, y, 0.2, 0.6, mode) == (y, law.AT_MAX, False)  # idempotent
    d = law.me_derivatives(p, y, 0.2, 0.6, 1e-3, law.AT_MAX)
    assert d[4] == d[7]  # the same float: gamma stays on the stop
    limited = law.PlantParams(**STOPS, v_wheel_max=0.3)  # V and w scaled: still one float
    y_lim, _, _ = law.me_event(limited, [0.8, *x[1:]], 0.2, 0.6, law.FREE)  # w*scale would round
    Ve, _ = law.wheel_limited(limited, y_lim[0], y_lim[1])  # differently from (V*scale) sin/L_b
    d_lim = law.me_derivatives(limited, y_lim, 0.2, 0.6, 1e-3, law.AT_MAX)
    assert Ve < 0.8 and d_lim[2] == Ve * math.cos(y_lim[4])
    assert d_lim[4] == d_lim[7] == Ve * math.sin(y_lim[4] - y_lim[7]) / p.L_b
    assert d[1] == pytest.approx(d[0] * math.sin(0.3) / p.L_b, rel=1e-12)  # w follows V sin/L_b
    z = law.me_indicators(p, y, 0.2, 0.6, law.AT_MAX)
    assert z[0] == law.me_push(p, y, 0.2, 0.6, law.AT_MAX) and z[1] == pytest.approx(0.5)
    assert law.me_push(p, y, 0.6, 0.2, law.AT_MAX) < 0.0  # the reversed torques pull out
    assert law.me_event(p, y, 0.6, 0.2, law.AT_MAX) == (y, law.FREE, False)  # leaves, continuous
    assert law.me_indicators(p, y, 0.6, 0.2, law.FREE) == [pytest.approx(0.0, abs=1e-15), pytest.approx(0.5)]
    inside = [0.5, 3.0, 1.0, 2.0, 0.3, 0.6, 1.8, 0.03]  # 0.03 rad inside: free, no event
    assert law.me_event(p, inside, 0.2, 0.6, law.FREE) == (inside, law.FREE, False)
    locked = law.PlantParams(gamma_min=0.1, gamma_max=0.1)  # from rest at gamma = 0 < gamma_min
    rest = law.initial_state(locked, 0.0, 0.0, 0.0)
    for torques, mode in (((0.2, 0.6), law.AT_MAX), ((0.6, 0.2), law.AT_MIN)):  # turning left, right
        y, got, changed = law.me_event(locked, rest, *torques, law.FREE)
        assert (got, changed, y[4] - y[7]) == (mode, True, pytest.approx(0.1, abs=1e-15)), torques
        assert law.me_event(locked, y, *torques, got) == (y, mode, False)
    free = law.PlantParams()
    assert law.me_event(free, x, 0.2, 0.6, law.FREE) == (x, law.FREE, False)
    assert law.me_indicators(free, x, 0.2, 0.6, law.FREE) == [1.0, 1.0]


def test_simulate_fmu_hits_holds_and_leaves_the_stops_as_the_rk4_does(plant3):
    """fmpy's simulate_fmu (CVODE, rtol 1e-10, the torque reversal an input event) against the
    co-simulation plant with 10 us RK4 sub-steps: positions and headings within 1e-8 m / rad
    (measured 5.3e-10; 7.3e-9 at 0.1 ms sub-steps: the RK4's own error, and the RK4 halts
    within its STOP_TOL = 1e-9 rad of a stop), the speeds V_h, phi_h_dot within 1e-7 (measured
    1.7e-8: the impact sets phi_h_dot to the body's rate, as the RK4's projection), the
    steering never beyond a stop by more than 1e-12 rad (measured 2e-16: the event's reset
    puts it on the stop, the mode keeps it there), and both stops reached and gamma_max left."""
    out = ["x_h", "y_h", "phi_h", "x_b", "y_b", "phi_b", "gamma", "V_h", "phi_h_dot"]
    me = simulate_fmu(plant3, fmi_type="ModelExchange", stop_time=4.0, start_values=STOPS,
                      input=REVERSAL, output=out, output_interval=0.01, relative_tolerance=1e-10,
                      record_events=False)
    cs = simulate_fmu(plant3, fmi_type="CoSimulation", stop_time=4.0, input=REVERSAL,
                      start_values=dict(STOPS, dt_max=1e-5), output=out, output_interval=0.01)
    assert len(me) == len(cs) == 401
    diff = {c: float(np.max(np.abs(me[c] - cs[c]))) for c in out}
    assert max(diff[c] for c in out[:7]) < 1e-8 and max(diff["V_h"], diff["phi_h_dot"]) < 1e-7, diff
    gamma, t = me["gamma"], me["time"]
    assert gamma.max() <= 0.3 + 1e-12 and gamma.min() >= -0.2 - 1e-12
    assert np.all(np.abs(gamma[(t >= 0.5) & (t <= 1.0)] - 0.3) < 1e-12)  # held at gamma_max
    assert gamma[t == 1.2] < 0.2 and np.all(np.abs(gamma[t >= 2.5] + 0.2) < 1e-12)  # left; at gamma_min


def test_the_stop_mode_is_part_of_the_fmu_state(plant3):
    """The mode at_stop, set at an event, is restored by fmi3SetFMUState and through
    fmi3SerializeFMUState / fmi3DeserializeFMUState: the rates are the law's of the mode
    (agv_laws.plant.me_derivatives: at the stop der(phi_h) == der(phi_b)), free after an
    event with torques that pull out of the stop, and at the stop again once restored."""
    from ctypes import c_double
    p = law.PlantParams(**STOPS)
    fmu, vr = _me_instance(plant3, STOPS)
    fmu.enterContinuousTimeMode()
    fmu.setFloat64([vr["M_L"], vr["M_R"]], [0.2, 0.6])
    x = [0.5, 3.0, 1.0, 2.0, 0.35, 0.6, 1.8, 0.03]  # beyond gamma_max, turning out
    fmu.setContinuousStates((c_double * 8)(*x), 8)

    def event(torques):
        fmu.setFloat64([vr["M_L"], vr["M_R"]], torques)
        fmu.enterEventMode()
        while fmu.updateDiscreteStates()[0]:
            pass
        fmu.enterContinuousTimeMode()
        fmu.setFloat64([vr["M_L"], vr["M_R"]], [0.2, 0.6])  # the rates below: these torques

    def rates():
        d, y = (c_double * 8)(), (c_double * 8)()
        fmu.getContinuousStateDerivatives(d, 8)
        fmu.getContinuousStates(y, 8)
        return list(d), list(y)

    def law_rates(mode, y):
        return law.me_derivatives(p, y, 0.2, 0.6, law.params.DT_MAX, mode)  # tau = dt_max

    event([0.2, 0.6])
    at_stop, y = rates()
    assert at_stop == law_rates(law.AT_MAX, y) and at_stop[4] == at_stop[7]
    state = fmu.getFMUState()
    data = fmu.serializeFMUState(state)
    event([0.6, 0.2])  # pulls out: free
    free, y_free = rates()
    assert y_free == y and free == law_rates(law.FREE, y) and free[1] != at_stop[1]
    fmu.setFMUState(state)
    assert rates() == (at_stop, y)
    event([0.6, 0.2])
    assert rates() == (free, y)
    fmu.setFMUState(fmu.deserializeFMUState(data))
    assert rates() == (at_stop, y)
    fmu.freeFMUState(state)
    fmu.terminate()
    fmu.freeInstance()


def test_update_discrete_states_writes_every_flag(plant3):
    """fmi3UpdateDiscreteStates writes each of its flags, whatever the host put there: a host
    that starts them true (fmusim does) sees no further iteration, no termination, no new
    nominals and no time event (pythonfmu3 0.3.4 reads discreteStatesNeedUpdate and
    nominalContinuousStatesChanged by these names: agv_laws.fmi3.model_exchange sets both),
    and valuesOfContinuousStatesChanged is true only where the event moved the state."""
    from ctypes import byref, c_double
    from fmpy.fmi3 import fmi3Boolean, fmi3Float64

    def update(fmu):
        flags = [fmi3Boolean(True) for _ in range(5)]
        t = fmi3Float64(-1.0)
        fmu.fmi3UpdateDiscreteStates(fmu.component, *(byref(f) for f in flags), byref(t))
        return [f.value for f in flags]

    fmu, vr = _me_instance(plant3, STOPS)
    # need update, terminate, nominals changed, values changed, time event defined
    assert update(fmu) == [False, False, False, False, False]  # at rest, inside the stops
    fmu.enterContinuousTimeMode()
    fmu.setContinuousStates((c_double * 8)(0.5, 3.0, 1.0, 2.0, 0.35, 0.6, 1.8, 0.03), 8)
    fmu.enterEventMode()  # beyond gamma_max, turning out: the impact moves phi_h onto it
    assert update(fmu) == [False, False, False, True, False]
    assert update(fmu) == [False, False, False, False, False]  # idempotent
    fmu.terminate()
    fmu.freeInstance()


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


@pytest.mark.slow
def test_the_closed_loop_with_a_steering_stop_stays_near_the_cs_run(plant3):
    """The lemniscate for 3.5 s with a steering stop of +-0.88 rad: the free run turns to
    0.906 rad at 2.7 s, so the hitch reaches the stop at 2.28 s, is held 1.03 s and leaves it
    at 3.315 s. The Model Exchange plant with the mode at_stop (an input event at each
    communication point ends the mode when the new torques pull out) stays within the
    tolerance above of the co-simulation plant (measured 5.1e-7 m and 1.5e-7 m; the steering
    4.3e-6 rad after the leave: while the stop holds, the PI integrators wind up against it
    and carry the runs' 1e-7 differences into a yaw torque 1.5e-2 N m apart, which the stop
    absorbs until the hitch leaves; the plant alone with the same torques agrees to 1.3e-7
    rad), the steering never beyond the stop by more than 1e-12 rad (measured 1e-16), and
    both runs held on the stop on the same steps within 2, and off it at the end."""
    stop = {"plant.gamma_max": 0.88, "plant.gamma_min": -0.88}
    me = _closed_loop(3.5, plant="me", parameters=stop)
    cs = _closed_loop(3.5, parameters=stop)
    assert me.completed and cs.completed
    dxy, dmae = _difference(me, cs)
    assert dxy < 1e4 * model_exchange.RTOL and dmae < 1e-6, (dxy, dmae)
    gamma = me.result.column("plant.gamma")
    assert np.max(np.abs(gamma)) <= 0.88 + 1e-12
    held = [np.abs(r.result.column("plant.gamma")) >= 0.88 - 1e-9 for r in (me, cs)]
    assert all(h.sum() > 1000 and not h[-1] for h in held), [h.sum() for h in held]
    assert abs(int(held[0].sum()) - int(held[1].sum())) <= 2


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


class _Chattering:
    """A solver and an FMU that never settle: every solver step ends at an event 1e-15 s on,
    and fmi3UpdateDiscreteStates asks for another iteration for ``need`` calls."""

    def __init__(self, need=0):
        self.steps, self.updates, self.need = 0, 0, need

    def reset(self, t):
        pass

    def step(self, t, end):
        self.steps += 1
        return True, None, t + 1e-15

    def call(self, function, *args):
        assert function == "updateDiscreteStates"
        self.updates += 1
        return self.updates <= self.need, False, False, False, False, 0.0

    enterEventMode = enterContinuousTimeMode = setTime = staticmethod(lambda *a: None)


@pytest.mark.parametrize("need, counted, message", [
    (0, "steps", f"more than {model_exchange.MAX_EVENTS} state events in one communication step"),
    (10 ** 6, "updates", f"still needed an update after {model_exchange.MAX_ITERATIONS} iterations"),
])
def test_a_model_that_never_settles_fails_its_step_instead_of_hanging(need, counted, message):
    """Chattering (an event indicator that changes sign again at once) and an event iteration
    that never ends fail the step with fmi3Error and a line in the log after the bounds, so
    the master reports a fault (a plant whose me_push had its sign flipped hung the suite);
    a real plant has at most two events in a 1 ms step and settles in one iteration."""
    fake = _Chattering(need)
    slave = model_exchange.MeSlave.__new__(model_exchange.MeSlave)
    slave.fmu, slave.solver, slave.call = fake, fake, fake.call
    slave.nz, slave._failures, slave.log = 2, [], []
    assert slave._step(None, 1.0, 1e-3, True) == 3
    assert len(slave.log) == 1 and message in slave.log[0], slave.log
    bound = model_exchange.MAX_EVENTS if counted == "steps" else model_exchange.MAX_ITERATIONS
    assert getattr(fake, counted) == bound + (counted == "steps")

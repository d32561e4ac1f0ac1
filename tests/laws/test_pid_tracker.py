"""PidTracker.fmu through fmpy against hand-worked values of the PID law (43).

Reading built (docs/model.md): e = signed lateral error e_lat of the controlled point
h = (x_h + a cos phi_h, y_h + a sin phi_h) in the frame of the desired point,
w = Kp*e + Ki*sum(e*h) + Kd*(e - e_prev)/h (derivative 0 on the first step),
u = v_refd.

Tolerance: the expected values below are worked by hand in exact decimal
arithmetic; the FMU computes them in double precision with a handful of
operations (sin/cos of pi/2 are exact to ~1e-16), so 1e-12 absolute is far above
round-off and far below any modelling mistake (the smallest term checked,
Ki*integral, is 6e-3).
"""

import math

import pytest
from conftest import open_fmu
from fmpy import read_model_description

from orchestrator.cosim.master import simulate
from orchestrator.cosim.figure2 import figure2_system
from orchestrator.errors import ConfigError

TOL = 1e-12
INPUTS = ("x_d", "y_d", "phi_d", "dx_d", "dy_d", "v_refd", "x_h", "y_h", "phi_h")  # the LPC's
OUTPUTS = ("u", "w", "e", "e_x", "e_y", "e_lat", "V")


def step(fmu, vr, t, h, **inputs):
    names = list(inputs)
    fmu.setReal([vr[n] for n in names], [float(inputs[n]) for n in names])
    fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    return dict(zip(OUTPUTS, fmu.getReal([vr[n] for n in OUTPUTS])))


def test_interface_is_the_lpc_trackers(fmu_dir):
    """LpcTracker's inputs and outputs (names, causality, order), then the input e_gui;
    parameters Kp, Ki, Kd, a, then error_signal (Integer, default 1); the variables
    appended last, so the earlier value references are unchanged."""
    def signals(md, causality):
        return [v.name for v in md.modelVariables if v.causality == causality]
    pid = read_model_description(str(fmu_dir / "PidTracker.fmu"))
    lpc = read_model_description(str(fmu_dir / "LpcTracker.fmu"))
    assert signals(lpc, "input") == list(INPUTS)
    assert signals(pid, "input") == list(INPUTS) + ["e_gui"]
    assert signals(pid, "output") == signals(lpc, "output") == list(OUTPUTS)
    assert signals(pid, "parameter") == ["Kp", "Ki", "Kd", "a", "error_signal"]
    by_vr = sorted(pid.modelVariables, key=lambda v: v.valueReference)
    assert [v.name for v in by_vr[-2:]] == ["error_signal", "e_gui"]
    assert [v.valueReference for v in by_vr] == list(range(len(by_vr)))
    signal = next(v for v in pid.modelVariables if v.name == "error_signal")
    assert signal.type == "Integer" and int(signal.start) == 1


def test_pid_law_43_hand_worked(fmu_dir):
    """Two steps with phi_d = 0: proportional, integral and derivative terms by hand."""
    gains = {"Kp": 2.0, "Ki": 3.0, "Kd": 0.5, "a": 0.1}
    h = 0.01
    pose = dict(x_h=0.0, y_h=0.0, phi_h=0.0)  # controlled point h = (0.1, 0)
    with open_fmu(fmu_dir / "PidTracker.fmu", parameters=gains) as (fmu, vr):
        # step 1: e_lat = 0.2 - 0 = 0.2; integral = 0.2*0.01 = 0.002; derivative 0
        # w = 2*0.2 + 3*0.002 = 0.406
        out = step(fmu, vr, 0.0, h, x_d=1.0, y_d=0.2, phi_d=0.0, dx_d=0.7, dy_d=0.0,
                   v_refd=0.7, **pose)
        assert out["e_lat"] == pytest.approx(0.2, abs=TOL)
        assert out["w"] == pytest.approx(0.406, abs=TOL)
        assert out["u"] == pytest.approx(0.7, abs=TOL)  # u = v_refd, not a PID output
        assert out["e_x"] == pytest.approx(0.9, abs=TOL)
        assert out["e_y"] == pytest.approx(0.2, abs=TOL)
        assert out["e"] == pytest.approx(math.sqrt(0.81 + 0.04), abs=TOL)
        assert out["V"] == pytest.approx(0.5 * (0.81 + 0.04), abs=TOL)
        # step 2: e_lat = 0.25; integral = 0.002 + 0.0025 = 0.0045;
        # derivative = (0.25 - 0.2)/0.01 = 5; w = 0.5 + 0.0135 + 2.5 = 3.0135
        out = step(fmu, vr, h, h, x_d=1.0, y_d=0.25, phi_d=0.0, v_refd=0.3, **pose)
        assert out["w"] == pytest.approx(3.0135, abs=TOL)
        assert out["u"] == pytest.approx(0.3, abs=TOL)


def test_lateral_error_is_measured_in_the_desired_frame(fmu_dir):
    """phi_d = phi_h = pi/2: the lateral axis is -x, and the controlled point is a ahead in +y.

    h = (1, 1 + 0.1); hd - h = (-0.3, 0.4); e_lat = -sin(pi/2)*(-0.3) + cos(pi/2)*0.4 = 0.3
    (desired point to the left of the path direction -> positive -> turn left, w > 0).
    Only Kp = 4: w = 4*0.3 = 1.2.
    """
    gains = {"Kp": 4.0, "Ki": 0.0, "Kd": 0.0, "a": 0.1}
    with open_fmu(fmu_dir / "PidTracker.fmu", parameters=gains) as (fmu, vr):
        out = step(fmu, vr, 0.0, 1e-3, x_d=0.7, y_d=1.5, phi_d=math.pi / 2, dx_d=0.0,
                   dy_d=1.0, v_refd=1.0, x_h=1.0, y_h=1.0, phi_h=math.pi / 2)
        assert out["e_lat"] == pytest.approx(0.3, abs=TOL)
        assert out["e_x"] == pytest.approx(-0.3, abs=TOL)
        assert out["e_y"] == pytest.approx(0.4, abs=TOL)
        assert out["e"] == pytest.approx(0.5, abs=TOL)
        assert out["w"] == pytest.approx(1.2, abs=TOL)


def test_bad_offset_is_rejected_at_initialisation(fmu_dir):
    """Through the master (FMI only): exitInitializationMode fails with the FMU's own message.
    (Non-finite gains are already refused by the master's own parameter check.)"""
    name, value, words = "a", -0.1, "a must be finite and >= 0 m"
    system = figure2_system("lemniscate", "pid", fmu_dir)
    system.components["tracker"].parameters[name] = value
    system.stop = 0.002
    try:
        simulate(system)
    except ConfigError as exc:
        assert words in str(exc), str(exc)
    else:
        raise AssertionError(f"tracker.{name} = {value!r} was accepted")


def test_default_gains_are_table_2_lemniscate_as_in_gains_paper(fmu_dir):
    # Table 2 lives in gains/paper.toml; the FMU's start values must be its lemniscate row
    import tomllib

    from fmpy import read_model_description

    from orchestrator.paths import ROOT
    table2 = tomllib.loads((ROOT / "gains" / "paper.toml").read_text())["pid"]["lemniscate"]
    md = read_model_description(str(fmu_dir / "PidTracker.fmu"))
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    assert {k: start[k] for k in ("Kp", "Ki", "Kd")} == table2


def test_error_signal_1_ignores_the_guidance_input(fmu_dir):
    """error_signal = 1 (explicit): the hand-worked steps of test_pid_law_43_hand_worked
    come out with an e_gui input far from e_lat (0.9, then -0.4)."""
    gains = {"Kp": 2.0, "Ki": 3.0, "Kd": 0.5, "a": 0.1, "error_signal": 1}
    pose = dict(x_h=0.0, y_h=0.0, phi_h=0.0)
    with open_fmu(fmu_dir / "PidTracker.fmu", parameters=gains) as (fmu, vr):
        out = step(fmu, vr, 0.0, 0.01, x_d=1.0, y_d=0.2, phi_d=0.0, dx_d=0.7, dy_d=0.0,
                   v_refd=0.7, e_gui=0.9, **pose)
        assert out["w"] == pytest.approx(0.406, abs=TOL)
        out = step(fmu, vr, 0.01, 0.01, x_d=1.0, y_d=0.25, phi_d=0.0, v_refd=0.3, e_gui=-0.4, **pose)
        assert out["w"] == pytest.approx(3.0135, abs=TOL)


def test_error_signal_2_applies_43_to_the_guidance_error(fmu_dir):
    """error_signal = 2: (43) on the input e_gui; the error outputs stay those against hd(t).

    Step 1: e_gui = 0.1; integral = 0.1*0.01 = 0.001; derivative 0; w = 2*0.1 + 3*0.001 = 0.203.
    Step 2: e_gui = -0.05; integral = 0.001 - 0.0005 = 0.0005; derivative = (-0.05 - 0.1)/0.01
    = -15; w = -0.1 + 0.0015 - 7.5 = -7.5985. Meanwhile e_lat = 0.2, then 0.25 (as in the
    hand-worked e_lat case), which would give 0.406 and 3.0135."""
    gains = {"Kp": 2.0, "Ki": 3.0, "Kd": 0.5, "a": 0.1, "error_signal": 2}
    pose = dict(x_h=0.0, y_h=0.0, phi_h=0.0)
    with open_fmu(fmu_dir / "PidTracker.fmu", parameters=gains) as (fmu, vr):
        out = step(fmu, vr, 0.0, 0.01, x_d=1.0, y_d=0.2, phi_d=0.0, dx_d=0.7, dy_d=0.0,
                   v_refd=0.7, e_gui=0.1, **pose)
        assert out["w"] == pytest.approx(0.203, abs=TOL)
        assert out["e_lat"] == pytest.approx(0.2, abs=TOL)
        assert out["u"] == pytest.approx(0.7, abs=TOL)
        out = step(fmu, vr, 0.01, 0.01, x_d=1.0, y_d=0.25, phi_d=0.0, v_refd=0.3, e_gui=-0.05,
                   **pose)
        assert out["w"] == pytest.approx(-7.5985, abs=TOL)
        assert out["e_lat"] == pytest.approx(0.25, abs=TOL)
        assert out["e_y"] == pytest.approx(0.25, abs=TOL)


@pytest.mark.parametrize("value", [0, 3, -1])
def test_unknown_error_signal_is_rejected_at_initialisation(fmu_dir, value):
    system = figure2_system("lemniscate", "pid", fmu_dir)
    system.components["tracker"].parameters["error_signal"] = value
    system.stop = 0.002
    with pytest.raises(ConfigError, match=r"error_signal must be one of \[1, 2\] \(.*1 e_lat.*2 e_gui"
                       + f".*got {value}"):
        simulate(system)

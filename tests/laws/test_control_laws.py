"""The LPC tracker FMU's fused step equals the readable laws bit for bit
(sources/agv_laws/control.py: ``lpc_step`` against ``lpc``, ``controlled_point`` and
``tracking_errors``). A unit test on the laws (the orchestrator never imports them)."""

import math
import random

import pytest

from agv_laws import control
from agv_laws.fmi_adapter import OUTPUT
from agv_laws.tracker_interface import TRACKER_SIGNALS


def test_lpc_step_is_bitwise_the_readable_laws():
    # exact equality: the fused step evaluates the same expressions in the same order, only
    # cos/sin of the heading are taken once; any reordering would show in some of 5000 draws
    rng = random.Random(5)
    for _ in range(5000):
        x_d, y_d, x_h, y_h = (rng.uniform(-3, 3) for _ in range(4))
        phi_d, phi_h = rng.uniform(-10, 10), rng.uniform(-10, 10)
        dx_d, dy_d = rng.uniform(-1, 1), rng.uniform(-1, 1)
        K, a = rng.uniform(0.1, 3), rng.uniform(0.01, 0.5)
        s = control.TrackerInputs(x_d, y_d, phi_d, dx_d, dy_d, x_h, y_h, phi_h)
        u, w = control.lpc(s, K, a)
        hx, hy = control.controlled_point(x_h, y_h, phi_h, a)
        errors = control.tracking_errors(x_d, y_d, phi_d, hx, hy)
        assert control.lpc_step(s, K, a) == \
            (u, w) + errors


def test_lpc_step_returns_the_tracker_outputs_in_interface_order():
    # the FMU publishes lpc_step's tuple under the interface's output names, in order
    names = [v.name for v in TRACKER_SIGNALS if v.kind == OUTPUT]
    assert names == ["u", "w", "e", "e_x", "e_y", "e_lat", "V"]
    # on the path, heading along x, point a ahead: no error, u = dx_d, w = dy_d / a
    out = control.lpc_step(control.TrackerInputs(x_d=1.08, y_d=0.0, phi_d=0.0, dx_d=0.3,
                                                 dy_d=0.1, x_h=1.0, y_h=0.0, phi_h=0.0),
                           K=2.0, a=0.08)
    assert out[2:] == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert out[0] == 0.3 and math.isclose(out[1], 0.1 / 0.08, rel_tol=1e-15)


def test_inverse_kinematics_14_hand_worked():
    # (14): v_L = u - w L_h/2, v_R = u + w L_h/2; u = 0.5 m/s, w = 2 rad/s, L_h = 0.47 m:
    # w L_h/2 = 0.47, so v_L = 0.03 and v_R = 0.97 m/s (exact to rounding: 1e-15)
    v_L, v_R = control.inverse_kinematics(0.5, 2.0, 0.47)
    assert v_L == pytest.approx(0.03, abs=1e-15) and v_R == pytest.approx(0.97, abs=1e-15)
    # turning on the spot: u = 0 gives opposite wheel speeds
    assert control.inverse_kinematics(0.0, 1.0, 0.5) == (-0.25, 0.25)


def test_pi_15_17_hand_worked_with_conditional_integration():
    """(15)-(17) on the law itself (the FMU tests exercise it only through pythonfmu):
    e = v_ref - v, I += e h, M = Kp e + Ki I; saturated at +-M_max, the integrator frozen
    while the error drives further into the limit, and running again when it leaves it.
    Every number is exact in binary (halves and quarters), so equality is exact."""
    pi = control.PiController(Kp=2.0, Ki=4.0)  # no limit
    assert pi.step(1.5, 0.5, 0.25) == 2.0 * 1.0 + 4.0 * 0.25  # e = 1, I = 0.25: M = 3
    assert pi.integral == 0.25
    assert pi.step(0.0, 0.5, 0.5) == 2.0 * -0.5 + 4.0 * 0.0  # e = -0.5, I = 0.25 - 0.25 = 0
    assert pi.integral == 0.0
    sat = control.PiController(Kp=2.0, Ki=4.0, M_max=1.0)
    assert sat.step(2.0, 0.0, 0.5) == 1.0  # M = 4 + 4 = 8 > 1: clamped, e > 0: I held at 0
    assert sat.integral == 0.0
    assert sat.step(0.25, 0.0, 0.5) == 1.0  # M = 2 * 0.25 + 4 * 0.125 = 1.0 = M_max exactly
    assert sat.integral == 0.125  # not saturated (M == M_max is inside): I runs
    assert sat.step(-2.0, 0.0, 0.5) == -1.0  # M = -4 + 4 * (0.125 - 1) = -7.5 < -1, e < 0: I held
    assert sat.integral == 0.125
    # saturated above but the error is negative (it drives out of the limit): I runs
    up = control.PiController(Kp=0.0, Ki=8.0, M_max=1.0)
    up.integral = 1.0
    assert up.step(-0.5, 0.0, 0.5) == 1.0 and up.integral == 0.75  # M = 8 * 0.75 = 6 > 1
    # saturated above with an error between 0 and 1 (it drives further in): I held
    assert up.step(0.5, 0.0, 0.5) == 1.0 and up.integral == 0.75  # M = 8 * 1.0 = 8 > 1
    # exactly at the lower limit (M = -M_max is inside): I runs, though the error is < 0
    edge = control.PiController(Kp=2.0, Ki=4.0, M_max=1.0)
    assert edge.step(-0.25, 0.0, 0.5) == -1.0 and edge.integral == -0.125  # -0.5 - 0.5
    # saturated below with a positive error: I runs too
    down = control.PiController(Kp=0.0, Ki=8.0, M_max=1.0)
    down.integral = -1.0
    assert down.step(0.5, 0.0, 0.5) == -1.0 and down.integral == -0.75


def test_pid_43_hand_worked():
    """(43) on the law itself: w = Kp e + Ki sum(e h) + Kd (e - e_prev)/h, no derivative on
    the first step (backward difference needs a previous error). Exact binary numbers."""
    pid = control.PidTracker(Kp=2.0, Ki=4.0, Kd=0.5)
    assert pid.step(0.25, 0.5) == 2.0 * 0.25 + 4.0 * 0.125 + 0.0  # first step: no kick
    assert pid.integral == 0.125 and pid.previous == 0.25
    # e = -0.75: I = 0.125 - 0.375 = -0.25, de/dt = (-0.75 - 0.25) / 0.5 = -2
    assert pid.step(-0.75, 0.5) == 2.0 * -0.75 + 4.0 * -0.25 + 0.5 * -2.0
    assert pid.integral == -0.25 and pid.previous == -0.75
    assert control.PidTracker(Kp=0.0, Ki=0.0, Kd=1.0).step(3.0, 0.25) == 0.0

"""The heading turns at the yaw rate the plant reports, on every step of the realistic runs.

Issue #29 (1): a steering-rate limit that moved ``phi_h`` back but kept the yaw-rate state made
``plant.phi_h_dot`` 37 rad/s away from the heading's own rate. These tests take the rate from the
timeseries a user gets (``plant.phi_h`` and ``plant.phi_h_dot`` at the communication points) and
compare it with the finite difference ``dphi_h/dt = (phi_h[k+1] - phi_h[k]) / h``.

What a sampled rate can match is bounded by the physics (docs/model.md, "Steering limit"): at
full wheel torque the drive unit's yaw acceleration (2) is

    a_max = ((2 M_max + 2 F_sw) L_h / (2 R_h) + F_sh) / I_h = 683 rad/s^2

(M_max = 15 N m in scenarios/realistic.toml, Table 1's L_h, R_h, I_h, F_sw, F_sh), so over one
1 ms step the rate changes by up to 0.68 rad/s and the step's mean rate (the finite difference)
sits up to a_max h / 2 = 0.34 rad/s from the rate at either end. At the steering stop's
inelastic impact the rate jumps. Hence three checks, each failing for the old defect:

1. on every step the finite difference lies between the rates at the step's two ends, give or
   take a_max h (the mean of a rate that moves by at most a_max h besides one jump);
2. on every step without a jump it is within a_max h / 4 of the trapezoid mean of the two ends
   (the worst case of a rate whose slope turns from +a_max to -a_max inside the step);
3. the issue's figure itself, max |phi_h_dot - dphi_h/dt| < 0.05 rad/s at the step's end, on
   every step without a jump, at h = 0.1 ms, where a_max h / 2 = 0.034 rad/s.
"""

import numpy as np
import pytest

from orchestrator.config import make_system
from orchestrator.cosim.master import simulate
from orchestrator.paths import ROOT

SCENARIO = ROOT / "scenarios" / "realistic.toml"
# Table 1 (sources/agv_laws/params.py) and the scenario's M_max, read back from the run
VISCOUS = 1.01  # the viscous terms F_vw v / R_h and F_vh w add < 0.1 % at 1.3 m/s, 4 rad/s


def a_max(parameters):
    """The drive unit's largest yaw acceleration [rad/s^2] at full torque, from (1), (2), (4)."""
    p, m = parameters["plant"], max(parameters["pi_left"]["M_max"], parameters["pi_right"]["M_max"])
    return ((2 * m + 2 * p["F_sw"]) * p["L_h"] / (2 * p["R_h"]) + p["F_sh"]) / p["I_h"] * VISCOUS


def rates(curve, controller, step, stop):
    """(finite difference, rate at the step's start, at its end, a_max h) of a realistic run."""
    r = simulate(make_system(curve, controller=controller, scenario=SCENARIO, fmus="native",
                             step=step, stop=stop))
    t, phi, w = r.column("time"), r.column("plant.phi_h"), r.column("plant.phi_h_dot")
    assert len(t) > 1000, (curve, controller)  # the check needs a run, not its first steps
    return np.diff(phi) / np.diff(t), w[:-1], w[1:], a_max(r.parameters) * step


RUNS = [("circle", "lpc-tricycle", 40.0),  # the issue's example (lost at 2.9 s, at the stop)
        ("circle", "stanley", 40.0),  # 36,000 steps at the stop, ~200 impacts
        ("ellipse", "pid", 40.0),  # the largest departure from the trapezoid mean
        ("lemniscate", "lpc", 40.0)]  # inside the stop, the rate limit and the torque bind


@pytest.mark.parametrize("curve,controller,stop", RUNS)
def test_the_heading_turns_at_the_reported_yaw_rate(fmu_dir, curve, controller, stop):
    fd, w0, w1, slack = rates(curve, controller, 1e-3, stop)
    assert 0.6 < slack < 0.7  # 683 rad/s^2 x 1 ms
    # 1: between the ends' rates, give or take a_max h (the old defect: 37 rad/s outside)
    outside = np.maximum(np.minimum(w0, w1) - fd, fd - np.maximum(w0, w1))
    assert outside.max() <= slack, outside.max()
    # 2: without a jump, within a_max h / 4 of the trapezoid mean (measured 0.094-0.114)
    smooth = np.abs(w1 - w0) <= slack
    assert smooth.mean() > 0.97  # jumps are the stop's impacts: a few per cent of the steps
    trap = np.abs(fd - 0.5 * (w0 + w1))[smooth]
    assert trap.max() <= slack / 4, trap.max()


@pytest.mark.parametrize("curve,controller", [("circle", "stanley"), ("ellipse", "pid")])
def test_the_issue_figure_holds_at_a_tenth_of_a_millisecond(fmu_dir, curve, controller):
    fd, w0, w1, slack = rates(curve, controller, 1e-4, 10.0)
    smooth = np.abs(w1 - w0) <= slack
    end = np.abs(w1 - fd)[smooth]
    assert end.max() < 0.05, end.max()  # measured 0.034 = a_max h / 2
    assert end.max() <= slack / 2 * 1.01  # and it is the physics' bound, not a margin

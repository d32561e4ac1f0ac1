"""The standard geometric trackers (sources/agv_laws/geometric.py), by hand, and in the loop.

Pure pursuit (Coulter 1992): the arc tangent to the heading through the goal point has the
curvature 2 y_v / l^2. Stanley (Thrun et al. 2006, Hoffmann et al. 2007): delta = psi +
atan(k e / (k_soft + v)), clipped, driving the front point like a bicycle of wheelbase a.
"""

import math

import pytest

from agv_laws.geometric import point_errors, pure_pursuit, stanley
from orchestrator import simulate


def test_pure_pursuit_arc_through_the_goal_point():
    # goal (1, 1) from the origin heading +x: the unit circle centred (0, 1) passes through
    # both points tangent to the heading, so gamma = 1/m exactly (2*1/2)
    u, w, gamma = pure_pursuit(1.0, 1.0, 0.0, 0.0, 0.0, 0.4)
    assert (u, w, gamma) == (0.4, 0.4, 1.0)
    # the same geometry turned by +90 deg about (2, -1): only rounding of cos(pi/2) (~1e-16)
    u, w, gamma = pure_pursuit(2.0 - 1.0, -1.0 + 1.0, 2.0, -1.0, math.pi / 2, 0.4)
    assert gamma == pytest.approx(1.0, abs=1e-15)
    # a goal to the right turns right; straight ahead, none; on the axle, none (no arc)
    assert pure_pursuit(1.0, -1.0, 0.0, 0.0, 0.0, 0.4)[2] == -1.0
    assert pure_pursuit(3.0, 0.0, 0.0, 0.0, 0.0, 0.4)[2] == 0.0
    assert pure_pursuit(0.0, 0.0, 0.0, 0.0, 0.0, 0.4)[1:] == (0.0, 0.0)


def test_stanley_terms_by_hand():
    a, v = 0.08, 0.3
    # on the path and aligned: no steering
    assert stanley(0.0, 1.0, 1.0, v, k=2.0, k_soft=0.1, delta_max=1.2, a=a) == (v, 0.0, 0.0)
    # heading error only: delta = psi, w = v tan(psi)/a (the front point's velocity turns by psi)
    _, w, delta = stanley(0.0, 0.3, 0.0, v, k=2.0, k_soft=0.1, delta_max=1.2, a=a)
    assert delta == pytest.approx(0.3, abs=1e-16) and w == pytest.approx(v * math.tan(0.3) / a, rel=1e-15)
    # cross-track error only (path 5 cm to the left): delta = atan(k e / (k_soft + v)) > 0
    _, _, delta = stanley(0.05, 0.0, 0.0, v, k=2.0, k_soft=0.1, delta_max=1.2, a=a)
    assert delta == math.atan(2.0 * 0.05 / 0.4) > 0
    # the heading error is taken across the +-pi seam: pi - 0.1 against -pi + 0.1 is -0.2
    _, _, delta = stanley(0.0, math.pi - 0.1, -math.pi + 0.1, v, k=2.0, k_soft=0.1, delta_max=1.2, a=a)
    assert delta == pytest.approx(-0.2, abs=1e-15)
    # clipped both ways
    assert stanley(0.0, 1.5, 0.0, v, k=2.0, k_soft=0.1, delta_max=1.2, a=a)[2] == 1.2
    assert stanley(-5.0, 0.0, 0.0, v, k=20.0, k_soft=0.1, delta_max=1.2, a=a)[2] == -1.2


def test_point_errors_are_the_lpcs():
    from agv_laws.control import TrackerInputs, lpc_step
    s = TrackerInputs(x_d=0.7, y_d=-0.2, phi_d=0.4, dx_d=0.1, dy_d=0.05, x_h=0.6, y_h=-0.25, phi_h=0.3)
    lpc = lpc_step(s, 1.5, 0.08)
    mine = point_errors(0.7, -0.2, 0.4, 0.6, -0.25, c=math.cos(0.3), s=math.sin(0.3), a=0.08)
    assert mine == lpc[2:]  # the same expressions: the same doubles


@pytest.mark.parametrize("controller", ["pure-pursuit", "stanley"])
@pytest.mark.parametrize("trajectory", ["circle", "ellipse", "lemniscate"])
def test_each_finishes_every_curve_with_its_tuned_gains(fmu_dir, trajectory, controller):
    """The CLI's run (default reading, tuned gains): finished, the drive unit went round
    (its path spans more than 1 m), the guidance error below the track-loss limit throughout
    (finishing implies it) and the tracker's wiring made by name."""
    run = simulate(trajectory, controller=controller, fmus="native")
    assert run.completed, run.message
    x = run["plant.x_h"]
    assert x.max() - x.min() > 1.0
    fed = {"pure-pursuit": "planner.x_la -> tracker.x_la (by name)",
           "stanley": "planner.phi_gui -> tracker.phi_gui (by name)"}[controller]
    assert fed in run.result.wiring["connections"]


def test_pure_pursuits_guidance_error_is_also_taken_at_the_axle_it_steers(fmu_dir):
    """Pure pursuit steers its drive-unit axle, so the run also records the guidance error
    there (component "steered", a = 0; error definition guidance-steered). On the circle of
    radius R = 0.7 m centred at 0 both are |p| - R of the pose each read (closed form,
    another route than the planner's closest-point search: 1e-9 m). The axle sits on the path (under 0.1 mm after
    the start), and the controlled point a = 8 cm ahead of it along the tangent lies
    sqrt(R^2 + a^2) - R = 4.555 mm outside: the point-a error is that geometric offset (to
    the axle's error and a times the heading's deviation from the tangent: 1e-4 m), not a
    tracking result. The LPC steers the point a itself: no second sensor."""
    import numpy as np
    run = simulate("circle", controller="pure-pursuit", fmus="native", stop=10.0, build=False)
    late = run["time"] > 5.0
    axle, point = run["steered.e_gui"][late], run["planner.e_gui"][late]
    x, y, phi = (run[f"plant.{v}"][late] for v in ("x_h", "y_h", "phi_h"))
    R, a = 0.7, run.parameters["planner"]["a"]
    assert run.parameters["steered"]["a"] == 0.0 and a == 0.08
    assert np.max(np.abs(axle - (np.hypot(x, y) - R))) < 1e-9
    # the planner steps before the plant (Gauss-Seidel, Figure 2 order) and so reads the
    # pose of the step before; the steered sensor, which nothing reads, steps after it
    h = np.hypot(x + a * np.cos(phi), y + a * np.sin(phi)) - R
    assert np.max(np.abs(point[1:] - h[:-1])) < 1e-9
    assert np.max(np.abs(axle)) < 1e-4
    assert np.max(np.abs(point - (math.sqrt(R * R + a * a) - R))) < 1e-4
    assert run.errors["guidance-steered"]["MAE"] < run.errors["guidance"]["MAE"] / 50
    lpc = simulate("circle", controller="lpc", fmus="native", stop=0.1, build=False)
    assert "steered" not in lpc.parameters and "guidance-steered" not in lpc.errors

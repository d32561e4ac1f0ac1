"""TrajectoryPlanner.fmu through fmpy: the points lie on (37)-(42), the desired point moves
along the curve at v_refd, and its arc length is the integral of v_refd."""

import math

import numpy as np
import pytest
from conftest import open_fmu

LEMNISCATE_CONSTANT = 2.62205755429211981046  # varpi: perimeter of Bernoulli's lemniscate = 2 varpi k
NAMES = ["x_d", "y_d", "phi_d", "dx_d", "dy_d", "v_refd", "s", "kappa_d"]


def planner_run(fmu_dir, curve, T, h, **params):
    with open_fmu(fmu_dir / "TrajectoryPlanner.fmu", parameters={"curve": curve, **params}) as (fmu, vr):
        refs = [vr[k] for k in NAMES]
        first = fmu.getReal(refs)
        n = round(T / h)
        out = np.empty((n + 1, len(NAMES)))
        out[0] = first
        for i in range(n):
            fmu.doStep(i * h, h)
            out[i + 1] = fmu.getReal(refs)
    return {k: out[:, j] for j, k in enumerate(NAMES)}, np.arange(n + 1) * h


@pytest.mark.parametrize("curve,implicit", [
    (1, lambda x, y: x**2 + y**2 - 0.7**2),  # (37)-(38)
    (2, lambda x, y: (x / 1.4) ** 2 + (y / 0.7) ** 2 - 1.0),  # (39)-(40)
    (3, lambda x, y: (x**2 + y**2) ** 2 - 2 * 1.6**2 * (x**2 - y**2)),  # (41)-(42), k^2 = 2 a^2
])
def test_points_lie_on_the_curve(fmu_dir, curve, implicit):
    out, _ = planner_run(fmu_dir, curve, T=40.0, h=1e-2)
    # the implicit equations are O(1): residuals are round-off of cos/sin, ~1e-15
    assert np.max(np.abs(implicit(out["x_d"], out["y_d"]))) < 1e-12


def test_lemniscate_starts_at_sqrt2_a_heading_up(fmu_dir):
    out, _ = planner_run(fmu_dir, 3, T=0.01, h=1e-3)
    assert out["x_d"][0] == pytest.approx(math.sqrt(2) * 1.6, abs=1e-15)
    # tau(s) comes from a polynomial per segment accurate to ~2e-14 rad (tests/laws/test_curves.py),
    # so the start point is on the x axis to within |dy/dtau| * 2e-14 rad < 1e-13 m
    assert out["y_d"][0] == pytest.approx(0.0, abs=1e-13)
    assert out["phi_d"][0] == pytest.approx(math.pi / 2, abs=1e-12)


@pytest.mark.parametrize("curve", [1, 2, 3])
def test_desired_point_moves_along_the_curve_at_v_refd(fmu_dir, curve):
    h = 1e-3
    out, t = planner_run(fmu_dir, curve, T=12.0, h=h)
    w = 2 * math.pi / 10
    # v_refd = V_amp |sin(omega_v t)| and its closed-form integral s(t)
    assert np.max(np.abs(out["v_refd"] - np.abs(np.sin(w * t)))) < 1e-12
    n = np.floor(w * t / math.pi)
    s_exact = (2 * n + 1 - np.cos(w * t - n * math.pi)) / w
    assert np.max(np.abs(out["s"] - s_exact)) < 1e-12
    # each chord equals the arc-length increment up to the chord/arc defect ds^3 kappa^2 / 24
    # (ds <= 1 mm, |kappa| <= 5.7 1/m for the ellipse): < 2e-9 m
    chord = np.hypot(np.diff(out["x_d"]), np.diff(out["y_d"]))
    assert np.max(np.abs(chord - np.diff(out["s"]))) < 2e-9
    # velocity output: magnitude v_refd, direction phi_d
    assert np.max(np.abs(np.hypot(out["dx_d"], out["dy_d"]) - out["v_refd"])) < 1e-12
    assert np.max(np.abs(out["dx_d"] - out["v_refd"] * np.cos(out["phi_d"]))) < 1e-12
    # phi_d is continuous (unwrapped): at most kappa*ds per step
    assert np.max(np.abs(np.diff(out["phi_d"]))) < 0.01


def test_lemniscate_lap_length_is_2_varpi_k(fmu_dir):
    h = 1e-3
    out, _ = planner_run(fmu_dir, 3, T=25.0, h=h)
    perimeter = 2 * LEMNISCATE_CONSTANT * math.sqrt(2) * 1.6  # 11.866 m
    i = int(np.argmax(out["s"] >= perimeter))
    assert i > 0
    # one lap after the start the desired point is back where it started, displaced along
    # the tangent (vertical at the start) by the overshoot s - P (< 1 mm)
    overshoot = out["s"][i] - perimeter
    assert out["x_d"][i] == pytest.approx(math.sqrt(2) * 1.6, abs=1e-6)
    assert out["y_d"][i] == pytest.approx(overshoot, abs=1e-9)


@pytest.mark.parametrize("curve,kappa0", [(1, 1 / 0.7), (2, 1.4 / 0.7**2), (3, 3 / (math.sqrt(2) * 1.6))])
def test_curvature_at_the_start(fmu_dir, curve, kappa0):
    # circle 1/a; ellipse vertex a/b^2; lemniscate at its vertex 3/k (radius k/3)
    out, _ = planner_run(fmu_dir, curve, T=0.001, h=1e-3)
    # central difference of the derivative with step 1e-5 rad: ~1e-9 relative
    assert out["kappa_d"][0] == pytest.approx(kappa0, rel=1e-7)


# ---- guidance error: distance of the sensed point from the path ----

GUIDANCE = ["e_gui", "s_gui", "e_along"]
OLD_VARIABLES = ["curve", "a_cir", "a_eli", "b_eli", "a_lem", "V_amp", "omega_v", "x_d", "y_d",
                 "phi_d", "dx_d", "dy_d", "v_refd", "s", "kappa_d", "w_d"]


def test_guidance_variables_are_appended_and_the_fmu_validates(fmu_dir):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    path = fmu_dir / "TrajectoryPlanner.fmu"
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    rows = sorted((v.valueReference, v.name, v.causality, v.type) for v in md.modelVariables)
    # the value references of the earlier variables are unchanged (0..15)
    assert [r[1] for r in rows[:16]] == OLD_VARIABLES and [r[0] for r in rows[:16]] == list(range(16))
    assert [r[1:] for r in rows[16:]] == [
        ("a", "parameter", "Real"), ("x_h", "input", "Real"), ("y_h", "input", "Real"),
        ("phi_h", "input", "Real"), ("e_gui", "output", "Real"), ("s_gui", "output", "Real"),
        # then the geometric trackers' (appended again: everything above keeps its reference)
        ("L_ahead", "parameter", "Real"), ("phi_gui", "output", "Real"), ("x_la", "output", "Real"),
        ("y_la", "output", "Real"),
        # then the along-track error (#29)
        ("e_along", "output", "Real")]
    start = {v.name: v.start for v in md.modelVariables}
    assert float(start["a"]) == 0.08  # params.LPC_A
    assert float(start["L_ahead"]) == 0.3  # params.L_AHEAD


def guided_run(fmu_dir, curve, steps, h, pose, a=0.08):
    """Step the planner, setting the pose inputs before each step from ``pose(k, previous
    outputs)``; returns the outputs after each step (as the master reads them)."""
    names = NAMES + GUIDANCE
    rows = []
    with open_fmu(fmu_dir / "TrajectoryPlanner.fmu", parameters={"curve": curve, "a": a}) as (fmu, vr):
        refs = [vr[k] for k in names]
        prev = dict(zip(names, fmu.getReal(refs)))
        for k in range(steps):
            x, y, phi = pose(k, prev)
            fmu.setReal([vr["x_h"], vr["y_h"], vr["phi_h"]], [x, y, phi])
            fmu.doStep(k * h, h)
            prev = dict(zip(names, fmu.getReal(refs)))
            rows.append((x, y, phi, prev))
    return rows


def test_guidance_error_on_the_circle_uses_the_pose_set_at_that_step(fmu_dir):
    # the drive unit wanders about radius 0.7 with a heading off the tangent; the sensed
    # point h = pose + a (cos phi, sin phi) has e_gui = |h| - a_cir (the path is to the left
    # of a point outside the counter-clockwise circle) and s_gui = a_cir * (polar angle of h,
    # unwrapped) over 1.3 laps. Newton converges to rounding, so 1e-12 m; the pose changes
    # by ~1e-4 m per step, so an output computed from the previous step's pose would miss
    # by 1e8 times the tolerance. a = 0.12 m, not the default, so the parameter must act
    a, h = 0.12, 1e-3

    def pose(k, _):
        t = k * h
        r, th = 0.7 + 0.05 * math.sin(3 * t), 0.8 * t
        return r * math.cos(th), r * math.sin(th), th + math.pi / 2 + 0.3 * math.sin(5 * t)

    rows = guided_run(fmu_dir, 1, 10_000, h, pose, a)
    angle = 0.0
    for x, y, phi, out in rows:
        hx, hy = x + a * math.cos(phi), y + a * math.sin(phi)
        assert out["e_gui"] == pytest.approx(math.hypot(hx, hy) - 0.7, abs=1e-12)
        angle += math.remainder(math.atan2(hy, hx) - angle, 2 * math.pi)
        assert out["s_gui"] == pytest.approx(0.7 * angle, abs=1e-11)
    assert angle > 2 * math.pi + 1.0  # more than a lap: s_gui is continuous over laps


@pytest.mark.parametrize("name", ["TrajectoryPlanner.fmu", "TrajectoryPlannerC.fmu"])
def test_before_the_first_step_the_guidance_outputs_are_no_reading(fmu_dir, name):
    """At t = 0 the pose inputs hold their start values, not the vehicle's pose: the planner
    publishes e_gui = s_gui = 0 (no reading), not the distance of the point (0, 0) from the
    circle (-0.62 m with a = 0.08 m), which a Jacobi consumer would act on; the first step
    uses the pose it is given."""
    with open_fmu(fmu_dir / name, parameters={"curve": 1}) as (fmu, vr):
        assert fmu.getReal([vr["e_gui"], vr["s_gui"]]) == [0.0, 0.0]
        fmu.setReal([vr["x_h"], vr["y_h"], vr["phi_h"]], [0.75, 0.0, math.pi / 2])
        fmu.doStep(0.0, 1e-3)
        # h = (0.75, 0.08): |h| - 0.7, the path to the left of a point outside the circle
        e = fmu.getReal([vr["e_gui"]])[0]
        assert e == pytest.approx(math.hypot(0.75, 0.08) - 0.7, abs=1e-12)


def test_jacobi_pid_starts_without_a_kick(fmu_dir):
    """The PID reads the planner's t = 0 outputs in Jacobi coupling: its first command is
    the PID of e_gui = 0, so w = 0 (it was -122 rad/s, then 1225 rad/s from the derivative,
    with the guidance error of the point (0, 0)). After the first step the vehicle starts
    on the path (axle-tangent), so the command stays that of a millimetre error: |w| is
    bounded by Kp * 1 cm + Kd * (1 cm / 1 ms) = 2 + 20 rad/s with the committed gains."""
    import orchestrator
    run = orchestrator.simulate("circle", controller="pid", coupling="jacobi", stop=0.05,
                                build=False)
    w = run["tracker.w"]
    assert w[0] == 0.0
    assert np.max(np.abs(w)) < 22.0, np.max(np.abs(w))


@pytest.mark.parametrize("curve", [2, 3])
def test_guidance_error_of_a_vehicle_beside_the_desired_point(fmu_dir, curve):
    # the sensed point is put d = 5 cm to the right of the previous step's desired point
    # (heading arbitrary): its foot is that desired point, so e_gui = +d (the path lies to
    # its left) and s_gui = the previous s, an independent route (s is the closed-form
    # integral of v_refd, s_gui the closest point's arc length). 20 s: past the
    # lemniscate's self-crossing twice (where the other branch passes within 0.02 mm of the
    # point: staying on the followed branch is what keeps e_gui = d) and past a lap. The
    # along-track error is then the lag of the previous desired point: the step's arc
    # length s - s_prev (a third route: never negative, v_refd >= 0).
    # Tolerance: tau(s) and s(tau) are exact to ~1e-13, Newton to rounding: 1e-11 m
    a, d, h = 0.05, 0.05, 2e-3

    def pose(k, prev):
        phi = prev["phi_d"] + 0.4 * math.sin(0.01 * k)
        px = prev["x_d"] + d * math.sin(prev["phi_d"])  # d to the right of the direction
        py = prev["y_d"] - d * math.cos(prev["phi_d"])
        return px - a * math.cos(phi), py - a * math.sin(phi), phi

    rows = guided_run(fmu_dir, curve, 10_000, h, pose, a)
    s_prev = 0.0
    for _, _, _, out in rows:
        assert out["e_gui"] == pytest.approx(d, abs=1e-11)
        assert out["s_gui"] == pytest.approx(s_prev, abs=1e-11)
        assert out["e_along"] == pytest.approx(out["s"] - s_prev, abs=1e-11)
        assert out["e_along"] >= -1e-11
        s_prev = out["s"]
    perimeter = {2: None, 3: 2 * LEMNISCATE_CONSTANT * math.sqrt(2) * 1.6}[curve]
    if perimeter:
        assert rows[-1][3]["s_gui"] > perimeter  # a lap, continuous


def test_bad_sensed_point_offset_is_rejected_at_initialisation(fmu_dir):
    from orchestrator.cosim.master import simulate
    from orchestrator.cosim.figure2 import figure2_system
    from orchestrator.errors import ConfigError
    system = figure2_system("circle", "lpc", fmu_dir)
    system.components["planner"].parameters["a"] = -0.1
    system.stop = 0.002
    with pytest.raises(ConfigError, match="a must be finite and >= 0 m"):
        simulate(system)

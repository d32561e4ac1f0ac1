"""The tricycle form of the Lyapunov controller (27)-(32) and its steering loop
(sources/agv_laws/tricycle.py, LpcTricycleTracker.fmu through fmpy).

Reading under test: the controlled point is a ahead of the body's rear axle
(x_b, y_b, phi_b); J (29) = [[cos, -(a/L_b) sin], [sin, (a/L_b) cos]] of phi_b;
[u1, u2] = J^-1 (hd' + K he) (30); u = sqrt(u1^2 + u2^2) (31, form 1) or the printed
sqrt((u1^2 + u2^2)/2) (form 2); gamma_ref = atan2(u2, u1) (32) unwrapped to the present
gamma, saturated, held at rest; w = (u/L_b) sin(gamma) + K_gamma (gamma_ref - gamma).

Tolerances: hand-worked values are exact decimals evaluated in a few double operations,
so 1e-12 is far above round-off and far below any modelling mistake (the smallest term
checked is ~1e-2); the loop tests state theirs where they are made.
"""

import math
import random
import re

import pytest
from conftest import open_fmu
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from agv_laws import params as agv_params
from agv_laws import tricycle as tricycle_laws

TOL = 1e-12
FMU = "LpcTricycleTracker.fmu"
PARAMETERS = ["K", "a", "L_b", "gamma_min", "gamma_max", "K_gamma", "speed_form"]
INPUTS = ["x_d", "y_d", "phi_d", "dx_d", "dy_d", "v_refd", "x_b", "y_b", "phi_b", "gamma"]
OUTPUTS = ["u", "w", "e", "e_x", "e_y", "e_lat", "V", "gamma_ref", "u1", "u2"]


def inputs(x_d, y_d, dx_d, dy_d, x_b, y_b, phi_b):
    """The TricycleInputs (30) reads (phi_d and gamma do not enter it: 0)."""
    return tricycle_laws.TricycleInputs(x_d=x_d, y_d=y_d, phi_d=0.0, dx_d=dx_d, dy_d=dy_d,
                                        x_b=x_b, y_b=y_b, phi_b=phi_b, gamma=0.0)


# ---- the laws ----

def test_jacobian_29_times_its_inverse_is_the_identity():
    # J J^-1 = [[c^2 + (a/L)(L/a) s^2, ...]]: exact up to the rounding of (a/L)(L/a) and of
    # c^2 + s^2, a few ulps; 1e-14 over 2000 random headings, offsets and lengths
    rng = random.Random(1)
    for _ in range(2000):
        phi, a, L = rng.uniform(-10, 10), rng.uniform(0.01, 0.5), rng.uniform(0.3, 3.0)
        J, Ji = tricycle_laws.jacobian(phi, a, L), tricycle_laws.jacobian_inverse(phi, a, L)
        for i in range(2):
            for j in range(2):
                prod = J[i][0] * Ji[0][j] + J[i][1] * Ji[1][j]
                assert prod == pytest.approx(1.0 if i == j else 0.0, abs=1e-14)
        # det J = a/L_b (J invertible for a != 0)
        assert J[0][0] * J[1][1] - J[0][1] * J[1][0] == pytest.approx(a / L, rel=1e-14)


def test_30_hand_worked_heading_zero():
    # phi_b = 0: p = (x_b + a, y_b) = (0.28, 0.1); he = (1.0 - 0.28, 0.3 - 0.1) = (0.72, 0.2)
    # hd' + K he = (0.2 + 1.5*0.72, 0.1 + 1.5*0.2) = (1.28, 0.4); J^-1 = diag(1, L_b/a)
    # u1 = 1.28, u2 = 0.4 * 1.0/0.08 = 5.0
    u1, u2 = tricycle_laws.tricycle_lpc(inputs(1.0, 0.3, 0.2, 0.1, 0.2, 0.1, 0.0), 1.5, 0.08, 1.0)
    assert u1 == pytest.approx(1.28, abs=TOL)
    assert u2 == pytest.approx(5.0, abs=TOL)


def test_30_hand_worked_quarter_turn():
    # phi_b = pi/2, a = 0.1, L_b = 0.5: p = (x_b, y_b + 0.1) = (1.0, 1.1);
    # he = (0.7 - 1.0, 1.5 - 1.1) = (-0.3, 0.4); K = 2: v = (0.5 - 0.6, 0.2 + 0.8) = (-0.1, 1.0)
    # J^-1 = [[0, 1], [-L_b/a, 0]] = [[0, 1], [-5, 0]]: u1 = 1.0, u2 = -5*(-0.1) = 0.5
    u1, u2 = tricycle_laws.tricycle_lpc(inputs(0.7, 1.5, 0.5, 0.2, 1.0, 1.0, math.pi / 2), 2.0, 0.1,
                                        0.5)
    assert u1 == pytest.approx(1.0, abs=TOL)
    assert u2 == pytest.approx(0.5, abs=TOL)


def test_30_realised_gives_the_commanded_point_velocity_and_31_form_1_is_consistent():
    # (33)-(36): with [u1, u2] from (30), J [u1, u2] = hd' + K he (the cancellation J J^-1),
    # and form 1 of (31) with (32) gives back u1 = u cos(gamma_ref), u2 = u sin(gamma_ref),
    # while the printed form 2 gives (u1, u2)/sqrt(2): J u then misses hd' + K he by 29 %.
    # Rounding only: 1e-12 relative to the magnitudes (<= ~60 m/s for u2 with L_b/a <= 30)
    rng = random.Random(2)
    for _ in range(1000):
        x_d, y_d, x_b, y_b = (rng.uniform(-2, 2) for _ in range(4))
        dx_d, dy_d = rng.uniform(-1, 1), rng.uniform(-1, 1)
        phi, K = rng.uniform(-7, 7), rng.uniform(0.2, 3)
        a, L = rng.uniform(0.05, 0.3), rng.uniform(0.5, 1.5)
        u1, u2 = tricycle_laws.tricycle_lpc(inputs(x_d, y_d, dx_d, dy_d, x_b, y_b, phi), K, a, L)
        (j11, j12), (j21, j22) = tricycle_laws.jacobian(phi, a, L)
        px, py = tricycle_laws.body_point(x_b, y_b, phi, a)
        assert j11 * u1 + j12 * u2 == pytest.approx(dx_d + K * (x_d - px), abs=1e-11)
        assert j21 * u1 + j22 * u2 == pytest.approx(dy_d + K * (y_d - py), abs=1e-11)
        g = tricycle_laws.steering_reference(u1, u2, rng.uniform(-3, 3))
        u = tricycle_laws.drive_speed(u1, u2, 1)
        assert u * math.cos(g) == pytest.approx(u1, abs=1e-11)
        assert u * math.sin(g) == pytest.approx(u2, abs=1e-11)
        assert tricycle_laws.drive_speed(u1, u2, 2) * math.sqrt(2.0) == pytest.approx(u, rel=1e-14)


def test_31_both_forms_hand_worked():
    # u1 = 0.6, u2 = 0.8: |(u1, u2)| = 1; printed form sqrt(1/2)
    assert tricycle_laws.drive_speed(0.6, 0.8, 1) == pytest.approx(1.0, abs=TOL)
    assert tricycle_laws.drive_speed(0.6, 0.8, 2) == pytest.approx(math.sqrt(0.5), abs=TOL)


def test_32_at_rest_holds_the_present_steering_angle():
    # u1 = u2 = 0 (at t = 0, v_refd = 0 and the point on the reference): no direction; atan
    # is undefined and atan2(0, -0.0) = pi would swing the drive unit round, so gamma is held
    for g in (0.0, 0.4, -1.2, 7.0):
        for u1, u2 in ((0.0, 0.0), (-0.0, 0.0), (-0.0, -0.0), (0.0, -0.0)):
            assert tricycle_laws.steering_reference(u1, u2, g) == g
    assert tricycle_laws.steering_reference(0.0, 0.0, 1.2, -1.0, 1.0) == 1.0  # then saturated
    assert tricycle_laws.drive_speed(0.0, 0.0) == 0.0


def test_32_for_u1_negative_keeps_the_half_plane():
    # u1 = -1, u2 = 0.5: the rear axle must move backwards while the body turns left:
    # gamma = pi - atan(0.5) = 2.677945 (u cos = -1, u sin = 0.5); plain atan(u2/u1) gives
    # -0.4636, which drives the body forwards and turns it right
    g = tricycle_laws.steering_reference(-1.0, 0.5, 0.0)
    assert g == pytest.approx(math.pi - math.atan(0.5), abs=TOL)
    assert g != pytest.approx(math.atan(0.5 / -1.0), abs=1.0)  # not the printed atan form
    u = tricycle_laws.drive_speed(-1.0, 0.5)
    assert (u * math.cos(g), u * math.sin(g)) == pytest.approx((-1.0, 0.5), abs=TOL)
    # from gamma = -3 the same direction is reached by the shorter rotation: 2.677945 - 2 pi
    assert tricycle_laws.steering_reference(-1.0, 0.5, -3.0) == pytest.approx(
        math.pi - math.atan(0.5) - 2 * math.pi, abs=TOL)


def test_32_no_full_turn_across_the_atan2_branch_cut():
    # gamma = 3.1 and a direction just past -pi (atan2 = -3.1): the reference is
    # 3.1 + remainder(-6.2, 2 pi) = 2 pi - 3.1 = 3.18319, 0.083 rad away, not -3.1 (6.2 away)
    u1, u2 = math.cos(-3.1), math.sin(-3.1)
    assert tricycle_laws.steering_reference(u1, u2, 3.1) == pytest.approx(2 * math.pi - 3.1, abs=TOL)
    # a wound-up gamma (two turns) is kept: the nearest equivalent direction
    assert tricycle_laws.steering_reference(1.0, 0.0, 4 * math.pi + 0.2) == pytest.approx(4 * math.pi, abs=TOL)


def test_steering_reference_is_saturated_to_the_limits():
    lo, hi = -0.5, 0.7
    assert tricycle_laws.steering_reference(0.0, 1.0, 0.0, lo, hi) == hi  # pi/2 -> 0.7
    assert tricycle_laws.steering_reference(1.0, -1.0, 0.0, lo, hi) == lo  # -pi/4 -> -0.5
    assert tricycle_laws.steering_reference(1.0, 0.3, 0.0, lo, hi) == pytest.approx(math.atan(0.3), abs=TOL)


def test_steering_loop_hand_worked():
    # u = 0.5, gamma = 0.3, gamma_ref = 0.8, L_b = 1.25, K_gamma = 30:
    # w = 0.5/1.25 sin(0.3) + 30*0.5 = 0.4*0.29552020666 + 15 = 15.118208083
    w = tricycle_laws.steering_rate(0.5, 0.3, 0.8, 1.25, 30.0)
    assert w == pytest.approx(0.4 * math.sin(0.3) + 15.0, abs=TOL)
    assert w == pytest.approx(15.118208083, abs=1e-9)
    # on target, w is the feed-forward that keeps gamma: the body's yaw rate (u/L_b) sin(gamma)
    assert tricycle_laws.steering_rate(0.5, 0.3, 0.3, 1.25, 30.0) == pytest.approx(0.4 * math.sin(0.3), abs=TOL)


def test_fused_step_is_bitwise_the_readable_laws():
    # exact equality over 5000 draws (with limits that bind in some), as for lpc_step
    rng = random.Random(3)
    for _ in range(5000):
        x_d, y_d, x_b, y_b = (rng.uniform(-3, 3) for _ in range(4))
        phi_d, phi_b, gamma = rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(-4, 4)
        dx_d, dy_d = rng.uniform(-1, 1), rng.uniform(-1, 1)
        K, a, L = rng.uniform(0.1, 3), rng.uniform(0.01, 0.5), rng.uniform(0.3, 2)
        lo, hi = (-math.inf, math.inf) if rng.random() < 0.5 else (-1.0, 1.2)
        Kg, form = rng.uniform(1, 100), rng.choice((1, 2))
        s = tricycle_laws.TricycleInputs(x_d, y_d, phi_d, dx_d, dy_d, x_b, y_b, phi_b, gamma)
        u1, u2 = tricycle_laws.tricycle_lpc(s, K, a, L)
        u = tricycle_laws.drive_speed(u1, u2, form)
        g = tricycle_laws.steering_reference(u1, u2, gamma, lo, hi)
        w = tricycle_laws.steering_rate(u, gamma, g, L, Kg)
        px, py = tricycle_laws.body_point(x_b, y_b, phi_b, a)
        from agv_laws.control import tracking_errors
        errors = tracking_errors(x_d, y_d, phi_d, px, py)
        gains = tricycle_laws.TricycleGains(K, a, L, lo, hi, Kg, form)
        assert tricycle_laws.tricycle_step(s, gains) == (u, w) + errors + (g, u1, u2)


def test_fused_step_on_the_branches_random_draws_miss():
    # u1 = u2 = 0 exactly (point on the desired point, no desired velocity): gamma is held;
    # u2 = 0 < u1 (velocity along the heading): direction 0; u1 = 0 < u2 (velocity across,
    # phi_b = 0 so the cos/sin products are exact zeros): direction pi/2. gamma = 0.3 rad.
    a, L = 0.08, 1.0
    gains = tricycle_laws.TricycleGains(1.5, a, L, -math.inf, math.inf, 30.0, 1)
    for (dx_d, dy_d), expected in (((0.0, 0.0), 0.3), ((0.5, 0.0), 0.0),
                                   ((0.0, 0.5), math.pi / 2)):
        s = tricycle_laws.TricycleInputs(x_d=a, y_d=0.0, phi_d=0.0, dx_d=dx_d, dy_d=dy_d,
                                         x_b=0.0, y_b=0.0, phi_b=0.0, gamma=0.3)
        out = tricycle_laws.tricycle_step(s, gains)
        u1, u2 = tricycle_laws.tricycle_lpc(s, gains.K, a, L)
        assert (out[8], out[9]) == (u1, u2)
        assert out[7] == tricycle_laws.steering_reference(u1, u2, 0.3)
        assert out[7] == pytest.approx(expected, abs=1e-15), (dx_d, dy_d)


# ---- the FMU ----

def test_interface_and_validation(fmu_dir):
    path = fmu_dir / FMU
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    by_vr = sorted(md.modelVariables, key=lambda v: v.valueReference)
    assert [(v.name, v.causality) for v in by_vr] == (
        [(n, "parameter") for n in PARAMETERS] + [(n, "input") for n in INPUTS]
        + [(n, "output") for n in OUTPUTS])
    start = {v.name: v.start for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    assert types["speed_form"] == "Integer" and int(start["speed_form"]) == 1
    # no limit by default: the largest double (finite, applied as inf; tests/laws/test_limits.py)
    assert float(start["gamma_min"]) == -agv_params.NO_LIMIT and float(start["gamma_max"]) == agv_params.NO_LIMIT
    assert float(start["K"]) == agv_params.LPC_K and float(start["a"]) == agv_params.LPC_A
    assert float(start["L_b"]) == agv_params.L_B and float(start["K_gamma"]) == agv_params.TRI_K_GAMMA


def fmu_step(fmu, vr, inputs, t=0.0, h=1e-3):
    fmu.setReal([vr[k] for k in inputs], [float(v) for v in inputs.values()])
    fmu.doStep(t, h)
    return dict(zip(OUTPUTS, fmu.getReal([vr[k] for k in OUTPUTS])))


@pytest.mark.parametrize("form", [1, 2])
def test_fmu_step_hand_worked(fmu_dir, form):
    # the heading-zero case of test_30_hand_worked_heading_zero, with gamma = 0.5 and
    # K_gamma = 20: u1 = 1.28, u2 = 5.0; |(u1, u2)|^2 = 1.6384 + 25 = 26.6384;
    # gamma_ref = atan2(5, 1.28) = atan(3.90625); w = u sin(0.5)/1 + 20 (gamma_ref - 0.5);
    # e = |(0.72, 0.2)|, V = (0.5184 + 0.04)/2 = 0.2792; phi_d = 0.3:
    # e_lat = -sin(0.3)*0.72 + cos(0.3)*0.2
    params = {"K": 1.5, "a": 0.08, "L_b": 1.0, "K_gamma": 20.0, "speed_form": form}
    inputs = dict(x_d=1.0, y_d=0.3, phi_d=0.3, dx_d=0.2, dy_d=0.1, v_refd=0.22, x_b=0.2, y_b=0.1,
                  phi_b=0.0, gamma=0.5)
    with open_fmu(fmu_dir / FMU, parameters=params) as (fmu, vr):
        out = fmu_step(fmu, vr, inputs)
    u = math.sqrt(26.6384 if form == 1 else 13.3192)
    g = math.atan(3.90625)
    assert out["u1"] == pytest.approx(1.28, abs=TOL)
    assert out["u2"] == pytest.approx(5.0, abs=TOL)
    assert out["u"] == pytest.approx(u, abs=TOL)
    assert out["gamma_ref"] == pytest.approx(g, abs=TOL)
    assert out["w"] == pytest.approx(u * math.sin(0.5) + 20.0 * (g - 0.5), abs=TOL)
    assert out["e_x"] == pytest.approx(0.72, abs=TOL)
    assert out["e_y"] == pytest.approx(0.2, abs=TOL)
    assert out["e"] == pytest.approx(math.hypot(0.72, 0.2), abs=TOL)
    assert out["V"] == pytest.approx(0.2792, abs=TOL)
    assert out["e_lat"] == pytest.approx(-math.sin(0.3) * 0.72 + math.cos(0.3) * 0.2, abs=TOL)


def test_fmu_saturates_gamma_ref_to_its_limits(fmu_dir):
    # the same inputs ask for gamma_ref = 1.32 rad; with limits [-0.4, 0.6] it is 0.6
    params = {"K_gamma": 20.0, "gamma_min": -0.4, "gamma_max": 0.6}
    inputs = dict(x_d=1.0, y_d=0.3, phi_d=0.3, dx_d=0.2, dy_d=0.1, v_refd=0.22, x_b=0.2, y_b=0.1,
                  phi_b=0.0, gamma=0.5)
    with open_fmu(fmu_dir / FMU, parameters=params) as (fmu, vr):
        out = fmu_step(fmu, vr, inputs)
        assert out["gamma_ref"] == 0.6
        assert out["w"] == pytest.approx(out["u"] * math.sin(0.5) + 20.0 * 0.1, abs=TOL)
        out = fmu_step(fmu, vr, dict(inputs, y_d=-0.9), t=1e-3)  # now asks for a right turn
        assert out["gamma_ref"] == -0.4


@pytest.mark.parametrize("name,value,words", [
    ("K_gamma", 0.0, "K_gamma must be finite and > 0"),
    ("a", 0.0, "a must be finite and > 0 m"),
    ("L_b", -1.0, "L_b must be finite and > 0"),
    ("K", 0.0, "K must be finite and > 0"),
    ("speed_form", 3, "speed_form must be one of [1, 2] ((31): 1 sqrt"),
    ("gamma_min", 0.5, "gamma_min <= gamma_max required"),
])
def test_bad_parameters_are_rejected_at_initialisation(fmu_dir, name, value, words):
    # through the master (FMI only), so the FMU's own one-line message is what the user sees
    from orchestrator.cosim.master import simulate
    from orchestrator.cosim.figure2 import figure2_system
    from orchestrator.errors import ConfigError
    system = figure2_system("circle", "lpc", fmu_dir)
    system.components["tracker"].fmu = str(fmu_dir / FMU)
    system.connections = [c for c in system.connections if c.dst != "tracker" or c.src == "planner"]
    system.components["tracker"].parameters[name] = value
    if name == "gamma_min":
        system.components["tracker"].parameters["gamma_max"] = 0.2
    system.stop = 0.002
    with pytest.raises(ConfigError, match=re.escape(words) + ".*got " + re.escape(repr(value))):
        simulate(system)


# ---- the steering loop closed over an ideal kinematic vehicle ----

R, V, A, L_B = 0.7, 0.5, 0.08, 1.0  # circle radius [m], speed [m/s], offset, L_b [m]


def ideal_vehicle(x, w, u, dt, n=10):
    """Body kinematics (7) with V_h = u and the drive unit's yaw rate = w (an ideal drive
    unit and ideal wheel-speed loops): state (x_b, y_b, phi_b, gamma), gamma' = w - (u/L_b)
    sin(gamma); RK4 over n sub-steps with u, w held."""
    def f(s):
        _, _, pb, g = s
        return (u * math.cos(g) * math.cos(pb), u * math.cos(g) * math.sin(pb),
                u / L_B * math.sin(g), w - u / L_B * math.sin(g))
    h = dt / n
    for _ in range(n):
        k1 = f(x)
        k2 = f([a + 0.5 * h * b for a, b in zip(x, k1)])
        k3 = f([a + 0.5 * h * b for a, b in zip(x, k2)])
        k4 = f([a + h * b for a, b in zip(x, k3)])
        x = [a + h / 6 * (p + 2 * q + 2 * r + s) for a, p, q, r, s in zip(x, k1, k2, k3, k4)]
    return x


def circle_loop(fmu_dir, T_end, h=1e-3, **params):
    """The tracker FMU against an ideal vehicle on the circle of radius R at speed V (hd(t)
    in closed form); the body's point starts on hd(0) with the body along the tangent and
    gamma = 0. Each step: the tracker reads hd(t_k) and the state, then the vehicle moves
    over [t_k, t_k + h] with the tracker's u, w. Returns rows (t, state, outputs)."""
    x = [R - 0.0, -A, math.pi / 2, 0.0]  # rear axle a behind (R, 0) along the tangent (+y)
    rows = []
    with open_fmu(fmu_dir / FMU, parameters={"a": A, "L_b": L_B, **params}) as (fmu, vr):
        for k in range(round(T_end / h)):
            t = k * h
            th = V * t / R
            inputs = dict(x_d=R * math.cos(th), y_d=R * math.sin(th), phi_d=th + math.pi / 2,
                          dx_d=-V * math.sin(th), dy_d=V * math.cos(th), v_refd=V,
                          x_b=x[0], y_b=x[1], phi_b=x[2], gamma=x[3])
            out = fmu_step(fmu, vr, inputs, t, h)
            rows.append((t, list(x), out))
            x = ideal_vehicle(x, out["w"], out["u"], h)
    return rows


def test_steering_loop_realises_gamma_ref_as_a_first_order_lag(fmu_dir):
    # With V_h = u and the drive unit's yaw rate = w, the loop makes gamma' = K_gamma
    # (gamma_ref - gamma): over one step of h with w held, gamma moves by h K_gamma
    # (gamma_ref - gamma) up to the change of the feed-forward (u/L_b) sin(gamma) within the
    # step, |(u/L_b) cos(gamma) dgamma| h/2 <= 0.5 * h/2 * |dgamma| (u <= ~0.5 m/s here): so
    # the one-step residual is below 5e-4 of the step itself (plus rounding, 1e-15)
    Kg, h = 30.0, 1e-3
    rows = circle_loop(fmu_dir, 10.0, h, K_gamma=Kg)
    for (_, x0, out), (_, x1, _) in zip(rows, rows[1:]):
        predicted = h * Kg * (out["gamma_ref"] - x0[3])
        actual = x1[3] - x0[3]
        assert abs(actual - predicted) <= 5e-4 * abs(actual) + 1e-15
    # steady state on the circle: the body's point on the circle, its rear axle on the
    # radius sqrt(R^2 - a^2), so gamma = atan(L_b / sqrt(R^2 - a^2)) = 55.19 degrees.
    # After 10 s the start-up (rate K = 1.5 1/s: e^-15 ~ 3e-7 of it) has decayed and the
    # lag of gamma behind a constant gamma_ref with it: 1e-5 rad, 1e-6 m
    g_ss = math.atan(L_B / math.sqrt(R * R - A * A))
    _, x, out = rows[-1]
    assert x[3] == pytest.approx(g_ss, abs=1e-5)
    assert out["gamma_ref"] == pytest.approx(g_ss, abs=1e-5)
    assert out["e"] < 1e-6
    # the body turns at V/R as a rigid body: the drive unit's pivot, at the radius
    # sqrt(R^2 - a^2 + L_b^2), moves at u = V sqrt(R^2 - a^2 + L_b^2)/R
    assert out["u"] == pytest.approx(V * math.sqrt(R * R - A * A + L_B * L_B) / R, rel=1e-5)


def test_steering_loop_respects_the_limit(fmu_dir):
    # limits [-0.6, 0.6] rad, below the 0.963 rad the circle needs: gamma_ref never leaves
    # them, and gamma (which the ideal vehicle does not clamp) approaches 0.6 from below
    # (each step covers h K_gamma = 3 % of the gap, and the feed-forward's change within a
    # step has the sign that slows it): the loop alone keeps the limit; the track is lost
    lo, hi = -0.6, 0.6
    rows = circle_loop(fmu_dir, 6.0, K_gamma=30.0, gamma_min=lo, gamma_max=hi)
    assert all(lo <= out["gamma_ref"] <= hi for _, _, out in rows)
    gammas = [x[3] for _, x, _ in rows]
    assert max(gammas) <= hi + 1e-12 and min(gammas) >= lo - 1e-12
    assert max(gammas) > hi - 1e-3  # it does saturate
    assert rows[-1][2]["e"] > 0.1  # and the circle cannot be followed


LIMIT = {"plant.gamma_max": math.pi / 2, "plant.gamma_min": -math.pi / 2}  # Algorithm 1, (9)


@pytest.mark.parametrize("curve,start,mae_cm,gamma_late_deg", [
    # measured 2026-12-16 (MAE cm; max |gamma| after 5 s, deg): C 0.0445 / 57.5, D 0.00756 /
    # 57.5 on the circle; C 0.249 / 81.5, D 0.214 / 81.4 on the ellipse; C 0.116 / 66.1, D
    # 0.0866 / 66.1 on the lemniscate. Bounds: about 1.5 x the MAE, 3 deg above the angle
    ("circle", "axle-tangent", 0.07, 61.0), ("circle", "point-tangent", 0.012, 61.0),
    ("ellipse", "axle-tangent", 0.4, 85.0), ("ellipse", "point-tangent", 0.33, 85.0),
    ("lemniscate", "axle-tangent", 0.18, 70.0), ("lemniscate", "point-tangent", 0.13, 70.0),
])
def test_the_tricycle_form_keeps_every_curve_under_the_steering_limit(fmu_dir, curve, start,
                                                                      mae_cm, gamma_late_deg):
    """The closed loop (native set: bitwise the pythonfmu set, tests/native/test_native_system.py)
    with |gamma| <= 90 deg: the tricycle form finishes all three curves from start C (its
    body's rear axle on the first point: the drive unit L_b ahead along the tangent) and D,
    gamma stays inside the limit, and the guidance MAE is millimetric."""
    import numpy as np

    import orchestrator
    run = orchestrator.simulate(curve, controller="lpc-tricycle", start=start,
                                parameters=LIMIT, fmus="native")
    assert run.completed and run.t_end == 40.0
    gamma = np.abs(run["plant.gamma"])
    assert gamma.max() <= math.pi / 2  # the plant's limit (it clamps gamma)
    assert np.degrees(gamma[run["time"] > 5.0].max()) < gamma_late_deg
    assert run.metrics["MAE"] * 100 < mae_cm
    if start == "axle-tangent":  # the body's rear axle on the first point, heading along it
        p, L_b = run.parameters["plant"], run.parameters["plant"]["L_b"]
        x_d, y_d, phi = run["planner.x_d"][0], run["planner.y_d"][0], p["phi0"]
        first = (p["x0"] - L_b * math.cos(phi), p["y0"] - L_b * math.sin(phi))
        ref = orchestrator.simulate(curve, stop=0.001, fmus="native")  # the first point
        assert first == pytest.approx((ref.parameters["plant"]["x0"],
                                       ref.parameters["plant"]["y0"]), abs=1e-12)
        assert abs(x_d - first[0]) < 0.01 and abs(y_d - first[1]) < 0.01  # 1 ms later


def test_under_the_limit_the_differential_form_loses_the_circle(fmu_dir):
    """The contrast of tricycle.md, from the default start: the differential LPC (26) with
    |gamma| <= 90 deg loses the circle (measured: at 6.838 s), the tricycle form keeps it."""
    import orchestrator
    run = orchestrator.simulate("circle", parameters=LIMIT, fmus="native")
    assert run.reason == "track_lost" and 5.0 < run.t_end < 10.0

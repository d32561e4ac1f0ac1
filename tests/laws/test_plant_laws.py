"""The readable plant is the oracle of the fast one: ``advance`` (``rk4_step`` over
``derivatives``, then ``clamp_steering`` and ``constrain``: eqs (1)-(9) as written in the paper's order) and
the generated integrator ``fast_plant(p)`` the FMU runs agree bit for bit on random
parameters, states, torques and steps; and ``derivatives`` itself against (1)-(9) evaluated
by hand. A unit test on the laws in sources/agv_laws (the orchestrator never imports them;
the tests may). AgvPlantC.c is held to the fast form by tests/native/test_native.py."""

import math
import random

import pytest

import agv_plant
from agv_laws import params, plant
from agv_laws.interface import check_parameters


def random_params(rng):
    """Table 1 with every parameter scaled by a random factor in [0.5, 2]: no term of
    (1)-(4) is zero or negligible, so a change of any term changes some bits."""
    p = plant.PlantParams()
    for name in ("L_h", "L_b", "R_h", "m", "I_h", "C_roll", "F_sh", "F_vh", "F_sw", "F_vw",
                 "v_eps"):
        setattr(p, name, getattr(p, name) * rng.uniform(0.5, 2.0))
    p.C_aero, p.rho_air, p.S_agv = rng.uniform(0.2, 2), rng.uniform(0.5, 2), rng.uniform(0.1, 1)
    p.v_eps = rng.uniform(0.05, 0.5)  # tanh(v/v_eps) between its linear part and +-1
    return p


def random_state(rng):
    """Speeds through zero (the regularised signs) and beyond, any heading and steering."""
    return [rng.uniform(-2, 2), rng.uniform(-3, 3), rng.uniform(-5, 5), rng.uniform(-5, 5),
            rng.uniform(-10, 10), rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-10, 10)]


def test_fast_integrator_is_bitwise_the_readable_reference():
    # exact equality (not closeness) over 3000 random draws: any change of a term of (1)-(9),
    # of an RK4 weight or stage, or of the clamp in either form changes some of the floats
    rng = random.Random(22)
    clamped = {"max": 0, "min": 0, "rate": 0, "wheel": 0}
    for n in range(3000):
        p = random_params(rng)
        x = random_state(rng)
        gamma = x[4] - x[7]
        side = rng.choice(("none", "both", "upper", "lower"))  # one-sided limits too
        if side in ("both", "lower"):  # limits around the present steering: the clamp binds
            p.gamma_min = gamma - rng.uniform(0, 0.02)
        if side in ("both", "upper"):
            p.gamma_max = gamma + rng.uniform(0, 0.02)
        if rng.random() < 0.5:  # a steering-rate limit that binds (|gamma'| is up to ~20 rad/s here)
            p.gamma_rate_max = rng.choice((0.0, rng.uniform(0.01, 5.0)))
        if rng.random() < 0.3:  # a wheel-speed limit that binds (|v| is up to ~2.5 m/s here)
            p.v_wheel_max = rng.choice((0.0, rng.uniform(0.05, 2.0)))
        M_L, M_R = rng.uniform(-20, 20), rng.uniform(-20, 20)
        h = rng.choice((1e-3, 2e-3, 2.5e-3, 0.01))
        dt_max = rng.choice((1e-3, 2e-3, 0.01))
        ref = plant.advance(p, x, M_L, M_R, h, dt_max)
        assert plant.fast_plant(p)(x, M_L, M_R, h, dt_max) == ref, n
        g = ref[4] - ref[7]
        clamped["max"] += math.isfinite(p.gamma_max) and abs(g - p.gamma_max) < 1e-15
        clamped["min"] += math.isfinite(p.gamma_min) and abs(g - p.gamma_min) < 1e-15
        if p.gamma_rate_max < params.NO_LIMIT:  # within the rate over the step (h = n dt)
            assert abs(g - gamma) <= p.gamma_rate_max * h * (1 + 1e-9) + 1e-14, n  # ulps of |phi| <= 10
            clamped["rate"] += abs(abs(g - gamma) - p.gamma_rate_max * h) < 1e-12
            # the state's yaw rate is the rate the heading turns at: within the bound
            pbd = ref[0] * math.sin(g) / p.L_b
            assert abs(ref[1] - pbd) <= p.gamma_rate_max * (1 + 1e-12) + 1e-12, n
        if p.v_wheel_max < params.NO_LIMIT:  # the wheels never run faster than the limit
            half = 0.5 * p.L_h
            v_R, v_L = ref[0] + ref[1] * half, ref[0] - ref[1] * half
            assert max(abs(v_R), abs(v_L)) <= p.v_wheel_max * (1 + 1e-12) + 1e-15, n
            clamped["wheel"] += abs(max(abs(v_R), abs(v_L)) - p.v_wheel_max) < 1e-12
    assert min(clamped.values()) > 100, clamped  # both sides of the angle limit, the rate and wheel limits bound


def test_fast_integrator_follows_a_trajectory_bitwise():
    # the same along 3000 steps of one run (the FMU's use: state fed back), both limits
    for limits in ((-math.inf, math.inf), (-math.pi / 2, math.pi / 2)):
        p = plant.PlantParams(gamma_min=limits[0], gamma_max=limits[1])
        fast = plant.fast_plant(p)
        rng = random.Random(3)
        x_ref = x_fast = plant.initial_state(p, 0.3, -0.2, 0.4)
        for n in range(3000):
            M_L, M_R = rng.uniform(-3, 3), rng.uniform(-3, 3)
            h = rng.choice((1e-3, 2e-3, 2.5e-3))
            x_ref = plant.advance(p, x_ref, M_L, M_R, h, 1e-3)
            x_fast = fast(x_fast, M_L, M_R, h, 1e-3)
            assert x_fast == x_ref, n
        assert max(abs(v) for v in x_ref) > 0.5  # the test really moved the vehicle


def test_derivatives_are_equations_1_to_9_by_hand():
    # Table 1 defaults at V = 0.5 m/s, w = 0.8 rad/s, phi_h = 0.7, phi_b = 0.2 rad, torques
    # M_L = 2, M_R = 3 N m; (1)-(9) written out here term by term in matrix form. Only
    # rounding separates the two routes: 1e-12 relative.
    p = plant.PlantParams(C_aero=1.0, rho_air=1.2, S_agv=0.5)  # drag large enough to see
    V, w, phi_h, phi_b, M_L, M_R = 0.5, 0.8, 0.7, 0.2, 2.0, 3.0
    x = [V, w, 1.0, 2.0, phi_h, 3.0, 4.0, phi_b]
    wheel = {"R": V + w * p.L_h / 2, "L": V - w * p.L_h / 2}  # (5)-(6)
    torque = {"R": M_R, "L": M_L}
    Me = {s: torque[s] - p.F_sw * math.tanh(wheel[s] / p.v_eps) - p.F_vw * wheel[s] / p.R_h
          for s in "RL"}  # (1)
    sign_V = math.tanh(V / p.v_eps)
    f_rT = (p.rho_air * p.S_agv * p.C_aero * V ** 2 / 2 + params.G * p.m * p.C_roll) * sign_V  # (3)
    f_rR = p.F_vh * w + p.F_sh * math.tanh(w * p.L_h / 2 / p.v_eps)  # (4)
    gamma = phi_h - phi_b  # (9)
    expected = (
        ((Me["R"] + Me["L"]) / (2 * p.R_h) - f_rT) / p.m,  # (2)
        ((Me["R"] - Me["L"]) * p.L_h / (2 * p.R_h) - f_rR) / p.I_h,
        V * math.cos(phi_h), V * math.sin(phi_h), w,  # (6)
        V * math.cos(gamma) * math.cos(phi_b), V * math.cos(gamma) * math.sin(phi_b),  # (7)
        V * math.sin(gamma) / p.L_b)
    got = plant.derivatives(p, x, M_L, M_R)
    for i, (g, e) in enumerate(zip(got, expected)):
        assert g == pytest.approx(e, rel=1e-12, abs=1e-15), i
    assert all(abs(e) > 1e-3 for e in expected)  # every row is a real number, not a zero


def test_rk4_step_is_fourth_order_on_a_linear_system():
    # at zero speed and heading difference the yaw row alone moves, and with no Coulomb
    # yaw friction it is linear: w' = -(F_vh w)/I_h + (M_R - M_L) term. With equal and
    # opposite torques and F_sw = F_vw = 0 the exact solution is w(t) = w_inf + (w0 -
    # w_inf) e^{-t/tau}; one RK4 step of dt has the error of the 4th-order Taylor
    # polynomial of e^{-dt/tau}: (dt/tau)^5/120 relative, here (0.1)^5/120 ~ 8e-8.
    p = plant.PlantParams(F_sw=0.0, F_vw=0.0, F_sh=0.0, C_roll=0.0, C_aero=0.0)
    tau = p.I_h / p.F_vh
    dt = 0.1 * tau
    M = 1.0
    w_inf = (2 * M) * p.L_h / (2 * p.R_h) / p.F_vh
    x = [0.0, 0.0, 0.0, 0.0, 0.0, -p.L_b, 0.0, 0.0]
    w1 = plant.rk4_step(p, x, -M, M, dt)[1]
    z = -dt / tau
    taylor4 = 1 + z + z * z / 2 + z ** 3 / 6 + z ** 4 / 24
    assert w1 == pytest.approx(w_inf * (1 - taylor4), rel=1e-12)  # RK4 on a linear ODE
    assert abs(w1 - w_inf * (1 - math.exp(z))) < 1e-7 * abs(w_inf)


def test_clamp_steering_keeps_constraint_9():
    p = plant.PlantParams(gamma_min=-0.5, gamma_max=0.7)
    assert plant.clamp_steering(p, [0, 0, 0, 0, 1.0, 0, 0, 0.1])[4] == 0.1 + 0.7
    assert plant.clamp_steering(p, [0, 0, 0, 0, -1.0, 0, 0, 0.1])[4] == 0.1 - 0.5
    assert plant.clamp_steering(p, [0, 0, 0, 0, 0.3, 0, 0, 0.1])[4] == 0.3  # inside


def test_effective_bounds_the_relative_yaw_rate():
    # V = 1 m/s, gamma = 0.3 rad, L_b = 1 m: phi_b_dot = sin(0.3) = 0.2955 rad/s; with a
    # rate limit of 2 rad/s the yaw rate w may lie in phi_b_dot +- 2 (sums as the law forms
    # them); V is left alone (the constraint torque turns the unit, it does not push it)
    p = plant.PlantParams(gamma_rate_max=2.0)
    pbd = 1.0 * math.sin(0.4 - 0.1) / p.L_b
    assert plant.effective(p, 1.0, 9.0, 0.4, 0.1) == (1.0, pbd + 2.0)
    assert plant.effective(p, 1.0, -9.0, 0.4, 0.1) == (1.0, pbd - 2.0)
    assert plant.effective(p, 1.0, 0.5, 0.4, 0.1) == (1.0, 0.5)  # inside
    x = plant.constrain(p, [1.0, 9.0, 0, 0, 0.4, 0, 0, 0.1])  # the state projected
    assert x[:2] == [1.0, pbd + 2.0] and x[4] == 0.4
    # no limit (the default, NO_LIMIT) leaves the state alone
    assert plant.constrain(plant.PlantParams(), [1.0, 9.0, 0, 0, 9.0, 0, 0, 0.1])[:2] == [1.0, 9.0]


def test_effective_stops_the_turn_at_the_steering_stop():
    # at gamma_max the drive unit may turn back or follow the body (w = phi_b_dot), not on
    p = plant.PlantParams(gamma_max=0.3)
    pb = 0.1
    ph = pb + 0.3
    pbd = 1.0 * math.sin(ph - pb) / p.L_b
    assert plant.effective(p, 1.0, 5.0, ph, pb) == (1.0, pbd)
    assert plant.effective(p, 1.0, -5.0, ph, pb) == (1.0, -5.0)  # back from the stop
    assert plant.effective(p, 1.0, 5.0, ph - 0.01, pb) == (1.0, 5.0)  # not at it
    q = plant.PlantParams(gamma_min=-0.3)
    assert plant.effective(q, 1.0, -5.0, pb - 0.3, pb)[1] == 1.0 * math.sin(-0.3) / q.L_b


def test_effective_saturates_the_wheel_speeds():
    # L_h = 0.3 m: V = 1.2, w = 2 gives v_R = 1.5, v_L = 0.9; limited to 1.3 m/s the right
    # wheel runs at 1.3 and the turn keeps its radius: V and w scaled by 1.3/1.5
    p = plant.PlantParams(v_wheel_max=1.3)
    V, w = plant.effective(p, 1.2, 2.0, 0.0, 0.0)
    top = abs(1.2 + 2.0 * (0.5 * p.L_h))
    assert (V, w) == (1.2 * (1.3 / top), 2.0 * (1.3 / top))
    assert V + w * 0.15 == pytest.approx(1.3, abs=1e-15) and V / w == pytest.approx(0.6)
    assert plant.effective(p, -2.0, 0.0, 0.0, 0.0) == (-2.0 * (1.3 / 2.0), 0.0)  # backwards too
    assert plant.effective(p, 1.0, 1.0, 0.0, 0.0) == (1.0, 1.0)  # inside: untouched
    assert plant.effective(plant.PlantParams(), 9.0, 9.0, 0.0, 0.0) == (9.0, 9.0)


def test_the_limited_heading_turns_at_the_state_yaw_rate():
    # the point of issue 29 (1): under the steering-rate limit and the stop, phi_h_dot (the
    # state w) is the rate the heading turns at; torques that ask for far more yaw rate than
    # the limit allows (M_R - M_L = 12 N m: w' ~ 270 rad/s^2 unlimited). Measured as a
    # finite difference over 1 ms steps against the mean of w at the step's ends.
    for limits in ({"gamma_rate_max": 3.0}, {"gamma_max": 0.5, "gamma_min": -0.5},
                   {"v_wheel_max": 1.0, "gamma_rate_max": 3.0}):
        p = plant.PlantParams(**limits)
        fast = plant.fast_plant(p)
        x = plant.initial_state(p, 0.0, 0.0, 0.0)
        worst, bound, impacts = 0.0, 0, 0
        h = 1e-3
        for n in range(3000):
            M_L, M_R = (0.0, 12.0) if (n // 500) % 2 == 0 else (12.0, 0.0)
            y = fast(x, M_L, M_R, h, 1e-3)
            err = abs((y[4] - x[4]) / h - 0.5 * (x[1] + y[1]))
            if abs(y[1] - x[1]) < 1.0:  # w continuous; else the stop's impact (docs/model.md)
                worst = max(worst, err)
            else:
                impacts += 1
            pbd = y[0] * math.sin(y[4] - y[7]) / p.L_b
            bound += abs(abs(y[1] - pbd) - 3.0) < 1e-9 or abs(y[1] - pbd) < 1e-9
            x = y
        assert worst < 0.05, (limits, worst)
        assert impacts <= (6 if "gamma_max" in limits else 0), limits  # one per torque reversal
        assert bound > 500, limits  # the limit bound for a good part of the run
        if "v_wheel_max" in limits:
            assert max(abs(x[0] + x[1] * 0.15), abs(x[0] - x[1] * 0.15)) <= 1.0 + 1e-12


def test_a_negative_or_nan_rate_limit_is_refused():
    """By the plant's rows (AgvPlant.fmu checks them, agv_laws.interface); +inf is no limit."""
    for bad in (-1.0, math.nan):
        with pytest.raises(ValueError, match="gamma_rate_max must be >= 0"):
            check_parameters(plant.PlantParams(gamma_rate_max=bad), agv_plant.INTERFACE[-2:])
        with pytest.raises(ValueError, match="v_wheel_max must be >= 0"):
            check_parameters(plant.PlantParams(v_wheel_max=bad), agv_plant.INTERFACE[-2:])
    check_parameters(plant.PlantParams(gamma_rate_max=math.inf, v_wheel_max=math.inf),
                     agv_plant.INTERFACE[-2:])

"""AgvPlant.fmu in open loop, through fmpy: closed forms of (2)-(4), invariants of (6)-(11),
convergence of the internal RK4 step."""

import math

import numpy as np
import pytest
from conftest import open_fmu

# Table 1 values, written out here (not imported from sources/) so the test is an
# independent route to the numbers the FMU publishes.
R, L, m, I = 0.06, 0.30, 100.0, 0.11
F_sw, F_vw, F_sh, F_vh, C_roll = 2.94e-2, 5e-4, 0.1, 0.01, 0.01
G = 9.8


def run_plant(fmu_dir, M_L, M_R, T, h=1e-3, **params):
    """Step the plant with constant torques; return dict of output arrays at t = h..T."""
    names = ["V_h", "phi_h_dot", "x_h", "y_h", "phi_h", "x_b", "y_b", "phi_b", "gamma",
             "res_10", "res_11", "hitch", "v_L", "v_R"]
    with open_fmu(fmu_dir / "AgvPlant.fmu", parameters=params) as (fmu, vr):
        fmu.setReal([vr["M_L"], vr["M_R"]], [M_L, M_R])
        n = round(T / h)
        out = np.empty((n, len(names)))
        refs = [vr[k] for k in names]
        for i in range(n):
            fmu.doStep(i * h, h)
            out[i] = fmu.getReal(refs)
    return {k: out[:, j] for j, k in enumerate(names)}


def test_equal_torques_give_the_acceleration_of_2_3(fmu_dir):
    # rho_air = 0 leaves a linear ODE: m dV/dt = (M - F_sw)/R - F_vw V/R^2 - g m C_roll
    M = 2.0
    out = run_plant(fmu_dir, M, M, T=2.0, rho_air=0.0)
    alpha = ((M - F_sw) / R - G * m * C_roll) / m
    beta = F_vw / (R * R * m)
    h = 1e-3
    V = out["V_h"]
    i = 999  # t = 1.0 s: the tanh regularisation is saturated (V/v_eps ~ 230)
    accel = (V[i + 1] - V[i - 1]) / (2 * h)
    # central difference of an RK4 solution: truncation h^2 V'''/6 = h^2 beta^2 dV/dt / 6 ~ 1e-13
    assert accel == pytest.approx(alpha - beta * V[i], abs=1e-9)
    # Whole trajectory: the closed form of the linear ODE plus the speed the regularised
    # Coulomb terms (total F_c = g m C_roll + F_sw/R, scaled by tanh(V/v_eps)) give away
    # while V is below a few v_eps. Writing a0 = M/(R m), c = F_c/m, dV/dt = a0 - c tanh(V/eps)
    # near rest, so the excess is delta = eps * c * int_0^inf (1 - tanh u)/(a0 - c tanh u) du.
    t, v_eps = 2.0, 1e-3
    a0, c = M / (R * m), (G * m * C_roll + F_sw / R) / m
    u = np.linspace(0.0, 40.0, 400001)
    f = (1 - np.tanh(u)) / (a0 - c * np.tanh(u))
    delta = v_eps * c * float(np.sum((f[1:] + f[:-1]) * 0.5 * np.diff(u)))
    closed = alpha / beta * (1 - math.exp(-beta * t)) + delta * math.exp(-beta * t)
    # delta ~ 2.4e-4 m/s; the approximations (viscous term inside the transient, trapezoid
    # rule) leave < 1e-7 m/s
    assert V[-1] == pytest.approx(closed, abs=1e-7)
    # equal torques from rest: no yaw at all (exact symmetry of (2))
    assert np.all(out["phi_h_dot"] == 0.0)
    assert np.all(out["phi_h"] == 0.0)


def test_aerodynamic_drag_of_3(fmu_dir):
    # with the default rho_air = 1.225, S_agv = 0.3, C_aero = 0.35 the drag 0.5 rho S C V^2 adds
    M = 3.0
    out = run_plant(fmu_dir, M, M, T=3.0)
    V = out["V_h"]
    i = 2499
    drag = 0.5 * 1.225 * 0.3 * 0.35 * V[i] ** 2
    expected = ((M - F_sw) / R - F_vw * V[i] / R**2 - G * m * C_roll - drag) / m
    assert (V[i + 1] - V[i - 1]) / 2e-3 == pytest.approx(expected, abs=1e-9)


def test_opposite_torques_give_the_yaw_acceleration_of_2_4(fmu_dir):
    M = 0.5
    out = run_plant(fmu_dir, -M, M, T=1.0, x0=1.0, y0=-2.0, phi0=0.3)
    w = out["phi_h_dot"]
    i = 499  # t = 0.5 s, yaw rate ~ 1 rad/s, far beyond the regularisation scale
    accel = (w[i + 1] - w[i - 1]) / 2e-3
    # I dw/dt = (M - F_sw) L/R - (F_vw L^2/(2 R^2) + F_vh) w - F_sh
    expected = ((M - F_sw) * L / R - (F_vw * L * L / (2 * R * R) + F_vh) * w[i] - F_sh) / I
    # central-difference truncation h^2 w'''/6 with w''' = B^2 dw/dt ~ 0.4 rad/s^4: ~7e-8
    assert accel == pytest.approx(expected, abs=5e-7)
    # opposite torques: the drive unit spins in place (symmetry of (2): exactly zero)
    assert np.all(out["V_h"] == 0.0)
    assert np.all(out["x_h"] == 1.0) and np.all(out["y_h"] == -2.0)
    assert np.allclose(out["v_R"], -out["v_L"], rtol=0, atol=1e-15)


def test_equal_wheel_speeds_drive_straight(fmu_dir):
    phi0 = 0.7
    out = run_plant(fmu_dir, 1.5, 1.5, T=2.0, x0=0.5, y0=0.25, phi0=phi0)
    assert np.all(out["phi_h"] == phi0) and np.all(out["phi_b"] == phi0)
    assert np.all(out["gamma"] == 0.0)
    dx, dy = out["x_h"] - 0.5, out["y_h"] - 0.25
    assert dx[-1] > 0.1  # it moved
    # along the heading line to round-off of the RK4 sums (|x| ~ 0.3 m, eps ~ 1e-16)
    assert np.max(np.abs(dy * math.cos(phi0) - dx * math.sin(phi0))) < 1e-13
    assert np.allclose(out["v_L"], out["v_R"], rtol=0, atol=0)


def test_constraint_residuals_stay_at_round_off(fmu_dir):
    out = run_plant(fmu_dir, 1.0, 2.0, T=5.0)
    assert abs(out["gamma"]).max() > 0.1  # the manoeuvre really steers the body
    # (10), (11) hold identically for the body kinematics (7): only round-off remains
    assert np.max(np.abs(out["res_10"])) < 1e-13
    assert np.max(np.abs(out["res_11"])) < 1e-13
    # the hitch |p_h - p_b - L_b e_b| is conserved by (6)-(7) up to RK4 truncation
    assert np.max(out["hitch"]) < 1e-9


def _final_pose(fmu_dir, dt_max, **params):
    out = run_plant(fmu_dir, 1.0, 1.1, T=2.0, h=4e-3, dt_max=dt_max, **params)
    return np.array([out[k][-1] for k in ("x_h", "y_h", "phi_h", "x_b", "y_b", "phi_b")])


def test_halving_the_internal_step_changes_the_result_by_less_than_1e_8(fmu_dir):
    # default regularisation v_eps = 1 mm/s: the start from rest crosses the tanh region in
    # a few ms, which limits the order, but 1 ms -> 0.5 ms moves the pose by ~1.4e-9 m/rad
    d = np.max(np.abs(_final_pose(fmu_dir, 1e-3) - _final_pose(fmu_dir, 5e-4)))
    assert d < 1e-8


def test_internal_rk4_converges_at_fourth_order(fmu_dir):
    # with a regularisation the steps resolve (v_eps = 5 cm/s) the RK4 error shrinks 16x
    # per halving; 12..20 allows for the higher-order terms at these step sizes
    p = [_final_pose(fmu_dir, dt, v_eps=0.05) for dt in (4e-3, 2e-3, 1e-3)]
    d1, d2 = np.max(np.abs(p[0] - p[1])), np.max(np.abs(p[1] - p[2]))
    assert 12.0 < d1 / d2 < 20.0


@pytest.mark.parametrize("name,value,message", [
    ("m", -1.0, "m must be finite and > 0 kg"),
    ("I_h", 0.0, "I_h must be finite and > 0"),
    ("F_sw", -0.1, "F_sw must be finite and >= 0"),
    ("dt_max", 0.0, "dt_max must be finite and > 0"),
])
def test_plant_rejects_impossible_parameters(fmu_dir, name, value, message):
    from orchestrator.cosim.master import InitError, simulate
    from orchestrator.cosim.figure2 import figure2_system
    s = figure2_system("circle")
    s.components["plant"].parameters[name] = value
    with pytest.raises(InitError, match=message):
        simulate(s)

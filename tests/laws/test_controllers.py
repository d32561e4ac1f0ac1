"""PiSpeedController, InverseKinematics and LpcTracker FMUs through fmpy, against (14)-(17),
(22)-(26) and (34) worked by hand."""

import math

import pytest
from conftest import open_fmu


def test_pi_step_response_is_kp_plus_ki_ramp(fmu_dir):
    # (15)-(17) with v_ref = 1, v = 0 held: after step n, I = n h, M = Kp + Ki n h
    Kp, Ki, h = 100.0, 1000.0, 1e-3
    with open_fmu(fmu_dir / "PiSpeedController.fmu", parameters={"Kp": Kp, "Ki": Ki}) as (fmu, vr):
        fmu.setReal([vr["v_ref"], vr["v"]], [1.0, 0.0])
        for n in range(1, 101):
            fmu.doStep((n - 1) * h, h)
            (M,) = fmu.getReal([vr["M"]])
            # exact in binary up to the summation of h: 100 additions of 1e-3 -> ~1e-14
            assert M == pytest.approx(Kp + Ki * n * h, abs=1e-10)


def test_pi_torque_limit_holds_the_integrator(fmu_dir):
    params = {"Kp": 10.0, "Ki": 100.0, "M_max": 12.0}
    with open_fmu(fmu_dir / "PiSpeedController.fmu", parameters=params) as (fmu, vr):
        fmu.setReal([vr["v_ref"], vr["v"]], [1.0, 0.0])
        ms = []
        for n in range(50):
            fmu.doStep(n * 1e-2, 1e-2)
            ms.append(fmu.getReal([vr["M"]])[0])
        # unsaturated while 10 + 100*0.01*n <= 12, i.e. n <= 2; clamped afterwards
        assert ms[0] == pytest.approx(11.0, abs=1e-12)
        assert ms[1] == pytest.approx(12.0, abs=1e-12)
        assert all(m == 12.0 for m in ms[2:])
        # the integrator stopped at I = 0.02 m (steps 1-2); with zero error M = Ki*I = 2 N m
        fmu.setReal([vr["v"]], [1.0])
        fmu.doStep(0.5, 1e-2)
        assert fmu.getReal([vr["M"]])[0] == pytest.approx(100.0 * 0.02, abs=1e-12)


def test_two_pi_instances_are_independent(fmu_dir):
    path = fmu_dir / "PiSpeedController.fmu"
    with open_fmu(path, "left", {"Kp": 1.0, "Ki": 2.0}) as (a, vr), \
            open_fmu(path, "right", {"Kp": 3.0, "Ki": 5.0}) as (b, _):
        a.setReal([vr["v_ref"], vr["v"]], [1.0, 0.5])
        b.setReal([vr["v_ref"], vr["v"]], [-2.0, 0.0])
        for n in range(10):
            a.doStep(n * 0.1, 0.1)
            b.doStep(n * 0.1, 0.1)
        # left: e = 0.5, I = 0.5; right: e = -2, I = -2 (10 steps of 0.1 s)
        assert a.getReal([vr["M"]])[0] == pytest.approx(1.0 * 0.5 + 2.0 * 0.5, abs=1e-12)
        assert b.getReal([vr["M"]])[0] == pytest.approx(3.0 * -2.0 + 5.0 * -2.0, abs=1e-12)


def test_inverse_kinematics_14(fmu_dir):
    with open_fmu(fmu_dir / "InverseKinematics.fmu", parameters={"L_h": 0.3}) as (fmu, vr):
        fmu.setReal([vr["u"], vr["w"]], [0.8, 2.0])
        fmu.doStep(0.0, 1e-3)
        vl, vrr = fmu.getReal([vr["v_L_ref"], vr["v_R_ref"]])
    # v_L = u - w L/2 = 0.8 - 0.3 = 0.5; v_R = 0.8 + 0.3 = 1.1
    assert vl == pytest.approx(0.5, abs=1e-15)
    assert vrr == pytest.approx(1.1, abs=1e-15)


def lpc_outputs(fmu_dir, inputs, K=1.5, a=0.08):
    with open_fmu(fmu_dir / "LpcTracker.fmu", parameters={"K": K, "a": a}) as (fmu, vr):
        fmu.setReal([vr[k] for k in inputs], list(inputs.values()))
        fmu.doStep(0.0, 1e-3)
        names = ["u", "w", "e", "e_x", "e_y", "e_lat", "V"]
        return dict(zip(names, fmu.getReal([vr[k] for k in names])))


def test_lpc_26_heading_zero(fmu_dir):
    # phi_h = 0: h = (x_h + a, y_h), J^-1 = diag(1, 1/a)
    # he = (1.0 - 0.58, 0.3 - 0.1) = (0.42, 0.2); v = hd_dot + K he = (0.2 + 0.63, 0.1 + 0.3)
    # u = 0.83 m/s, w = 0.4 / 0.08 = 5 rad/s
    out = lpc_outputs(fmu_dir, dict(x_d=1.0, y_d=0.3, phi_d=0.0, dx_d=0.2, dy_d=0.1, v_refd=0.22,
                                    x_h=0.5, y_h=0.1, phi_h=0.0))
    assert out["u"] == pytest.approx(0.83, abs=1e-12)
    assert out["w"] == pytest.approx(5.0, abs=1e-12)
    assert out["e_x"] == pytest.approx(0.42, abs=1e-12)
    assert out["e_y"] == pytest.approx(0.2, abs=1e-12)
    assert out["e"] == pytest.approx(math.hypot(0.42, 0.2), abs=1e-12)
    assert out["V"] == pytest.approx(0.5 * (0.42**2 + 0.2**2), abs=1e-12)  # (34)
    assert out["e_lat"] == pytest.approx(0.2, abs=1e-12)  # phi_d = 0: lateral = y error


def test_lpc_26_heading_quarter_turn(fmu_dir):
    # phi_h = pi/2: h = (x_h, y_h + a); J^-1 = [[0, 1], [-1/a, 0]]
    # he = (0 - 0, 1 - 0.08) = (0, 0.92); v = (0.5 + 0, 0 + 1.0*0.92) = (0.5, 0.92)
    # u = v_y = 0.92 m/s, w = -v_x / a = -6.25 rad/s
    out = lpc_outputs(fmu_dir, dict(x_d=0.0, y_d=1.0, phi_d=math.pi, dx_d=0.5, dy_d=0.0, v_refd=0.5,
                                    x_h=0.0, y_h=0.0, phi_h=math.pi / 2), K=1.0)
    assert out["u"] == pytest.approx(0.92, abs=1e-12)
    assert out["w"] == pytest.approx(-6.25, abs=1e-12)
    # phi_d = pi: e_lat = -sin(pi)*0 + cos(pi)*0.92 = -0.92
    assert out["e_lat"] == pytest.approx(-0.92, abs=1e-12)


def test_lpc_exact_velocity_tracking_gives_exponential_decay(fmu_dir):
    # (26) makes h_dot = hd_dot + K he when u, w are applied exactly: he_dot = -K he,
    # so V_dot = -2 K V (33)-(35). Check the one-step identity J [u, w] = hd_dot + K he.
    phi, a, K = 0.7, 0.08, 1.5
    inp = dict(x_d=0.3, y_d=-0.2, phi_d=0.1, dx_d=0.4, dy_d=0.9, v_refd=1.0, x_h=0.1, y_h=0.05,
               phi_h=phi)
    out = lpc_outputs(fmu_dir, inp, K=K, a=a)
    hx, hy = 0.1 + a * math.cos(phi), 0.05 + a * math.sin(phi)
    jx = math.cos(phi) * out["u"] - a * math.sin(phi) * out["w"]
    jy = math.sin(phi) * out["u"] + a * math.cos(phi) * out["w"]
    assert jx == pytest.approx(0.4 + K * (0.3 - hx), abs=1e-12)
    assert jy == pytest.approx(0.9 + K * (-0.2 - hy), abs=1e-12)

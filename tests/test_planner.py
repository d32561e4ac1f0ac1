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
    # tau(s) comes from a polynomial per segment accurate to ~2e-14 rad (tests/test_curves.py),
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

"""The reference curves and their arc-length inverse (sources/agv_laws/curves.py).

A unit test on the laws (the orchestrator never imports them; the tests may). The planner
FMU's outputs are tested through fmpy in test_planner.py; here the two routes to the
parameter at a given arc length are compared (Newton on the quadrature vs the per-segment
polynomial the FMU evaluates), and the analytic second derivatives behind the curvature are
checked against finite differences and closed-form curvatures.
"""

import math
import random

import pytest

from agv_laws import curves
from agv_laws import params as P

SHAPES = {
    "circle": lambda: curves.circle(P.A_CIR),
    "ellipse": lambda: curves.ellipse(P.A_ELI, P.B_ELI),
    "lemniscate": lambda: curves.lemniscate(P.A_LEM),
}


@pytest.fixture(scope="module", params=sorted(SHAPES))
def curve(request):
    return request.param, curves.ArcLengthCurve(*SHAPES[request.param]())


def test_polynomial_inverse_matches_newton_at_random_arc_lengths(curve):
    # Newton is iterated to a 1e-15 rad step; the interpolation error of a degree-7
    # polynomial over 1/128 of the curve is far below rounding, so what is left is the
    # rounding of tau itself (|tau| <= 3 laps * 2 pi ~ 19 rad, eps * 19 ~ 4e-15): 1e-13 rad
    # leaves room for the Horner sum's few ulps and would catch a wrong node or coefficient
    # (the first neglected Chebyshev term is ~1e-9 rad with 4 nodes instead of 8)
    _, c = curve
    rng = random.Random(11)
    worst = max(abs(c.tau_at(s) - c.tau_newton(s))
                for s in (rng.uniform(0.0, 3.0 * c.perimeter) for _ in range(4000)))
    assert worst < 1e-13


def test_inverse_is_exact_at_segment_ends_and_continuous_across_them(curve):
    # at a knot the two neighbouring polynomials must agree with the knot parameter
    _, c = curve
    for i in range(1, len(c.knots) - 1, 7):
        s = c.cum[i]
        left = c.tau_at(math.nextafter(s, -math.inf))
        right = c.tau_at(s)
        assert right == pytest.approx(c.knots[i], abs=1e-13)
        assert left == pytest.approx(right, abs=1e-13)


def test_arc_length_of_the_inverse_is_the_requested_one(curve):
    # independent route: integrate |c'| from 0 to tau_at(s) with a fine composite Simpson
    # rule (2000 intervals per rad, error ~ h^4 |c'|'''' / 180 < 1e-12 m) and compare with s
    _, c = curve
    for s in (0.1, 0.37 * c.perimeter, 0.9 * c.perimeter):
        tau = c.tau_at(s)
        n = 2 * math.ceil(1000 * tau)
        h = tau / n
        total = c.speed(0.0) + c.speed(tau)
        total += sum((4 if j % 2 else 2) * c.speed(j * h) for j in range(1, n))
        assert total * h / 3 == pytest.approx(s, abs=1e-10)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_frame_is_point_derivative_and_second_derivative(name):
    # frame() is what the planner evaluates; point/deriv are the readable forms and the
    # second derivative is checked against a 4th-order central difference of deriv
    # (h = 1e-3: truncation ~ h^4 |c^(5)| / 30 < 1e-9 m on these curves, rounding ~1e-13)
    point, deriv, frame = SHAPES[name]()
    for j in range(100):
        t = 0.0629 * j + 0.01
        x, y, dx, dy, ddx, ddy = frame(t)
        assert (x, y) == pytest.approx(point(t), abs=1e-15)
        assert (dx, dy) == pytest.approx(deriv(t), abs=1e-15)
        h = 1e-3
        a, b, c_, d = deriv(t + 2 * h), deriv(t + h), deriv(t - h), deriv(t - 2 * h)
        fd = [(-a[i] + 8 * b[i] - 8 * c_[i] + d[i]) / (12 * h) for i in range(2)]
        assert ddx == pytest.approx(fd[0], abs=1e-9)
        assert ddy == pytest.approx(fd[1], abs=1e-9)


def test_curvature_closed_forms():
    # circle: 1/a; ellipse at tau = 0: a/b^2; lemniscate (polar r^2 = k^2 cos 2theta):
    # kappa = 3 r / k^2, with r the distance from the centre (sign: + on the right loop)
    c = curves.ArcLengthCurve(*SHAPES["circle"]())
    for s in (0.0, 1.0, 3.0):
        assert c.sample(s, 0.1)[5] == pytest.approx(1.0 / P.A_CIR, rel=1e-13)
    e = curves.ArcLengthCurve(*SHAPES["ellipse"]())
    assert e.sample(0.0, 0.1)[5] == pytest.approx(P.A_ELI / P.B_ELI ** 2, rel=1e-12)
    lem = curves.ArcLengthCurve(*SHAPES["lemniscate"]())
    k = math.sqrt(2.0) * P.A_LEM
    for s in (0.05, 0.2, 1.0, 2.0):
        x, y, _, _, _, kappa = lem.sample(s, 0.1)
        assert abs(kappa) == pytest.approx(3.0 * math.hypot(x, y) / k ** 2, rel=1e-11)


def test_perimeter_does_not_depend_on_the_segment_count():
    # 5-point Gauss-Legendre per segment: 128 and 512 segments agree to rounding; the
    # lemniscate's perimeter is 2 varpi k (varpi = 2.622057554292119...)
    for name in SHAPES:
        a = curves.ArcLengthCurve(*SHAPES[name](), segments=128)
        b = curves.ArcLengthCurve(*SHAPES[name](), segments=512, nodes=4)
        assert a.perimeter == pytest.approx(b.perimeter, abs=1e-13)
    lem = curves.ArcLengthCurve(*SHAPES["lemniscate"]())
    assert lem.perimeter == pytest.approx(2 * 2.62205755429211981046 * math.sqrt(2) * P.A_LEM,
                                          rel=1e-14)

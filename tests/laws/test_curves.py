"""The reference curves and their arc-length inverse (sources/agv_laws/curves.py).

A unit test on the laws (the orchestrator never imports them; the tests may). The planner
FMU's outputs are tested through fmpy in test_planner.py; here the two routes to the
parameter at a given arc length are compared (Newton on the quadrature vs the per-segment
polynomial the FMU evaluates), and the analytic second derivatives behind the curvature are
checked against finite differences and closed-form curvatures.
"""

import math
import random

import numpy as np
import pytest

from agv_laws import curves
from agv_laws import params

SHAPES = {
    "circle": lambda: curves.circle(params.A_CIR),
    "ellipse": lambda: curves.ellipse(params.A_ELI, params.B_ELI),
    "lemniscate": lambda: curves.lemniscate(params.A_LEM),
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
        assert c.sample(s, 0.1)[5] == pytest.approx(1.0 / params.A_CIR, rel=1e-13)
    e = curves.ArcLengthCurve(*SHAPES["ellipse"]())
    assert e.sample(0.0, 0.1)[5] == pytest.approx(params.A_ELI / params.B_ELI ** 2, rel=1e-12)
    lem = curves.ArcLengthCurve(*SHAPES["lemniscate"]())
    k = math.sqrt(2.0) * params.A_LEM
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
    assert lem.perimeter == pytest.approx(2 * 2.62205755429211981046 * math.sqrt(2) * params.A_LEM,
                                          rel=1e-14)


def test_arc_length_closed_form_of_the_speed_profile():
    """s(t) = integral of V |sin(w t)| (the planner's desired arc length), by hand at the
    half periods (s = V/w (2n + 1 - cos(w t - n pi)): 0, V/w at a quarter, 2V/w at pi/w,
    3V/w at 3pi/2w), and against a midpoint sum of V |sin(w t)| over 2.3 periods (second
    route; 20000 intervals: error at most (h^2/24) max|s''| T = 3.2e-7 m here)."""
    V, w = 1.7, 1.3
    assert curves.arc_length_closed_form(0.0, V, w) == 0.0
    for wt, expected in ((math.pi / 2, 1.0), (math.pi, 2.0), (1.5 * math.pi, 3.0),
                         (2 * math.pi, 4.0)):
        assert curves.arc_length_closed_form(wt / w, V, w) == pytest.approx(
            expected * V / w, rel=1e-14), wt
    T, n = 2.3 * 2 * math.pi / w, 20000
    h = T / n
    riemann = sum(V * abs(math.sin(w * (k + 0.5) * h)) for k in range(n)) * h
    assert curves.arc_length_closed_form(T, V, w) == pytest.approx(riemann, abs=3.2e-7)


def test_arc_length_with_another_node_count_takes_the_general_horner_loop(curve):
    """The forward polynomial of degree ``nodes - 1``: 8 nodes (the default) take the
    unrolled Horner sum, other counts the loop; 6 nodes on 512 segments give the same arc
    lengths to 1e-9 m (interpolation at rounding level for both)."""
    name, path = curve
    other = curves.ArcLengthCurve(*SHAPES[name](), segments=512, nodes=6)
    rng = random.Random(3)
    for _ in range(200):
        tau = rng.uniform(0.0, 2 * math.tau)
        assert other.arc_length(tau) == pytest.approx(path.arc_length(tau), abs=1e-9)


# ---- arc length of a parameter, and the closest point (the planner's guidance error) ----

def test_arc_length_inverts_tau_at_and_is_continuous_over_laps(curve):
    # two routes: arc_length is a per-segment polynomial in tau, tau_newton Newton on the
    # Gauss-Legendre quadrature; both are exact to rounding, so s -> tau -> s returns s to a
    # few ulps of s (|s| <= 3 laps ~ 36 m, eps * 36 ~ 8e-15 m): 5e-14 m would catch a wrong
    # node or segment (one neglected Chebyshev term is ~1e-9 m with 4 nodes instead of 8)
    _, c = curve
    rng = random.Random(12)
    for _ in range(3000):
        s = rng.uniform(-c.perimeter, 2.0 * c.perimeter)
        assert c.arc_length(c.tau_newton(s)) == pytest.approx(s, abs=5e-14)
    for t in (0.0, 0.3, 2.0, 6.0):
        assert c.arc_length(t + curves.TWO_PI) - c.arc_length(t) == pytest.approx(
            c.perimeter, abs=5e-14)
    # a third route, independent of the quadrature: composite Simpson on |c'| (as above)
    tau = 2.5
    n = 2 * math.ceil(1000 * tau)
    h = tau / n
    total = c.speed(0.0) + c.speed(tau) + sum((4 if j % 2 else 2) * c.speed(j * h)
                                              for j in range(1, n))
    assert c.arc_length(tau) == pytest.approx(total * h / 3, abs=1e-10)


def dense_points(name, n=200_000):
    """The curve's points at n equally spaced parameters, written here from (37)-(42)
    (an independent route: not curves.py's code)."""
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    if name == "circle":
        return t, params.A_CIR * np.cos(t), params.A_CIR * np.sin(t)
    if name == "ellipse":
        return t, params.A_ELI * np.cos(t), params.B_ELI * np.sin(t)
    k = math.sqrt(2.0) * params.A_LEM
    d = 1.0 + np.sin(t) ** 2
    return t, k * np.cos(t) / d, k * np.cos(t) * np.sin(t) / d


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_closest_point_matches_a_dense_brute_force_search(name):
    # 150 random points in the box around the curve and 150 within 0.3 m of it (a random
    # curve point moved along a random direction). The dense minimum over 2e5 samples is
    # never below the true minimum, and above it by at most max f' * (spacing/2)^2 in d^2
    # (d^2 has second derivative 2 f' = 2 (|c'|^2 + c''.(c - h)), |f'| < 40 m^2 here)
    t_all, xs, ys = dense_points(name)
    spacing = t_all[1]
    bound = 40.0 * (spacing / 2) ** 2  # [m^2], 1e-8
    frame = SHAPES[name]()[2]
    rng = random.Random(7)
    half = 1.2 * max(np.max(np.abs(xs)), np.max(np.abs(ys)))
    for k in range(300):
        if k % 2:
            hx, hy = rng.uniform(-half, half), rng.uniform(-half, half)
        else:
            x, y = frame(rng.uniform(0.0, 2 * math.pi))[:2]
            r, th = rng.uniform(0.0, 0.3), rng.uniform(-math.pi, math.pi)
            hx, hy = x + r * math.cos(th), y + r * math.sin(th)
        tau = curves.closest_global(frame, hx, hy)
        fr = frame(tau)
        d_search = math.hypot(fr[0] - hx, fr[1] - hy)
        d2 = (xs - hx) ** 2 + (ys - hy) ** 2
        j = int(np.argmin(d2))
        assert d_search ** 2 <= d2[j] + 1e-13  # never farther than the best sample
        assert d2[j] - d_search ** 2 <= bound  # and as close as the true minimum
        # the sign: the brute-force point's left normal (tangent by a central difference of
        # the dense samples) against h
        tx, ty = xs[(j + 1) % len(xs)] - xs[j - 1], ys[(j + 1) % len(ys)] - ys[j - 1]
        side = tx * (ys[j] - hy) - ty * (xs[j] - hx)
        e = curves.signed_distance(fr, hx, hy)
        assert abs(e) == pytest.approx(d_search, abs=1e-15)
        if math.sqrt(d2[j]) > 1e-3:  # sign defined away from the curve itself
            assert math.copysign(1.0, e) == math.copysign(1.0, side)


def test_circle_closed_form_signed_distance():
    # counter-clockwise circle: the path is to the left (towards the centre) of a point
    # outside it and to the right of a point inside it, so e_gui = |h| - a_cir, and the
    # closest point is at the polar angle of h; Newton converges to rounding (1e-15)
    frame = SHAPES["circle"]()[2]
    for r, angle in ((0.2, 0.3), (0.69, 2.0), (0.71, -1.0), (1.5, 3.1), (0.05, -2.5)):
        hx, hy = r * math.cos(angle), r * math.sin(angle)
        tau = curves.closest_global(frame, hx, hy, prefer=angle)
        assert tau == pytest.approx(angle, abs=1e-12)
        assert curves.signed_distance(frame(tau), hx, hy) == pytest.approx(r - params.A_CIR, abs=1e-15)


def test_ellipse_point_inside_the_evolute_has_its_closest_point_off_the_axis():
    # h = (x0, 0) with |x0| < (a^2 - b^2)/a: f(tau) = sin(tau) (a x0 - (a^2 - b^2) cos(tau)),
    # so besides the vertices the feet are cos(tau) = a x0/(a^2 - b^2), at the distance
    # b sqrt(1 - x0^2/(a^2 - b^2)) (less than to any vertex); the point is inside: e_gui < 0
    a, b = params.A_ELI, params.B_ELI
    c2 = a * a - b * b
    frame = SHAPES["ellipse"]()[2]
    for x0 in (0.0, 0.3, -0.7, 1.0):
        assert abs(x0) < c2 / a
        foot = math.acos(a * x0 / c2)
        dist = b * math.sqrt(1.0 - x0 * x0 / c2)
        # nearer than the vertices (x0 = 0: the feet are the minor-axis vertices themselves)
        assert dist < min(math.hypot(x0, b), a - abs(x0)) or x0 == 0.0
        tau = curves.closest_global(frame, x0, 0.0)
        # the two feet tie; equally far in parameter from prefer = 0, the one in (0, pi) wins
        assert tau == pytest.approx(foot, abs=1e-12)
        assert curves.signed_distance(frame(tau), x0, 0.0) == pytest.approx(-dist, abs=1e-14)
        # preferring a parameter below the axis picks the other foot
        assert curves.closest_global(frame, x0, 0.0, prefer=-1.0) == pytest.approx(-foot, abs=1e-12)


def offset_point(frame, tau, d):
    """The point d [m] to the left of c(tau) along its left unit normal (the path then lies
    to the right of the point: e_gui = -d)."""
    x, y, dx, dy = frame(tau)[:4]
    sp = math.hypot(dx, dy)
    return x - d * dy / sp, y + d * dx / sp


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_tracking_a_point_moving_beside_the_path(name):
    # a point 3 cm to the right of c(tau(t)) (closer than every radius of curvature,
    # >= 0.35 m): its foot is c(tau(t)) and the path lies 3 cm to its left, e_gui = +0.03;
    # the tracked parameter equals tau(t) to Newton's convergence (< 1e-12 rad) over 1.5 laps.
    # Random increments up to 6e-3 rad (a few times a 1 ms step at 1 m/s) make the
    # extrapolated start ~1e-3 rad off, so a loose stopping rule would show
    frame = SHAPES[name]()[2]
    proj = curves.PathProjection(frame)
    d = -0.03
    rng = random.Random(4)
    tau = 0.0
    for _ in range(3000):
        tau += rng.uniform(0.0, 6e-3)
        hx, hy = offset_point(frame, tau, d)
        found, e = proj.update(hx, hy, prefer=tau)
        assert found == pytest.approx(tau, abs=1e-12)  # continuous: no 2 pi jump on laps
        assert e == pytest.approx(-d, abs=1e-12)
    assert proj.global_searches == 1


def test_lemniscate_crossing_stays_on_the_branch_being_followed():
    # at the self-crossing (tau = pi/2, the origin) the branches cross at right angles, so a
    # point 2 cm beside one branch lies almost on the other: a global search jumps there,
    # the local tracking keeps the branch (foot tau; the point is to the left of the path,
    # so e_gui = -d) and tau stays continuous
    frame = SHAPES["lemniscate"]()[2]
    proj = curves.PathProjection(frame)
    d = 0.02
    crossing = None
    for k in range(2001):
        tau = math.pi / 2 - 0.3 + 0.6 * k / 2000
        hx, hy = offset_point(frame, tau, d)
        found, e = proj.update(hx, hy, prefer=tau)
        assert found == pytest.approx(tau, abs=1e-12)
        assert e == pytest.approx(-d, abs=1e-12)
        if k == 1000:
            crossing = hx, hy
    assert proj.global_searches == 1
    g = curves.closest_global(frame, *crossing, prefer=math.pi / 2)
    fr = frame(g)
    assert abs(math.remainder(g - 3 * math.pi / 2, curves.TWO_PI)) < 0.05  # the other branch
    assert math.hypot(fr[0] - crossing[0], fr[1] - crossing[1]) < d / 10


def test_passing_the_centre_of_curvature_falls_back_to_the_global_search():
    # a point crossing the circle's centre along the x axis: at tau = 0, f' = a^2 - a^2 + a x
    # = a x, so the local minimum disappears past the centre (x <= 0) and the closest point
    # jumps to tau = pi; e_gui = |h| - a_cir throughout
    frame = SHAPES["circle"]()[2]
    proj = curves.PathProjection(frame)
    for k in range(61):
        hx = 0.3 - 0.01 * k + 1e-9  # avoid the centre itself (every point is a foot)
        tau, e = proj.update(hx, 0.0)
        assert e == pytest.approx(abs(hx) - params.A_CIR, abs=1e-12)
        assert math.cos(tau) == pytest.approx(math.copysign(1.0, hx), abs=1e-12)
    assert proj.global_searches == 2
    # continuous over laps: the jump went to the 2 pi-equivalent nearest the old parameter
    assert tau == pytest.approx(math.pi, abs=1e-12) or tau == pytest.approx(-math.pi, abs=1e-12)


def test_fused_local_step_is_bitwise_foot_newton_and_signed_distance():
    # PathProjection.update inlines foot_newton + signed_distance; the same expressions in
    # the same order give the same floats (exact equality over 3000 random moves)
    rng = random.Random(9)
    for name in sorted(SHAPES):
        frame = SHAPES[name]()[2]
        proj = curves.PathProjection(frame)
        tau = 0.1
        proj.update(*offset_point(frame, tau, 0.01))
        for _ in range(3000):
            tau += rng.uniform(0.0, 2e-3)
            hx, hy = offset_point(frame, tau, rng.uniform(-0.05, 0.05))
            start = proj.start()
            expected = curves.foot_newton(frame, hx, hy, start)
            got = proj.update(hx, hy)
            assert got == (expected[0], curves.signed_distance(expected[1], hx, hy))


def test_guidance_sensor_reads_the_sensed_point_and_reuses_an_unchanged_pose():
    """GuidanceSensor on the circle of radius R, by hand: a pose (r - a, 0) heading 0 senses
    the point (r, 0), whose closest point is (R, 0) (tau = 0, s_gui = 0); travelling
    counter-clockwise the path lies to the right of a point inside, so e_gui = r - R.
    The same pose again is not searched again; a first reading a lap later (s_ref one
    perimeter on) finds the same point on that lap: s_gui = 2 pi R."""
    from agv_laws.guidance import GuidanceSensor

    R, a, r, L = params.A_CIR, 0.08, 0.9 * params.A_CIR, 0.3
    path = curves.ArcLengthCurve(*curves.circle(R))
    sensor = GuidanceSensor(path, a, L)
    e, s_gui, phi_gui, x_la, y_la = sensor.read(r - a, 0.0, 0.0, 0.0)
    # e: one subtraction and a division by |c'| = R (rounding ~1e-16 m); s_gui: the forward
    # polynomial at tau within Newton's 1e-14 rad of 0 (rounding-level, ~1e-13 m)
    assert e == pytest.approx(r - R, abs=1e-12) and s_gui == pytest.approx(0.0, abs=1e-12)
    # the tangent at (R, 0) points along +y; the look-ahead point is the arc L further on,
    # (R cos(L/R), R sin(L/R)) (the inverse arc-length polynomial: ~1e-12 m)
    assert phi_gui == pytest.approx(math.pi / 2, abs=1e-12)
    assert (x_la, y_la) == (pytest.approx(R * math.cos(L / R), abs=1e-9),
                            pytest.approx(R * math.sin(L / R), abs=1e-9))
    searches = sensor.projection.global_searches
    assert sensor.read(r - a, 0.0, 0.0, 123.0) == (e, s_gui, phi_gui, x_la, y_la)  # the same
    assert sensor.projection.global_searches == searches
    # a pose that moved is read anew: the sensed point at heading pi/2 is (r - a, a)
    e2, s2 = sensor.read(r - a, 0.0, math.pi / 2, 0.0)[:2]
    assert e2 == pytest.approx(math.hypot(r - a, a) - R, abs=1e-12)
    # above the x axis (a ahead along +y), not below: the closest point's arc length is
    # R atan2(a, r - a) > 0 (the polynomials: ~1e-12 m)
    assert s2 == pytest.approx(R * math.atan2(a, r - a), abs=1e-9)
    later = GuidanceSensor(path, a)
    e1, s1, _, x1, y1 = later.read(r - a, 0.0, 0.0, path.perimeter)
    assert e1 == pytest.approx(r - R, abs=1e-12)
    assert (x1, y1) == (pytest.approx(R, abs=1e-9), pytest.approx(0.0, abs=1e-9))  # L = 0
    assert s1 == pytest.approx(2.0 * math.pi * R, abs=1e-9)  # perimeter: quadrature, ~1e-12

"""Reference curves (37)-(42) and the arc-length sampling of section 4.

The desired point moves along the curve at speed ``v_refd(t) = V_amp*|sin(omega_v t)|``
(section 6), so its arc length is ``s(t)``, integrated in closed form, and the curve
parameter is found by inverting the arc length (Gauss-Legendre table, Newton at
Chebyshev points, a polynomial per segment).
"""

import bisect
import math

TWO_PI = 2.0 * math.pi
# 5-point Gauss-Legendre nodes and weights on [-1, 1]
_GL = (
    (0.0, 0.5688888888888889),
    (-0.5384693101056831, 0.4786286704993665),
    (0.5384693101056831, 0.4786286704993665),
    (-0.9061798459386640, 0.2369268850561891),
    (0.9061798459386640, 0.2369268850561891),
)


def circle(a):
    """(37)-(38): ``(point, deriv, frame)`` functions of the parameter tau [rad]; ``frame``
    returns point, first and second derivative at once (one sin/cos)."""
    def frame(t):
        s, c = math.sin(t), math.cos(t)
        return a * c, a * s, -a * s, a * c, -a * c, -a * s

    return (lambda t: (a * math.cos(t), a * math.sin(t)),
            lambda t: (-a * math.sin(t), a * math.cos(t)), frame)


def ellipse(a, b):
    """(39)-(40)."""
    def frame(t):
        s, c = math.sin(t), math.cos(t)
        return a * c, b * s, -a * s, b * c, -a * c, -b * s

    return (lambda t: (a * math.cos(t), b * math.sin(t)),
            lambda t: (-a * math.sin(t), b * math.cos(t)), frame)


def lemniscate(a):
    """(41)-(42), Bernoulli's lemniscate with k = sqrt(2)*a: (x^2+y^2)^2 = k^2 (x^2-y^2).

    With u = sin(tau): x' = -k u (3 - u^2)/(1+u^2)^2, y' = k (1 - 3u^2)/(1+u^2)^2 and, by
    the chain rule (du/dtau = cos tau), x'' = -k cos(tau) (3 - 12u^2 + u^4)/(1+u^2)^3,
    y'' = k cos(tau) (6u^3 - 10u)/(1+u^2)^3."""
    k = math.sqrt(2.0) * a

    def point(t):
        s, c = math.sin(t), math.cos(t)
        d = 1.0 + s * s
        return k * c / d, k * c * s / d

    def deriv(t):
        s = math.sin(t)
        s2 = s * s
        d2 = (1.0 + s2) ** 2
        return -k * s * (3.0 - s2) / d2, k * (1.0 - 3.0 * s2) / d2

    def frame(t):
        s, c = math.sin(t), math.cos(t)
        s2 = s * s
        d = 1.0 + s2
        d2 = d * d
        kc3 = k * c / (d2 * d)
        return (k * c / d, k * c * s / d, -k * s * (3.0 - s2) / d2, k * (1.0 - 3.0 * s2) / d2,
                -kc3 * (3.0 - 12.0 * s2 + s2 * s2), kc3 * (6.0 * s2 - 10.0) * s)

    return point, deriv, frame


def arc_length_closed_form(t, V_amp, omega_v):
    """s(t) = integral_0^t V_amp |sin(omega_v tau)| dtau [m], exact for t >= 0."""
    n = math.floor(omega_v * t / math.pi)
    return V_amp / omega_v * (2.0 * n + 1.0 - math.cos(omega_v * t - n * math.pi))


class ArcLengthCurve:
    """A closed curve parameterised by arc length.

    The arc length of each of ``segments`` equal parameter segments is integrated by
    5-point Gauss-Legendre (``cum``). Its inverse, the parameter at arc length ``s``, is
    found once per segment at ``nodes`` Chebyshev points by Newton iteration to full
    precision (``tau_newton``) and interpolated by a polynomial of degree ``nodes - 1``
    in the segment (``tau_at``): tau(s) is analytic where the curve's speed is > 0, so
    the interpolation error is at rounding level (tests/test_curves.py: < 1e-13 rad
    against Newton at random points on each curve). Evaluating it costs one bisection
    and one Horner sum per step instead of 1-2 Newton iterations of the quadrature.
    """

    def __init__(self, point, deriv, frame, segments=128, nodes=8):
        self.point = point
        self.deriv = deriv
        self.frame = frame
        self._length = _gauss_legendre_length(deriv)
        self.knots = [TWO_PI * i / segments for i in range(segments + 1)]
        cum = [0.0]
        for t0, t1 in zip(self.knots, self.knots[1:]):
            cum.append(cum[-1] + self._length(t0, t1))
        self.cum = cum
        self.perimeter = cum[-1]  # [m]
        self._inverse = [self._segment_inverse(i, nodes) for i in range(segments)]

    def speed(self, t):
        """|c'(t)| [m/rad]."""
        dx, dy = self.deriv(t)
        return math.hypot(dx, dy)

    def _segment(self, r):
        return min(max(bisect.bisect_right(self.cum, r) - 1, 0), len(self.knots) - 2)

    def tau_newton(self, s):
        """Curve parameter [rad] at arc length ``s`` [m] by Newton iteration on
        ``cum[i] + length(knot_i, t) = r`` in the segment ``i`` holding ``r``, iterated
        until the step is below 1e-15 rad (the reference for ``tau_at``)."""
        laps = math.floor(s / self.perimeter)
        r = s - laps * self.perimeter
        i = self._segment(r)
        t0, t1, c_i = self.knots[i], self.knots[i + 1], self.cum[i]
        t = min(max(t0 + (r - c_i) / max(self.speed(t0), 1e-300), t0), t1)
        for _ in range(50):
            step = (c_i + self._length(t0, t) - r) / self.speed(t)
            t -= step
            if abs(step) <= 1e-15:
                break
        return laps * TWO_PI + t

    def _segment_inverse(self, i, n):
        """(middle [m], 2/width [1/m], monomial coefficients) of the degree n-1 polynomial
        in u = (r - middle)*2/width that interpolates tau(r) at n Chebyshev points."""
        a, b = self.cum[i], self.cum[i + 1]
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        angles = [math.pi * (j + 0.5) / n for j in range(n)]
        values = [self.tau_newton(mid + half * math.cos(x)) for x in angles]
        cheb = [(2.0 if k else 1.0) / n * sum(v * math.cos(k * x) for v, x in zip(values, angles))
                for k in range(n)]
        return mid, 1.0 / half, tuple(_chebyshev_to_monomial(cheb))

    def tau_at(self, s):
        """Curve parameter [rad] at arc length ``s`` [m] (any s, the curve repeats)."""
        laps = math.floor(s / self.perimeter)
        r = s - laps * self.perimeter
        mid, scale, coeffs = self._inverse[self._segment(r)]
        u = (r - mid) * scale
        t = 0.0
        for c in reversed(coeffs):
            t = t * u + c
        return laps * TWO_PI + t

    def sample(self, s, v):
        """Desired point at arc length ``s`` [m] moving at speed ``v`` [m/s].

        Returns ``(x, y, phi, dx, dy, kappa)``: position [m], tangent angle in
        (-pi, pi] [rad], velocity [m/s], signed curvature
        ``(x'y'' - y'x'')/|c'|^3`` [1/m] from the analytic derivatives.
        """
        x, y, dx, dy, ddx, ddy = self.frame(self.tau_at(s))
        sp = math.hypot(dx, dy)
        kappa = (dx * ddy - dy * ddx) / (sp * sp * sp)
        return x, y, math.atan2(dy, dx), v * dx / sp, v * dy / sp, kappa


def _chebyshev_to_monomial(cheb):
    """Coefficients of sum_k cheb[k] T_k(u) in powers of u (lowest first)."""
    n = len(cheb)
    T = [[1.0], [0.0, 1.0]][:n]
    while len(T) < n:  # T_k = 2u T_{k-1} - T_{k-2}
        prev, prev2 = T[-1], T[-2] + [0.0, 0.0]
        T.append([2.0 * p - q for p, q in zip([0.0] + prev, prev2)])
    mono = [0.0] * n
    for c, poly in zip(cheb, T):
        for j, x in enumerate(poly):
            mono[j] += c * x
    return mono


def _gauss_legendre_length(deriv):
    """``length(t0, t1)``: arc length [m] of one segment by 5-point Gauss-Legendre.

    Unrolled, with the nodes in ``_GL`` order and the sum taken left to right, so
    it returns the same floats as ``half * sum(w * |c'(mid + half*x)| for x, w in _GL)``.
    """
    (x0, w0), (x1, w1), (x2, w2), (x3, w3), (x4, w4) = _GL
    hypot = math.hypot

    def length(t0, t1):
        mid, half = 0.5 * (t0 + t1), 0.5 * (t1 - t0)
        a = hypot(*deriv(mid + half * x0))
        b = hypot(*deriv(mid + half * x1))
        c = hypot(*deriv(mid + half * x2))
        d = hypot(*deriv(mid + half * x3))
        e = hypot(*deriv(mid + half * x4))
        return half * (w0 * a + w1 * b + w2 * c + w3 * d + w4 * e)

    return length


def unwrap(previous, angle):
    """The angle equal to ``angle`` modulo 2 pi closest to ``previous`` [rad]."""
    return previous + math.remainder(angle - previous, TWO_PI)

"""Reference curves (37)-(42) and the arc-length sampling of section 4.

The desired point moves along the curve at speed ``v_refd(t) = V_amp*|sin(omega_v t)|``
(section 6), so its arc length is ``s(t)``, integrated in closed form, and the curve
parameter is found by inverting the arc length (Gauss-Legendre table + Newton).
"""

import bisect
import math

TWO_PI = 2.0 * math.pi
# A Newton step this small [rad] leaves an error of order |c''/(2c')| step**2 < 1e-13 rad
# on these curves, so tau_at accepts it without one more arc-length evaluation.
NEWTON_SMALL_STEP = 1e-7
# 5-point Gauss-Legendre nodes and weights on [-1, 1]
_GL = (
    (0.0, 0.5688888888888889),
    (-0.5384693101056831, 0.4786286704993665),
    (0.5384693101056831, 0.4786286704993665),
    (-0.9061798459386640, 0.2369268850561891),
    (0.9061798459386640, 0.2369268850561891),
)


def circle(a):
    """(37)-(38): returns ``(point, derivative)`` functions of the parameter tau [rad]."""
    return (lambda t: (a * math.cos(t), a * math.sin(t)),
            lambda t: (-a * math.sin(t), a * math.cos(t)))


def ellipse(a, b):
    """(39)-(40)."""
    return (lambda t: (a * math.cos(t), b * math.sin(t)),
            lambda t: (-a * math.sin(t), b * math.cos(t)))


def lemniscate(a):
    """(41)-(42), Bernoulli's lemniscate with k = sqrt(2)*a: (x^2+y^2)^2 = k^2 (x^2-y^2)."""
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

    return point, deriv


def arc_length_closed_form(t, V_amp, omega_v):
    """s(t) = integral_0^t V_amp |sin(omega_v tau)| dtau [m], exact for t >= 0."""
    n = math.floor(omega_v * t / math.pi)
    return V_amp / omega_v * (2.0 * n + 1.0 - math.cos(omega_v * t - n * math.pi))


class ArcLengthCurve:
    """A closed curve parameterised by arc length."""

    def __init__(self, point, deriv, segments=512):
        self.point = point
        self.deriv = deriv
        self._length = _gauss_legendre_length(deriv)
        self.knots = [TWO_PI * i / segments for i in range(segments + 1)]
        cum = [0.0]
        for t0, t1 in zip(self.knots, self.knots[1:]):
            cum.append(cum[-1] + self._length(t0, t1))
        self.cum = cum
        self.perimeter = cum[-1]  # [m]
        self._last = None  # (laps, segment, parameter, r) of the previous tau_at: warm start

    def speed(self, t):
        """|c'(t)| [m/rad]."""
        dx, dy = self.deriv(t)
        return math.hypot(dx, dy)

    def tau_at(self, s):
        """Curve parameter [rad] at arc length ``s`` [m] (any s, the curve repeats).

        Newton on ``cum[i] + length(knot_i, t) = r`` inside the segment ``i`` that
        holds ``r``. The desired point moves monotonically, so when ``r`` is in the
        segment of the previous call, the linear first guess is taken from the
        previous point instead of the segment's start (about 1.5 Gauss-Legendre
        evaluations per call instead of 2.4). The result differs from the cold
        start only inside Newton's tolerance (|f| <= 1e-12 m).
        """
        laps = math.floor(s / self.perimeter)
        r = s - laps * self.perimeter
        cum, knots = self.cum, self.knots
        i = min(max(bisect.bisect_right(cum, r) - 1, 0), len(knots) - 2)
        t0 = knots[i]
        last = self._last
        if last is not None and last[0] == laps and last[1] == i:
            t, r0 = last[2], last[3]  # linear guess from the previous point
        else:
            t, r0 = t0, cum[i]  # linear guess from the segment's start
        t = t + (r - r0) / max(self.speed(t), 1e-300)
        t = min(max(t, t0), knots[i + 1])
        length, speed, c_i = self._length, self.speed, cum[i]
        for _ in range(8):
            f = c_i + length(t0, t) - r  # [m]
            if abs(f) <= 1e-12:
                break
            step = f / speed(t)
            t -= step
            if abs(step) <= NEWTON_SMALL_STEP:
                break  # quadratic convergence: the error left is ~step**2, far below 1e-12 m
        self._last = (laps, i, t, r)
        return laps * TWO_PI + t

    def sample(self, s, v):
        """Desired point at arc length ``s`` [m] moving at speed ``v`` [m/s].

        Returns ``(x, y, phi, dx, dy, kappa)``: position [m], tangent angle in
        (-pi, pi] [rad], velocity [m/s], signed curvature [1/m].
        """
        t = self.tau_at(s)
        x, y = self.point(t)
        dx, dy = self.deriv(t)
        sp = math.hypot(dx, dy)
        d = 1e-5
        ax, ay = self.deriv(t + d)
        bx, by = self.deriv(t - d)
        ddx, ddy = (ax - bx) / (2 * d), (ay - by) / (2 * d)
        kappa = (dx * ddy - dy * ddx) / sp ** 3
        return x, y, math.atan2(dy, dx), v * dx / sp, v * dy / sp, kappa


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

"""Reference curves (37)-(42) and the arc-length sampling of section 4.

The desired point moves along the curve at speed ``v_refd(t) = V_amp*|sin(omega_v t)|``
(section 6), so its arc length is ``s(t)``, integrated in closed form, and the curve
parameter is found by inverting the arc length (Gauss-Legendre table + Newton).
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
        self.knots = [TWO_PI * i / segments for i in range(segments + 1)]
        cum = [0.0]
        for t0, t1 in zip(self.knots, self.knots[1:]):
            cum.append(cum[-1] + self._length(t0, t1))
        self.cum = cum
        self.perimeter = cum[-1]  # [m]
        self._tau = 0.0

    def speed(self, t):
        """|c'(t)| [m/rad]."""
        dx, dy = self.deriv(t)
        return math.hypot(dx, dy)

    def _length(self, t0, t1):
        mid, half = 0.5 * (t0 + t1), 0.5 * (t1 - t0)
        return half * sum(w * self.speed(mid + half * x) for x, w in _GL)

    def tau_at(self, s):
        """Curve parameter [rad] at arc length ``s`` [m] (any s, the curve repeats)."""
        laps = math.floor(s / self.perimeter)
        r = s - laps * self.perimeter
        i = min(max(bisect.bisect_right(self.cum, r) - 1, 0), len(self.knots) - 2)
        t0 = self.knots[i]
        t = t0 + (r - self.cum[i]) / max(self.speed(t0), 1e-300)
        t = min(max(t, t0), self.knots[i + 1])
        for _ in range(8):
            f = self.cum[i] + self._length(t0, t) - r  # [m]
            if abs(f) <= 1e-12:
                break
            t -= f / self.speed(t)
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


def unwrap(previous, angle):
    """The angle equal to ``angle`` modulo 2 pi closest to ``previous`` [rad]."""
    return previous + math.remainder(angle - previous, TWO_PI)

"""Reference curves (37)-(42) and the arc-length sampling of section 4.

The desired point moves along the curve at speed ``v_refd(t) = V_amp*|sin(omega_v t)|``
(section 6), so its arc length is ``s(t)``, integrated in closed form, and the curve
parameter is found by inverting the arc length (Gauss-Legendre table, Newton at
Chebyshev points, a polynomial per segment).
"""

import bisect
import math

from .arith import hypot, sum_lr

TWO_PI = 2.0 * math.pi
# 5-point Gauss-Legendre nodes and weights on [-1, 1]
_GL = (
    (0.0, 0.5688888888888889),
    (-0.5384693101056831, 0.4786286704993665),
    (0.5384693101056831, 0.4786286704993665),
    (-0.9061798459386640, 0.2369268850561891),
    (0.9061798459386640, 0.2369268850561891),
)


def _shape(name, args, point, deriv, frame):
    """``(point, deriv, frame)``, each tagged with ``shape = (name, args, role)``: the data
    that rebuilds it (``SHAPES[name](*args)``), so an FMU state names a curve by its
    parameters and never carries code (agv_laws.fmi_state)."""
    for role, f in (("point", point), ("deriv", deriv), ("frame", frame)):
        f.shape = (name, args, role)
    return point, deriv, frame


def circle(a):
    """(37)-(38): ``(point, deriv, frame)`` functions of the parameter tau [rad]; ``frame``
    returns point, first and second derivative at once (one sin/cos)."""
    def frame(t):
        s, c = math.sin(t), math.cos(t)
        return a * c, a * s, -a * s, a * c, -a * c, -a * s

    return _shape("circle", (a,), lambda t: (a * math.cos(t), a * math.sin(t)),
                  lambda t: (-a * math.sin(t), a * math.cos(t)), frame)


def ellipse(a, b):
    """(39)-(40)."""
    def frame(t):
        s, c = math.sin(t), math.cos(t)
        return a * c, b * s, -a * s, b * c, -a * c, -b * s

    return _shape("ellipse", (a, b), lambda t: (a * math.cos(t), b * math.sin(t)),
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

    return _shape("lemniscate", (a,), point, deriv, frame)


SHAPES = {"circle": circle, "ellipse": ellipse, "lemniscate": lemniscate}  # by name, for FMU state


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
    the interpolation error is at rounding level (tests/laws/test_curves.py: < 1e-13 rad
    against Newton at random points on each curve). Evaluating it costs one bisection
    and one Horner sum per step instead of 1-2 Newton iterations of the quadrature.
    """

    def __init__(self, point, deriv, frame, segments=128, nodes=8):
        self.point = point
        self.deriv = deriv
        self.frame = frame
        self.segments = segments
        self.nodes = nodes
        self._length = _gauss_legendre_length(deriv)
        self.knots = [TWO_PI * i / segments for i in range(segments + 1)]
        cum = [0.0]
        for t0, t1 in zip(self.knots, self.knots[1:]):
            cum.append(cum[-1] + self._length(t0, t1))
        self.cum = cum
        self.perimeter = cum[-1]  # [m]
        self._inverse = [self._segment_inverse(i, nodes) for i in range(segments)]
        self._forward = [self._segment_forward(i, nodes) for i in range(segments)]
        self._per_rad = segments / TWO_PI  # segments per radian of the parameter

    def speed(self, t):
        """|c'(t)| [m/rad]."""
        dx, dy = self.deriv(t)
        return hypot(dx, dy)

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
        cheb = [(2.0 if k else 1.0) / n * sum_lr(v * math.cos(k * x) for v, x in zip(values, angles))
                for k in range(n)]
        return mid, 1.0 / half, tuple(_chebyshev_to_monomial(cheb))

    def _segment_forward(self, i, n):
        """(middle [rad], 2/width [1/rad], monomial coefficients) of the degree n-1 polynomial
        in u = (t - middle)*2/width that interpolates the arc length s(t) - cum[i] of segment
        ``i`` at n Chebyshev points (Gauss-Legendre on [knot_i, t], a sub-interval of the
        segment, so as accurate as ``cum``)."""
        a, b = self.knots[i], self.knots[i + 1]
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        angles = [math.pi * (j + 0.5) / n for j in range(n)]
        values = [self._length(a, mid + half * math.cos(x)) for x in angles]
        cheb = [(2.0 if k else 1.0) / n * sum_lr(v * math.cos(k * x) for v, x in zip(values, angles))
                for k in range(n)]
        return mid, 1.0 / half, tuple(_chebyshev_to_monomial(cheb))

    def arc_length(self, t):
        """Arc length [m] from parameter 0 to ``t`` [rad], any real t (continuous over laps:
        ``arc_length(t + 2 pi) = arc_length(t) + perimeter``); the inverse of ``tau_at``.

        s(t) is analytic, so a degree-7 polynomial per segment (``_segment_forward``) is
        exact to rounding (tests/laws/test_curves.py: against Newton's ``tau_at`` and Simpson)."""
        laps = math.floor(t / TWO_PI)
        r = t - laps * TWO_PI
        i = min(int(r * self._per_rad), len(self._forward) - 1)
        mid, scale, coeffs = self._forward[i]
        u = (r - mid) * scale
        if len(coeffs) == 8:  # the default: Horner unrolled (the same operations as the loop)
            c0, c1, c2, c3, c4, c5, c6, c7 = coeffs
            s = ((((((c7 * u + c6) * u + c5) * u + c4) * u + c3) * u + c2) * u + c1) * u + c0
        else:
            s = 0.0
            for c in reversed(coeffs):
                s = s * u + c
        return laps * self.perimeter + self.cum[i] + s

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
        sp = hypot(dx, dy)
        kappa = (dx * ddy - dy * ddx) / (sp * sp * sp)
        return x, y, math.atan2(dy, dx), v * dx / sp, v * dy / sp, kappa


# Closest point of a curve to a point h (the guidance error of the planner)
#
# The closest point c(tau*) of a smooth curve to h is a zero of
#     f(tau) = c'(tau) . (c(tau) - h)          (half the derivative of |c - h|^2)
# with  f'(tau) = |c'|^2 + c''(tau) . (c(tau) - h) > 0  (a minimum; f' <= 0 where h lies
# on or beyond the centre of curvature, where the local minimum disappears).
FOOT_TOL = 1e-8  # [rad] a Newton step this small ends the iteration (see foot_newton)
FOOT_MAX_STEP = 0.05  # [rad] largest Newton step of the local search
FOOT_MAX_ITER = 50
GLOBAL_SAMPLES = 1024  # parameter samples of the global search
TIE = 1e-12  # [m] distances closer than this are a tie in the global search
TIE_TAU = 1e-9  # [rad] parameter distances closer than this are a tie too


def signed_distance(fr, hx, hy):
    """``n . (c - h)`` [m] with ``fr = frame(tau)`` and n the left unit normal of the
    direction of travel (increasing tau): positive when the curve lies to the left of h,
    looking along the direction of travel (the sign of the trackers' e_lat)."""
    x, y, dx, dy = fr[0], fr[1], fr[2], fr[3]
    return (dx * (y - hy) - dy * (x - hx)) / hypot(dx, dy)


def foot_newton(frame, hx, hy, tau, *, tol=FOOT_TOL, max_step=FOOT_MAX_STEP,
                max_iter=FOOT_MAX_ITER):
    """Local minimum of |c(tau) - h| near ``tau`` by Newton's method on f (above).

    Each step is -f/f', clamped to ``max_step`` [rad] so the search stays on the branch it
    started on. The iteration ends after a step of at most ``tol``: Newton converges
    quadratically, so the parameter is then within about |f''/(2 f')| tol^2 (~1e-16 rad
    for tol = 1e-8 on these curves away from the centres of curvature) of the zero. Returns
    ``(tau, fr)`` with ``fr = frame(tau_k)`` at the last evaluated iterate tau_k (tau is
    tau_k plus that last step), or None if f' <= 0 at an iterate (no local minimum there)
    or ``max_iter`` steps do not converge. The signed distance taken from ``fr`` is the
    one at tau within O(step^2): its derivative n'.(c - h) vanishes at the zero of f.
    """
    for _ in range(max_iter):
        fr = frame(tau)
        x, y, dx, dy, ddx, ddy = fr
        rx, ry = x - hx, y - hy
        df = dx * dx + dy * dy + ddx * rx + ddy * ry
        if not df > 0.0:
            return None
        step = (dx * rx + dy * ry) / df
        if step > max_step:
            step = max_step
        elif step < -max_step:
            step = -max_step
        tau -= step
        if -tol <= step <= tol:
            return tau, fr
    return None


def _foot_bracketed(frame, hx, hy, lo, hi, tau, *, tol=1e-14, max_iter=200):
    """Zero of f in [lo, hi] (f(lo) <= 0 <= f(hi)) from ``tau``: Newton where its step
    stays inside the shrinking bracket and f' > 0, bisection otherwise (never fails)."""
    for _ in range(max_iter):
        x, y, dx, dy, ddx, ddy = frame(tau)
        rx, ry = x - hx, y - hy
        f = dx * rx + dy * ry
        if f < 0.0:
            lo = tau
        elif f > 0.0:
            hi = tau
        else:
            return tau
        df = dx * dx + dy * dy + ddx * rx + ddy * ry
        new = tau - f / df if df > 0.0 else 0.5 * (lo + hi)
        if not lo < new < hi:
            new = 0.5 * (lo + hi)
        if abs(new - tau) <= tol or hi - lo <= tol:
            return new
        tau = new
    return tau


def closest_global(frame, hx, hy, prefer=0.0, samples=GLOBAL_SAMPLES):
    """Parameter of the closest point of the closed curve (period 2 pi) to ``h``.

    ``samples`` equally spaced parameters; every discrete local minimum of |c - h| is
    refined to the zero of f between its neighbours (``_foot_bracketed``), and the
    nearest refined point wins. Ties (distances within ``TIE``) go to the candidate
    closest in parameter to ``prefer`` (modulo 2 pi, within ``TIE_TAU``), then to the
    smallest parameter in [0, 2 pi): deterministic (``_before``). Returned as the value equal
    modulo 2 pi nearest ``prefer``
    (so a caller tracking an unwrapped parameter stays continuous over laps).
    """
    step = TWO_PI / samples
    d2 = []
    for j in range(samples):
        x, y = frame(j * step)[:2]
        d2.append((x - hx) ** 2 + (y - hy) ** 2)
    best = None
    for j in range(samples):
        here = d2[j]
        if not (here <= d2[j - 1] and here < d2[(j + 1) % samples]):
            continue
        lo, hi, t0 = (j - 1) * step, (j + 1) * step, j * step
        f_lo = _f(frame, hx, hy, lo)
        f_hi = _f(frame, hx, hy, hi)
        t = _foot_bracketed(frame, hx, hy, lo, hi, t0) if f_lo <= 0.0 <= f_hi else t0
        t = t % TWO_PI
        x, y = frame(t)[:2]
        key = (hypot(x - hx, y - hy), abs(math.remainder(t - prefer, TWO_PI)), t)
        if best is None or _before(key, best):
            best = key
    if best is None:  # every sample equally far (h at a circle's centre, say)
        best = (0.0, 0.0, prefer % TWO_PI)
    return unwrap(prefer, best[2])


def _before(key, best):
    """Order of the global search's candidates ``(distance, parameter distance from
    prefer, parameter)``: nearer wins; within ``TIE`` the parameter nearer ``prefer``
    wins; within ``TIE_TAU`` of that too, the smaller parameter."""
    if key[0] < best[0] - TIE:
        return True
    if key[0] > best[0] + TIE:
        return False
    if key[1] < best[1] - TIE_TAU:
        return True
    if key[1] > best[1] + TIE_TAU:
        return False
    return key[2] < best[2]


def _f(frame, hx, hy, t):
    x, y, dx, dy = frame(t)[:4]
    return dx * (x - hx) + dy * (y - hy)


class PathProjection:
    """Closest point of a closed curve to a moving point, followed from step to step.

    The first ``update`` finds it globally (``closest_global``); later ones track it
    locally from the previous parameter (``foot_newton``, started from the quadratic
    extrapolation of the last three parameters, ``start``: in a closed-loop run at 1 ms
    it is within 1e-8 rad of the new foot 99 % of the time, so one Newton step, one
    curve evaluation, usually ends the search), so a point passing the lemniscate's
    self-crossing stays on the branch it follows. Where the local minimum disappears
    (f' <= 0: the point crossed the centre of curvature) the global search starts again
    near the previous parameter. ``tau`` is unwrapped: continuous over laps.
    """

    def __init__(self, frame, samples=GLOBAL_SAMPLES):
        self.frame = frame
        self.samples = samples
        self.tau = None  # [rad] parameter of the closest point, unwrapped
        self._d1 = 0.0  # [rad] last change of tau (extrapolation)
        self._d2 = 0.0  # [rad] the change before it
        self.global_searches = 0

    def start(self):
        """The local search's first parameter [rad]: tau + d1 + (d1 - d2), the quadratic
        extrapolation from the last two changes d1, d2 (what ``update`` computes inline)."""
        d1 = self._d1
        return self.tau + (d1 + (d1 - self._d2))

    def update(self, hx, hy, prefer=0.0):
        """Closest point to ``(hx, hy)`` [m]; returns ``(tau, e)``: its parameter [rad] and
        the signed distance ``signed_distance`` [m]. ``prefer`` [rad] resolves ties and laps
        of a global search (the planner passes the desired point's parameter)."""
        tau = self.tau
        if tau is not None:
            # foot_newton and signed_distance, inlined (the same expressions, so the same
            # floats; tests/laws/test_curves.py): this runs every step of the planner
            frame = self.frame
            d1 = self._d1
            new = tau + (d1 + (d1 - self._d2))
            for _ in range(FOOT_MAX_ITER):
                x, y, dx, dy, ddx, ddy = frame(new)
                rx, ry = x - hx, y - hy
                df = dx * dx + dy * dy + ddx * rx + ddy * ry
                if not df > 0.0:
                    break
                step = (dx * rx + dy * ry) / df
                if step > FOOT_MAX_STEP:
                    step = FOOT_MAX_STEP
                elif step < -FOOT_MAX_STEP:
                    step = -FOOT_MAX_STEP
                new -= step
                if -FOOT_TOL <= step <= FOOT_TOL:
                    self._d2 = d1
                    self._d1 = new - tau
                    self.tau = new
                    return new, (dx * (y - hy) - dy * (x - hx)) / hypot(dx, dy)
            prefer = tau
        self.global_searches += 1
        new = closest_global(self.frame, hx, hy, prefer, self.samples)
        self._d1 = self._d2 = 0.0
        self.tau = new
        return new, signed_distance(self.frame(new), hx, hy)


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
    it returns the same floats as ``half * sum_lr(w * |c'(mid + half*x)| for x, w in _GL)``.
    """
    (x0, w0), (x1, w1), (x2, w2), (x3, w3), (x4, w4) = _GL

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

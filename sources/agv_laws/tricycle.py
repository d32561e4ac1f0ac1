"""The tricycle form of the Lyapunov controller, (27)-(32), and the steering loop that
realises its steering angle on the hybrid AGV.

Plant-side reading of (27)-(29). The plant's body kinematics (7) are

    x_b' = V_h cos(gamma) cos(phi_b),  y_b' = V_h cos(gamma) sin(phi_b),
    phi_b' = (V_h / L_b) sin(gamma),   gamma = phi_h - phi_b  (9),

with (x_b, y_b, phi_b) the passive rear axle and V_h the drive unit's speed (8). The
point a ahead of the rear axle, p = (x_b + a cos phi_b, y_b + a sin phi_b), moves with

    p' = (x_b' - a phi_b' sin phi_b,  y_b' + a phi_b' cos phi_b)
       = J(phi_b) [u1, u2],  u1 = V_h cos(gamma),  u2 = V_h sin(gamma) = L_b phi_b',
    J = [[cos phi_b, -(a/L_b) sin phi_b], [sin phi_b, (a/L_b) cos phi_b]],

which is (27)-(29) with the paper's (x_h, y_h, phi_h) standing for the rear axle and its
u for V_h: u1 is the rear-axle speed, u2 = L_b times the body's yaw rate. The
controlled point of this tracker is therefore the body's p (not the drive unit's).
det J = a/L_b, so J is invertible for a != 0:

    J^-1 = [[cos phi_b, sin phi_b], [-(L_b/a) sin phi_b, (L_b/a) cos phi_b]].

(30): [u1, u2] = J^-1 (hd' + K he), he = hd - p, K = k*I: with these, p' = hd' + K he
and V = he.he/2 (34) decays as in (36) once the plant realises (u1, u2).

(31), ``speed_form``: from u1 = u cos(gamma), u2 = u sin(gamma), u1^2 + u2^2 = u^2, so
u = sqrt(u1^2 + u2^2) (form 1, the default: the one for which J J^-1 cancels in (36));
the paper prints sqrt((u1^2 + u2^2)/2) (form 2), which drives the body at 1/sqrt(2) of
the speed (30) asks for.

(32) read as gamma = atan2(u2, u1): the plain atan(u2/u1) is undefined at rest
(u1 = u2 = 0, as at t = 0 where v_refd = 0) and gives the wrong half-plane for u1 < 0.
The plant's gamma is not wrapped (it counts turns of the drive unit against the body,
the winding the limit (9) is about), so the reference is the direction atan2(u2, u1)
reached by the shortest rotation from the present gamma,
gamma + remainder(atan2(u2, u1) - gamma, 2 pi) (no full turn where atan2 jumps from
+pi to -pi), saturated to [gamma_min, gamma_max]; at rest (u1 = u2 = 0, no direction)
the present gamma is held (then saturated).

The steering loop (not in the paper). The paper gives no loop from gamma_ref to the drive
unit. In this plant gamma is a state reached through the drive unit's yaw rate:
gamma' = phi_h' - phi_b' = phi_h' - (V_h/L_b) sin(gamma). Through the existing interface
(u, w into the inverse kinematics (14), PI wheel-speed loops unchanged) the smallest loop
is a feed-forward of the body's yaw rate plus a proportional correction:

    w = (u / L_b) sin(gamma) + K_gamma (gamma_ref - gamma),

which, with V_h = u and phi_h' = w, gives gamma' = K_gamma (gamma_ref - gamma): a
first-order lag of time constant 1/K_gamma. The gain sits between the two loops it
couples: the PI yaw loop has the time constant 2 I_h R_h/(Kp L_h^2) = 1.5 ms at
Kp = 100 (bandwidth ~680 1/s; the committed PI gains have Kp ~100), the outer loop the
rate K = 1.5 1/s. K_gamma = 30 1/s (params.TRI_K_GAMMA) is their geometric mean
sqrt(1.5 * 680) = 32, rounded: about 20 times faster than the outer loop, so (30)'s
(u1, u2) are realised almost at once as (36) assumes, and about 20 times slower than
the yaw loop, so that loop (2.5 degrees) and the sampling delay of ~1.5 ms (the plant's
gamma of the previous step, w held over the step: 2.6 degrees) lag the loop by only
~5 degrees at its crossover K_gamma: an estimated phase margin of ~85 degrees.

Near rest the direction of (u1, u2) is set by the small tracking error (J^-1 amplifies
its lateral part by L_b/a), so gamma_ref can swing far for a step where the reference
speed passes through zero; the loop then commands a short yaw-rate spike
(K_gamma times the swing). Holding gamma_ref below some commanded speed would remove it;
not done here (no such threshold is in the paper).
"""

import math
from typing import NamedTuple

from . import params
from .arith import hypot

TWO_PI = 2.0 * math.pi
SPEED_FORMS = {1: "sqrt(u1^2 + u2^2), consistent with (29)", 2: "sqrt((u1^2 + u2^2)/2), as printed in (31)"}


def body_point(x_b, y_b, phi_b, a):
    """The controlled point a [m] ahead of the rear axle on the body's axis [m]."""
    return x_b + a * math.cos(phi_b), y_b + a * math.sin(phi_b)


def jacobian(phi_b, a, L_b):
    """(29): J with p' = J [u1, u2], as ((J11, J12), (J21, J22))."""
    c, s, r = math.cos(phi_b), math.sin(phi_b), a / L_b
    return (c, -r * s), (s, r * c)


def jacobian_inverse(phi_b, a, L_b):
    """J^-1 of (29): ((cos, sin), (-(L_b/a) sin, (L_b/a) cos))."""
    c, s, q = math.cos(phi_b), math.sin(phi_b), L_b / a
    return (c, s), (-q * s, q * c)


class TricycleInputs(NamedTuple):
    """The inputs of the tricycle tracker by name: the planner's desired point, heading and
    velocity (x_d, y_d [m], phi_d [rad], dx_d, dy_d [m/s]), the body's rear-axle pose (x_b,
    y_b [m], phi_b [rad]) and the steering angle gamma [rad]. The laws read these
    attributes of any object (the FMU passes itself)."""

    x_d: float
    y_d: float
    phi_d: float
    dx_d: float
    dy_d: float
    x_b: float
    y_b: float
    phi_b: float
    gamma: float


class TricycleGains(NamedTuple):
    """The tricycle tracker's parameters by name: K [1/s], a, L_b [m], the steering limits
    gamma_min, gamma_max [rad], K_gamma [1/s] and the form of (31), speed_form (1 or 2)."""

    K: float
    a: float
    L_b: float
    gamma_min: float
    gamma_max: float
    K_gamma: float
    speed_form: int


def tricycle_lpc(s, K, a, L_b):
    """(30): ``[u1, u2] = J^-1 (hd' + K he)`` for the body's controlled point of the
    :class:`TricycleInputs` ``s`` [m/s, m/s]."""
    px, py = body_point(s.x_b, s.y_b, s.phi_b, a)
    vx = s.dx_d + K * (s.x_d - px)
    vy = s.dy_d + K * (s.y_d - py)
    c, sn = math.cos(s.phi_b), math.sin(s.phi_b)
    return c * vx + sn * vy, (-sn * vx + c * vy) * L_b / a


def drive_speed(u1, u2, speed_form=1):
    """(31): the drive unit's speed command u [m/s]; form 1 sqrt(u1^2 + u2^2), form 2 the
    printed sqrt((u1^2 + u2^2)/2)."""
    q = u1 * u1 + u2 * u2
    return math.sqrt(q) if speed_form == 1 else math.sqrt(0.5 * q)


def steering_reference(u1, u2, gamma, gamma_min=-math.inf, gamma_max=math.inf):
    """(32) as atan2, unwrapped to the present ``gamma`` and saturated [rad] (module
    docstring); at rest (u1 = u2 = 0) the present gamma is held. A limit of ``+-NO_LIMIT``
    is none (:func:`params.as_limit`)."""
    if u1 == 0.0 and u2 == 0.0:
        g = gamma
    else:
        g = gamma + math.remainder(math.atan2(u2, u1) - gamma, TWO_PI)
    gamma_min, gamma_max = params.as_limit(gamma_min), params.as_limit(gamma_max)
    if g > gamma_max:
        return gamma_max
    if g < gamma_min:
        return gamma_min
    return g


def steering_rate(u, gamma, gamma_ref, L_b, K_gamma):
    """The steering loop: yaw-rate command w [rad/s] of the drive unit,
    ``(u/L_b) sin(gamma) + K_gamma (gamma_ref - gamma)``."""
    return u / L_b * math.sin(gamma) + K_gamma * (gamma_ref - gamma)


def tricycle_step(s, g):
    """One step of LpcTricycleTracker.fmu for the :class:`TricycleInputs` ``s`` and the
    :class:`TricycleGains` ``g``: (30)-(32), the steering loop and the errors of the body's
    controlled point (same meaning as the other trackers' outputs), with cos/sin of phi_b
    taken once and otherwise the expressions of the readable functions above in the same
    order (the same floats; tests/laws/test_tricycle.py).

    Returns ``(u, w, e, e_x, e_y, e_lat, V, gamma_ref, u1, u2)``.
    """
    cos, sin = math.cos, math.sin
    K, a, L_b, gamma = g.K, g.a, g.L_b, s.gamma
    phi_b = s.phi_b
    c, sn = cos(phi_b), sin(phi_b)
    ex = s.x_d - (s.x_b + a * c)
    ey = s.y_d - (s.y_b + a * sn)
    vx = s.dx_d + K * ex
    vy = s.dy_d + K * ey
    u1 = c * vx + sn * vy
    u2 = (-sn * vx + c * vy) * L_b / a
    q = u1 * u1 + u2 * u2
    u = math.sqrt(q) if g.speed_form == 1 else math.sqrt(0.5 * q)
    if u1 == 0.0 and u2 == 0.0:
        ref = gamma
    else:
        ref = gamma + math.remainder(math.atan2(u2, u1) - gamma, TWO_PI)
    hi, lo = params.as_limit(g.gamma_max), params.as_limit(g.gamma_min)  # +-NO_LIMIT = none, as +-inf
    if ref > hi:
        ref = hi
    elif ref < lo:
        ref = lo
    w = u / L_b * sin(gamma) + g.K_gamma * (ref - gamma)
    phi_d = s.phi_d
    e_lat = -sin(phi_d) * ex + cos(phi_d) * ey
    return u, w, hypot(ex, ey), ex, ey, e_lat, 0.5 * (ex * ex + ey * ey), ref, u1, u2

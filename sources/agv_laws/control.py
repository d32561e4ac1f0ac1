"""Control laws: PI wheel-speed control (15)-(17), inverse kinematics (14),
Lyapunov tracker (22)-(26), (34), and the PID tracker (43) as read in docs/model.md."""

import math
from typing import NamedTuple

from . import params
from .arith import hypot


class PiController:
    """Discrete PI on the wheel-speed error, (15)-(17).

    ``I += e*h`` then ``M = Kp*e + Ki*I``; with a finite ``M_max`` below ``NO_LIMIT`` the
    torque is clamped and the integrator is held while saturated (conditional integration).
    """

    def __init__(self, Kp, Ki, M_max=math.inf):
        self.Kp = Kp  # [N m s/m]
        self.Ki = Ki  # [N m/m]
        self.M_max = params.as_limit(M_max)  # [N m]; NO_LIMIT = none, as inf
        self.integral = 0.0  # [m]

    def step(self, v_ref, v, h):
        """Torque [N m] for the step of length ``h`` [s] after reading ``v_ref, v`` [m/s]."""
        err = v_ref - v
        integral = self.integral + err * h
        M = self.Kp * err + self.Ki * integral
        if M > self.M_max:
            M = self.M_max
            if err < 0.0:
                self.integral = integral
        elif M < -self.M_max:
            M = -self.M_max
            if err > 0.0:
                self.integral = integral
        else:
            self.integral = integral
        return M


def inverse_kinematics(u, w, L_h):
    """(14): wheel-speed references [m/s] from ``u`` [m/s] and ``w`` [rad/s]."""
    half = 0.5 * L_h * w
    return u - half, u + half


def tracking_errors(x_d, y_d, phi_d, hx, hy):
    """Errors of the controlled point ``(hx, hy)`` against the desired point.

    Returns ``(e, e_x, e_y, e_lat, V)``: Euclidean error [m], its components
    [m], the signed lateral error in the desired frame [m], and the Lyapunov
    function V = he.he/2 (34) [m^2].
    """
    ex = x_d - hx
    ey = y_d - hy
    e_lat = -math.sin(phi_d) * ex + math.cos(phi_d) * ey
    return hypot(ex, ey), ex, ey, e_lat, 0.5 * (ex * ex + ey * ey)


def controlled_point(x_h, y_h, phi_h, a):
    """(22): point ``a`` [m] ahead of the drive-unit pivot."""
    return x_h + a * math.cos(phi_h), y_h + a * math.sin(phi_h)


class TrackerInputs(NamedTuple):
    """The inputs of a tracker by name: the desired point, heading and velocity of the
    planner (x_d, y_d [m], phi_d [rad], dx_d, dy_d [m/s]) and the drive unit's pose (x_h,
    y_h [m], phi_h [rad]). The laws read these attributes of any object (the tracker FMU
    passes itself)."""

    x_d: float
    y_d: float
    phi_d: float
    dx_d: float
    dy_d: float
    x_h: float
    y_h: float
    phi_h: float


def lpc(s, K, a):
    """Lyapunov control law (26): ``[u, w] = J^-1 (hd_dot + K he)`` for the
    :class:`TrackerInputs` ``s``, gain ``K`` [1/s] and offset ``a`` [m].

    With ``J = [[cos phi, -a sin phi], [sin phi, a cos phi]]``, ``J^-1 =
    [[cos phi, sin phi], [-sin phi / a, cos phi / a]]``. Returns u [m/s], w [rad/s].
    """
    hx, hy = controlled_point(s.x_h, s.y_h, s.phi_h, a)
    vx = s.dx_d + K * (s.x_d - hx)
    vy = s.dy_d + K * (s.y_d - hy)
    c, sn = math.cos(s.phi_h), math.sin(s.phi_h)
    return c * vx + sn * vy, (-sn * vx + c * vy) / a


def lpc_step(s, K, a):
    """One step of the LPC tracker FMU for the :class:`TrackerInputs` ``s``: ``lpc`` and
    ``tracking_errors`` of the controlled point (22) with cos/sin of the heading taken once
    (the same expressions, so the same floats; tests/laws/test_control_laws.py). Returns
    ``(u, w, e, e_x, e_y, e_lat, V)``."""
    cos, sin = math.cos, math.sin
    phi_h = s.phi_h
    c, sn = cos(phi_h), sin(phi_h)
    ex = s.x_d - (s.x_h + a * c)
    ey = s.y_d - (s.y_h + a * sn)
    vx = s.dx_d + K * ex
    vy = s.dy_d + K * ey
    phi_d = s.phi_d
    e_lat = -sin(phi_d) * ex + cos(phi_d) * ey
    return (c * vx + sn * vy, (-sn * vx + c * vy) / a, hypot(ex, ey), ex, ey, e_lat,
            0.5 * (ex * ex + ey * ey))


class PidTracker:
    """PID (43) on a signed error ``e`` [m] (the tracker's lateral error ``e_lat`` or the
    planner's guidance error ``e_gui``, as the FMU's ``error_signal`` selects); output ``w``
    [rad/s], ``u = v_refd``."""

    def __init__(self, Kp, Ki, Kd):
        self.Kp, self.Ki, self.Kd = Kp, Ki, Kd
        self.integral = 0.0  # [m s]
        self.previous = None  # [m]

    def step(self, e, h):
        """Yaw-rate command for the error ``e`` [m] read this step, over the step ``h`` [s];
        derivative by backward difference."""
        self.integral += e * h
        deriv = 0.0 if self.previous is None else (e - self.previous) / h
        self.previous = e
        return self.Kp * e + self.Ki * self.integral + self.Kd * deriv

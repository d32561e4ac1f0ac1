"""The standard geometric path trackers, for the drive unit as a unicycle.

- **Pure pursuit**, as in R. C. Coulter, "Implementation of the Pure Pursuit Path Tracking
  Algorithm", CMU-RI-TR-92-01, 1992: the goal point ``(x_la, y_la)`` (the planner's
  look-ahead point, ``L_ahead`` along the path beyond the closest point) is expressed in the
  vehicle frame at the drive-unit axle, ``(x_v, y_v)``; the arc through it tangent to the
  heading has the curvature ``gamma = 2 y_v / l^2``, ``l^2 = x_v^2 + y_v^2`` (Coulter's
  ``2x/l^2`` with his x the lateral offset); the yaw-rate command is ``w = u gamma`` at the
  speed ``u = v_refd``. Coulter takes l as the look-ahead distance; here l is the actual
  distance to the goal point, which makes the arc pass exactly through it.
- **Stanley**, as in S. Thrun et al., "Stanley: The Robot that Won the DARPA Grand
  Challenge", J. Field Robotics 23(9), 2006, eq. (9), with the softening constant of
  G. M. Hoffmann et al., "Autonomous Automobile Trajectory Tracking for Off-Road Driving",
  ACC 2007: ``delta = psi + atan(k e / (k_soft + u))``, ``psi`` the heading of the path at
  the closest point minus the vehicle's, ``e`` the signed cross-track error of the front
  axle (positive when the path lies to the left), ``delta`` clipped to ``+-delta_max``. The
  "front axle" is the controlled point ``a`` ahead of the drive unit (22), whose velocity
  direction relative to the heading is ``atan(a w / u)``: the drive unit moves that point
  like a bicycle of wheelbase ``a`` steered by delta, so ``w = u tan(delta) / a``.

Both return the LPC's outputs too (``e, e_x, e_y, e_lat, V`` of the controlled point against
the desired point, as :func:`agv_laws.control.lpc_step`), so the tracking error is
comparable across trackers.
"""

import math

from .arith import hypot


def point_errors(x_d, y_d, phi_d, x_h, y_h, *, c, s, a):
    """``(e, e_x, e_y, e_lat, V)`` of the point ``a`` ahead of ``(x_h, y_h)`` along
    ``(c, s)`` = (cos, sin) of the heading, as :func:`agv_laws.control.lpc_step` computes them
    (the desired point ``x_d, y_d, phi_d``; the heading and offset by keyword)."""
    ex = x_d - (x_h + a * c)
    ey = y_d - (y_h + a * s)
    e_lat = -math.sin(phi_d) * ex + math.cos(phi_d) * ey
    return hypot(ex, ey), ex, ey, e_lat, 0.5 * (ex * ex + ey * ey)


def pure_pursuit(x_la, y_la, x_h, y_h, phi_h, v):
    """Pure pursuit (Coulter 1992): ``(u, w, gamma)`` [m/s, rad/s, 1/m] steering the drive
    unit at ``(x_h, y_h, phi_h)`` towards the goal point ``(x_la, y_la)`` at speed ``v``.
    A goal point on the axle (l = 0) gives gamma = 0."""
    c, s = math.cos(phi_h), math.sin(phi_h)
    dx, dy = x_la - x_h, y_la - y_h
    xv = c * dx + s * dy  # ahead
    yv = -s * dx + c * dy  # to the left
    l2 = xv * xv + yv * yv
    gamma = 2.0 * yv / l2 if l2 > 0.0 else 0.0
    return v, v * gamma, gamma


def stanley(e_gui, phi_gui, phi_h, v, *, k, k_soft, delta_max, a):
    """Stanley (Thrun et al. 2006, Hoffmann et al. 2007): ``(u, w, delta)`` [m/s, rad/s,
    rad] from the front point's cross-track error ``e_gui`` [m] and the path's tangent
    ``phi_gui`` [rad] at its closest point, the heading ``phi_h`` and speed ``v``; the gains
    ``k`` [1/s], ``k_soft`` [m/s], the limit ``delta_max`` [rad] and the front point's
    offset ``a`` [m] by keyword."""
    psi = math.remainder(phi_gui - phi_h, 2.0 * math.pi)
    delta = psi + math.atan(k * e_gui / (k_soft + v))
    if delta > delta_max:
        delta = delta_max
    elif delta < -delta_max:
        delta = -delta_max
    return v, v * math.tan(delta) / a, delta

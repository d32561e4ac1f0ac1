"""The guidance error: how far the vehicle's sensed point is from the path itself.

The quantity of the paper's Table 3 and Figures 10-12 in AGV practice (README, "Model
choices"): the sensed point is the controlled point (22) of a pose,
``h = (x + a cos phi, y + a sin phi)``; ``e_gui = n(tau*).(c(tau*) - h)`` is its signed
distance from the curve at the closest point tau* (n the left unit normal of the direction
of travel: positive when the path lies to the left of h), and ``s_gui`` the arc length of
tau*, continuous over laps; ``phi_gui`` the path's tangent angle there (atan2, in
(-pi, pi]) and ``(x_la, y_la)`` the look-ahead point, the path point ``ahead`` [m] of arc
length beyond tau* (the goal point of pure pursuit; Coulter 1992). The closest point is found
globally at the first reading and
then followed locally (:class:`agv_laws.curves.PathProjection`), so at the lemniscate's
self-crossing it stays on the branch being followed.
"""

import math

from agv_laws.curves import PathProjection


class GuidanceSensor:
    """Reads ``(e_gui, s_gui)`` [m] of a pose on an :class:`agv_laws.curves.ArcLengthCurve`.

    ``a`` [m] is the offset of the sensed point ahead of the pose. A reading whose pose
    equals the previous one (a vehicle at rest, or inputs never set again) reuses the
    previous closest point, which depends on the pose only.
    """

    def __init__(self, path, a, ahead=0.0):
        self.path = path
        self.a = a
        self.ahead = ahead  # [m] look-ahead distance along the path
        self.projection = PathProjection(path.frame)
        self._pose = None  # the pose of the last search
        self._reading = (0.0,) * 5  # its (e_gui, s_gui, phi_gui, x_la, y_la)

    def read(self, x, y, phi, s_ref):
        """``(e_gui, s_gui, phi_gui, x_la, y_la)`` [m, m, rad, m, m] of the pose
        ``(x, y, phi)`` [m, m, rad]; ``s_ref`` [m] is the desired point's arc length, which a
        global search (the first reading) prefers on ties and laps."""
        pose = (x, y, phi)
        if pose != self._pose:
            self._pose = pose
            a = self.a
            hx, hy = x + a * math.cos(phi), y + a * math.sin(phi)  # (22)
            proj = self.projection
            prefer = 0.0 if proj.tau is not None else self.path.tau_at(s_ref)
            tau, e_gui = proj.update(hx, hy, prefer)
            s_gui = self.path.arc_length(tau)
            _, _, dx, dy, _, _ = self.path.frame(tau)
            path = self.path  # the look-ahead point: sample()'s x, y without its tangent
            x_la, y_la, _, _, _, _ = path.frame(path.tau_at(s_gui + self.ahead))
            self._reading = (e_gui, s_gui, math.atan2(dy, dx), x_la, y_la)
        return self._reading

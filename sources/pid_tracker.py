"""PidTracker.fmu: conventional PID trajectory tracker (43), the paper's comparison arm.

Reading of (43) built here (``shared/spec/MODEL.md``): the error is the signed
lateral (cross-track) error ``e_lat`` of the controlled point ``h`` (22),
measured in the frame of the desired point; the PID output is the yaw-rate
command ``w``; the longitudinal command is the reference speed, ``u = v_refd``.

    w(t_i) = Kp*e_lat(t_i) + Ki*sum_j e_lat(t_j)*h + Kd*(e_lat(t_i) - e_lat(t_(i-1)))/h

(rectangle integration, backward-difference derivative, derivative 0 on the
first step). The interface is exactly the LpcTracker's, so the master swaps one
for the other without rewiring; the outputs e, e_x, e_y, e_lat, V are the same
error measures of the controlled point.
"""

import math

from pythonfmu import Fmi2Slave

from agv_laws import params as P
from agv_laws.control import PidTracker as PidLaw
from agv_laws.control import controlled_point, tracking_errors
from agv_laws.fmi_adapter import PARAMETER, Var, register
from agv_laws.tracker_interface import TRACKER_SIGNALS


INTERFACE = (
    Var("Kp", PARAMETER, "rad/(s.m)", "proportional gain of (43) on e_lat"),
    Var("Ki", PARAMETER, "rad/(s2.m)", "integral gain of (43)"),
    Var("Kd", PARAMETER, "rad/m", "derivative gain of (43)"),
    Var("a", PARAMETER, "m", "offset of the controlled point, (22)"),
) + TRACKER_SIGNALS


class PidTracker(Fmi2Slave):
    author = "agv-cosim"
    description = "PID trajectory tracker (43) on the lateral error of the controlled point"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.Kp = P.PID_KP  # Table 2, lemniscate row
        self.Ki = P.PID_KI
        self.Kd = P.PID_KD
        self.a = P.LPC_A
        for v in TRACKER_SIGNALS:
            setattr(self, v.name, 0.0)
        self._pid = None
        register(self, INTERFACE)

    def exit_initialization_mode(self):
        for name in ("Kp", "Ki", "Kd"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"{name} must be a finite gain, got {value!r}")
        if not (math.isfinite(self.a) and self.a >= 0.0):
            raise ValueError(f"a must be finite and >= 0 m (offset of the controlled point), got {self.a!r}")
        self._pid = PidLaw(self.Kp, self.Ki, self.Kd)

    def do_step(self, current_time, step_size):
        hx, hy = controlled_point(self.x_h, self.y_h, self.phi_h, self.a)
        self.e, self.e_x, self.e_y, self.e_lat, self.V = tracking_errors(
            self.x_d, self.y_d, self.phi_d, hx, hy)
        self.w = self._pid.step(self.e_lat, step_size)
        self.u = self.v_refd
        return True

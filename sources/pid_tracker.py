"""PidTracker.fmu: conventional PID trajectory tracker (43), the paper's comparison arm.

Reading of (43) built here: the PID output is the yaw-rate command ``w``; the
longitudinal command is the reference speed, ``u = v_refd``. The error signal is
chosen by the Integer parameter ``error_signal``:

1. (default) the signed lateral (cross-track) error ``e_lat`` of the controlled
   point ``h`` (22) against the desired point hd(t), measured in the frame of the
   desired point (positive when hd lies to the left of the direction of travel);
2. the guidance error input ``e_gui``: the signed distance of the controlled point
   from the path itself (found on the curve by TrajectoryPlanner.fmu, same sign),
   what AGV practice calls the guidance error.

    w(t_i) = Kp*e(t_i) + Ki*sum_j e(t_j)*h + Kd*(e(t_i) - e(t_(i-1)))/h

(rectangle integration, backward-difference derivative, derivative 0 on the
first step). The interface is the LpcTracker's with ``error_signal`` and ``e_gui``
appended, so the master swaps one for the other without rewiring; the outputs e,
e_x, e_y, e_lat, V are the same error measures of the controlled point against
hd(t) whichever signal drives the PID.
"""


from pythonfmu import Fmi2Slave

from agv_laws import params
from agv_laws.control import PidTracker as PidLaw
from agv_laws.control import controlled_point, tracking_errors
from agv_laws.fmi_adapter import (INPUT, OUTPUT, PARAMETER, Var, fast_get_real, fast_set_real,
                                  fmi2_slave, tuple_outputs)
from agv_laws.tracker_interface import TRACKER_SIGNALS

ERROR_SIGNALS = {1: "e_lat, the lateral error to hd(t)", 2: "e_gui, the guidance error input"}

INTERFACE = (
    Var("Kp", PARAMETER, "rad/(s.m)", "proportional gain of (43) on the error signal", params.PID_KP,
        finite=True),  # Table 2, lemniscate row
    Var("Ki", PARAMETER, "rad/(s2.m)", "integral gain of (43)", params.PID_KI, finite=True),
    Var("Kd", PARAMETER, "rad/m", "derivative gain of (43)", params.PID_KD, finite=True),
    Var("a", PARAMETER, "m", "offset of the controlled point, (22)", params.LPC_A, ge=0.0),
) + TRACKER_SIGNALS + (
    # appended: the value references above are unchanged
    Var("error_signal", PARAMETER, "1", "error of (43): 1 e_lat (lateral error to hd(t)), "
        "2 e_gui (guidance error input)", 1, ge=min(ERROR_SIGNALS), le=max(ERROR_SIGNALS)),
    Var("e_gui", INPUT, "m", "guidance error: signed distance of the controlled point from the "
        "path (TrajectoryPlanner.e_gui)"),
)

OUTPUTS = tuple(v.name for v in TRACKER_SIGNALS if v.kind == OUTPUT)  # u, w, then the errors


@tuple_outputs(OUTPUTS)  # outputs: one tuple per step (agv_laws.fmi_adapter)
@fmi2_slave(INTERFACE)  # start values, checks, RANGES from the rows; whole FMU state
class PidTracker(Fmi2Slave):
    author = "agv-cosim"
    description = "PID trajectory tracker (43) on the lateral or guidance error of the controlled point"
    get_real = fast_get_real  # per-call cost: see agv_laws.fmi_adapter
    set_real = fast_set_real
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._pid = None
        self._guidance = False  # error_signal == 2

    def exit_initialization_mode(self):
        self._pid = PidLaw(self.Kp, self.Ki, self.Kd)
        self._guidance = self.error_signal == 2

    def do_step(self, current_time, step_size):
        hx, hy = controlled_point(self.x_h, self.y_h, self.phi_h, self.a)
        errors = tracking_errors(self.x_d, self.y_d, self.phi_d, hx, hy)  # e, e_x, e_y, e_lat, V
        w = self._pid.step(self.e_gui if self._guidance else errors[3], step_size)
        self._y = (self.v_refd, w) + errors  # in OUTPUTS order
        return True

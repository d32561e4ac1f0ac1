"""PiSpeedController.fmu: discrete PI wheel-speed controller (15)-(17)."""


from pythonfmu import Fmi2Slave

from agv_laws import params
from agv_laws.control import PiController
from agv_laws.fmi_adapter import INPUT, OUTPUT, PARAMETER, Var, fast_get_real, fast_set_real, fmi2_slave

INTERFACE = (
    Var("Kp", PARAMETER, "N.m.s/m", "proportional gain K_Vp, (16)", params.PI_KP, finite=True),
    Var("Ki", PARAMETER, "N.m/m", "integral gain K_VI, (16)", params.PI_KI, finite=True),
    Var("M_max", PARAMETER, "N.m", "torque limit with anti-windup, 1.7976931348623157e+308 "
        "(the largest double) or +inf = none", params.PI_M_MAX, gt=0.0, finite=False),
    Var("v_ref", INPUT, "m/s", "wheel speed reference"),
    Var("v", INPUT, "m/s", "measured wheel speed (previous plant step, (15))"),
    Var("M", OUTPUT, "N.m", "wheel torque"),
)


@fmi2_slave(INTERFACE)  # start values, checks, RANGES from the rows; whole FMU state
class PiSpeedController(Fmi2Slave):
    author = "agv-cosim"
    description = "PI wheel-speed controller, eqs (15)-(17)"
    get_real = fast_get_real  # per-call cost: see agv_laws.fmi_adapter
    set_real = fast_set_real
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._pi = None

    def exit_initialization_mode(self):
        self._pi = PiController(self.Kp, self.Ki, self.M_max)

    def do_step(self, current_time, step_size):
        self.M = self._pi.step(self.v_ref, self.v, step_size)
        return True

"""InverseKinematics.fmu: wheel-speed references (14)."""


from pythonfmu import Fmi2Slave

from agv_laws import params
from agv_laws.control import inverse_kinematics
from agv_laws.fmi_adapter import INPUT, OUTPUT, PARAMETER, Var, fast_get_real, fast_set_real, fmi2_slave

INTERFACE = (
    Var("L_h", PARAMETER, "m", "drive-unit track, Table 1", params.L_H, gt=0.0),
    Var("u", INPUT, "m/s", "longitudinal speed command"),
    Var("w", INPUT, "rad/s", "yaw-rate command"),
    Var("v_L_ref", OUTPUT, "m/s", "left wheel speed reference u - w L_h/2, (14)"),
    Var("v_R_ref", OUTPUT, "m/s", "right wheel speed reference u + w L_h/2, (14)"),
)


@fmi2_slave(INTERFACE)  # start values, checks, RANGES from the rows; whole FMU state
class InverseKinematics(Fmi2Slave):
    author = "agv-cosim"
    description = "Inverse kinematics of the differential drive unit, eq (14)"
    get_real = fast_get_real  # per-call cost: see agv_laws.fmi_adapter
    set_real = fast_set_real

    def do_step(self, current_time, step_size):
        self.v_L_ref, self.v_R_ref = inverse_kinematics(self.u, self.w, self.L_h)
        return True

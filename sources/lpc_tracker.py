"""LpcTracker.fmu: Lyapunov trajectory tracker (22)-(26) with the Lyapunov function (34)."""


from pythonfmu import Fmi2Slave

from agv_laws import params
from agv_laws.control import lpc_step
from agv_laws.fmi_adapter import OUTPUT, PARAMETER, Var, fast_get_real, fast_set_real, fmi2_slave, tuple_outputs
from agv_laws.tracker_interface import TRACKER_SIGNALS

INTERFACE = (
    Var("K", PARAMETER, "1/s", "gain k of K = k*I, (26)", params.LPC_K, gt=0.0),
    Var("a", PARAMETER, "m", "offset of the controlled point, (22)", params.LPC_A, gt=0.0),
) + TRACKER_SIGNALS


OUTPUTS = tuple(v.name for v in TRACKER_SIGNALS if v.kind == OUTPUT)  # lpc_step's order


@tuple_outputs(OUTPUTS)  # outputs: one tuple per step (agv_laws.fmi_adapter)
@fmi2_slave(INTERFACE)  # start values, checks, RANGES from the rows; whole FMU state
class LpcTracker(Fmi2Slave):
    author = "agv-cosim"
    description = "Lyapunov trajectory tracking controller, eqs (22)-(26), (34)"
    get_real = fast_get_real  # per-call cost: see agv_laws.fmi_adapter
    set_real = fast_set_real

    def do_step(self, current_time, step_size):
        # (26) for u, w and the errors of the controlled point (22), (34): agv_laws.control
        self._y = lpc_step(self, self.K, self.a)  # its inputs by name (TrackerInputs)
        return True

"""PurePursuitTracker.fmu: pure pursuit (R. C. Coulter, CMU-RI-TR-92-01, 1992) on the drive
unit, towards the planner's look-ahead point (agv_laws.geometric.pure_pursuit).

Inputs beyond the LPC's: ``x_la, y_la``, the planner's look-ahead point, wired by name. Its
look-ahead distance ``L_ahead`` is a parameter here so that it is tuned and set like any
tracker gain; the master links it to ``planner.L_ahead``, where the goal point is computed
(this FMU only declares it and checks it)."""

import math

from pythonfmu import Fmi2Slave

from agv_laws import params
from agv_laws.fmi_adapter import (INPUT, OUTPUT, PARAMETER, Var, fast_get_real, fast_set_real,
                                  fmi2_slave, tuple_outputs)
from agv_laws.geometric import point_errors, pure_pursuit
from agv_laws.tracker_interface import TRACKER_SIGNALS

INTERFACE = (
    Var("L_ahead", PARAMETER, "m", "look-ahead distance along the path (linked to planner.L_ahead)",
        params.L_AHEAD, gt=0.0),
    Var("a", PARAMETER, "m", "offset of the point whose errors are reported, (22)", params.LPC_A,
        ge=0.0),
) + TRACKER_SIGNALS + (
    Var("x_la", INPUT, "m", "x of the goal point (TrajectoryPlanner.x_la)"),
    Var("y_la", INPUT, "m", "y of the goal point (TrajectoryPlanner.y_la)"),
    Var("kappa", OUTPUT, "1/m", "curvature of the arc through the goal point"),
)

OUTPUTS = tuple(v.name for v in INTERFACE if v.kind == OUTPUT)  # u, w, e..V, kappa


@tuple_outputs(OUTPUTS)  # outputs: one tuple per step (agv_laws.fmi_adapter)
@fmi2_slave(INTERFACE)  # start values, checks, RANGES from the rows; whole FMU state
class PurePursuitTracker(Fmi2Slave):
    author = "agv-cosim"
    description = "Pure pursuit path tracker (Coulter 1992) on the planner's look-ahead point"
    get_real = fast_get_real  # per-call cost: see agv_laws.fmi_adapter
    set_real = fast_set_real

    def do_step(self, current_time, step_size):
        u, w, kappa = pure_pursuit(self.x_la, self.y_la, self.x_h, self.y_h, self.phi_h,
                                   self.v_refd)
        c, s = math.cos(self.phi_h), math.sin(self.phi_h)
        errors = point_errors(self.x_d, self.y_d, self.phi_d, self.x_h, self.y_h, c=c, s=s, a=self.a)
        self._y = (u, w) + errors + (kappa,)  # in OUTPUTS order
        return True

"""StanleyTracker.fmu: the Stanley steering law (Thrun et al., J. Field Robotics 2006;
softening constant of Hoffmann et al., ACC 2007) on the drive unit, whose controlled point
``a`` ahead is the "front axle" (agv_laws.geometric.stanley).

Inputs beyond the LPC's: ``e_gui`` (the planner's guidance error: the cross-track error of
that point, the planner's sensor offset being this tracker's ``a``) and ``phi_gui`` (the
path's tangent at the closest point), wired by name."""

import math

from pythonfmu import Fmi2Slave

from agv_laws import params
from agv_laws.fmi_adapter import (INPUT, OUTPUT, PARAMETER, Var, fast_get_real, fast_set_real,
                                  fmi2_slave, tuple_outputs)
from agv_laws.geometric import point_errors, stanley
from agv_laws.tracker_interface import TRACKER_SIGNALS

INTERFACE = (
    Var("k", PARAMETER, "1/s", "cross-track gain k of atan(k e / (k_soft + u))", params.STANLEY_K,
        ge=0.0),
    Var("k_soft", PARAMETER, "m/s", "softening speed (Hoffmann et al. 2007)", params.STANLEY_K_SOFT,
        gt=0.0),
    Var("delta_max", PARAMETER, "rad", "steering limit of delta", params.STANLEY_DELTA_MAX,
        gt=0.0, lt=math.pi / 2),
    Var("a", PARAMETER, "m", "offset of the front point (the controlled point), (22)", params.LPC_A,
        gt=0.0),
) + TRACKER_SIGNALS + (
    Var("e_gui", INPUT, "m", "cross-track error of the front point (TrajectoryPlanner.e_gui)"),
    Var("phi_gui", INPUT, "rad", "path tangent at the closest point (TrajectoryPlanner.phi_gui)"),
    Var("delta", OUTPUT, "rad", "steering angle of the front point's velocity"),
)

OUTPUTS = tuple(v.name for v in INTERFACE if v.kind == OUTPUT)  # u, w, e..V, delta


@tuple_outputs(OUTPUTS)  # outputs: one tuple per step (agv_laws.fmi_adapter)
@fmi2_slave(INTERFACE)  # start values, checks, RANGES from the rows; whole FMU state
class StanleyTracker(Fmi2Slave):
    author = "agv-cosim"
    description = "Stanley path tracker (Thrun et al. 2006, Hoffmann et al. 2007)"
    get_real = fast_get_real  # per-call cost: see agv_laws.fmi_adapter
    set_real = fast_set_real

    def do_step(self, current_time, step_size):
        u, w, delta = stanley(self.e_gui, self.phi_gui, self.phi_h, self.v_refd, k=self.k,
                              k_soft=self.k_soft, delta_max=self.delta_max, a=self.a)
        c, s = math.cos(self.phi_h), math.sin(self.phi_h)
        errors = point_errors(self.x_d, self.y_d, self.phi_d, self.x_h, self.y_h, c=c, s=s, a=self.a)
        self._y = (u, w) + errors + (delta,)  # in OUTPUTS order
        return True

"""LpcTricycleTracker.fmu: the tricycle form of the Lyapunov tracker, (27)-(32), with the
steering loop that realises its steering angle through the drive unit's yaw rate.

The controlled point is the body's: a ahead of the rear axle (x_b, y_b, phi_b). (30)
gives the rear-axle speed u1 and u2 = L_b phi_b'; (31) the drive unit's speed u
(``speed_form`` 1 consistent, 2 as printed); (32) the steering reference gamma_ref
(atan2, unwrapped to the present gamma, saturated to [gamma_min, gamma_max], held at
rest); the steering loop the yaw-rate command w = (u/L_b) sin(gamma) + K_gamma
(gamma_ref - gamma). u and w go to the inverse kinematics (14) like the other trackers'.
Readings, the derivation and the gain: agv_laws.tricycle.

Inputs: the planner's desired point (as every tracker) and the plant's body pose and
steering angle of the previous step. Outputs: u, w and the error measures e, e_x, e_y,
e_lat, V of the other trackers, for this tracker's own controlled point, then
gamma_ref, u1, u2.
"""

import math

from pythonfmu import Fmi2Slave

from agv_laws import params
from agv_laws.fmi_adapter import (INPUT, OUTPUT, PARAMETER, Var, fast_get_real, fast_set_real,
                                  fmi2_slave, tuple_outputs)
from agv_laws.tracker_interface import TRACKER_SIGNALS
from agv_laws.tricycle import SPEED_FORMS, tricycle_step

DESIRED = tuple(v for v in TRACKER_SIGNALS
                if v.kind == INPUT and v.name in ("x_d", "y_d", "phi_d", "dx_d", "dy_d", "v_refd"))
ERRORS = tuple(v for v in TRACKER_SIGNALS if v.kind == OUTPUT)  # u, w, e, e_x, e_y, e_lat, V

INTERFACE = (
    Var("K", PARAMETER, "1/s", "gain k of K = k*I, (30)", params.LPC_K, gt=0.0),
    Var("a", PARAMETER, "m", "offset of the controlled point ahead of the rear axle, (27)-(29)",
        params.LPC_A, gt=0.0),  # J of (29) is singular at a = 0
    Var("L_b", PARAMETER, "m", "drive-unit pivot to rear axle, (29); link to plant.L_b", params.L_B,
        gt=0.0),
    Var("gamma_min", PARAMETER, "rad", "lower steering limit (9) for gamma_ref, "
        "-1.7976931348623157e+308 (the largest double) or -inf = none; "
        "link to plant.gamma_min", params.GAMMA_MIN),
    Var("gamma_max", PARAMETER, "rad", "upper steering limit (9) for gamma_ref, "
        "1.7976931348623157e+308 or +inf = none; "
        "link to plant.gamma_max", params.GAMMA_MAX),
    Var("K_gamma", PARAMETER, "1/s", "gain of the steering loop gamma_ref -> w, not in paper",
        params.TRI_K_GAMMA, gt=0.0),
    Var("speed_form", PARAMETER, "1", "(31): 1 sqrt(u1^2+u2^2) (consistent), 2 sqrt((u1^2+u2^2)/2) "
        "(as printed)", params.TRI_SPEED_FORM, ge=min(SPEED_FORMS), le=max(SPEED_FORMS)),
) + DESIRED + (
    Var("x_b", INPUT, "m", "body rear-axle x"),
    Var("y_b", INPUT, "m", "body rear-axle y"),
    Var("phi_b", INPUT, "rad", "body heading"),
    Var("gamma", INPUT, "rad", "steering angle phi_h - phi_b"),
) + ERRORS + (
    Var("gamma_ref", OUTPUT, "rad", "steering reference (32), saturated to the limits"),
    Var("u1", OUTPUT, "m/s", "rear-axle speed command of (30)"),
    Var("u2", OUTPUT, "m/s", "L_b times the body yaw-rate command of (30)"),
)

OUTPUTS = tuple(v.name for v in INTERFACE if v.kind == OUTPUT)  # tricycle_step's order


@tuple_outputs(OUTPUTS)  # outputs: one tuple per step (agv_laws.fmi_adapter)
@fmi2_slave(INTERFACE)  # start values, checks, RANGES from the rows; whole FMU state
class LpcTricycleTracker(Fmi2Slave):
    author = "agv-cosim"
    description = "Lyapunov trajectory tracker, tricycle form (27)-(32), with a steering loop"
    get_real = fast_get_real  # per-call cost: see agv_laws.fmi_adapter
    set_real = fast_set_real

    def exit_initialization_mode(self):
        """The check across parameters (each in its range: the rows, fmi2_slave)."""
        lo, hi = self.gamma_min, self.gamma_max
        if math.isnan(lo) or math.isnan(hi) or lo > hi:
            raise ValueError(f"gamma_min <= gamma_max required (rad, +-1.7976931348623157e+308 or "
                             f"+-inf = no limit), "
                             f"got {lo!r} > {hi!r}")

    def do_step(self, current_time, step_size):
        # (30)-(32), the steering loop and the errors of the body's point: agv_laws.tricycle
        self._y = tricycle_step(self, self)  # inputs and parameters by name (TricycleInputs,
        #                                      TricycleGains)
        return True

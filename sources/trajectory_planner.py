"""TrajectoryPlanner.fmu: circle (37)-(38), ellipse (39)-(40), lemniscate (41)-(42),
sampled at arc length s(t) = integral of v_refd = V_amp*|sin(omega_v t)| (section 4, 6),
and the guidance error of the vehicle: the distance of its sensed point from the path.

The guidance error (agv_laws.guidance.GuidanceSensor) is that of the pose given as
input: the drive unit for the LPC and PID trackers, the body's rear axle for the tricycle
form; the sign is that of the trackers' e_lat, and ``s - s_gui`` is the along-track lag of
the vehicle behind the desired point (output e_along, the along-track error). The outputs of a
step use the pose inputs read at
that step. Before the first step (t = 0) e_gui and s_gui are 0: no pose has been read yet.
"""

import math

from pythonfmu import Fmi2Slave

from agv_laws import params
from agv_laws.curves import (ArcLengthCurve, arc_length_closed_form, circle, ellipse,
                             lemniscate, unwrap)
from agv_laws.fmi_adapter import (INPUT, OUTPUT, PARAMETER, Var, fast_get_real, fast_set_real,
                                  fmi2_slave, tuple_outputs)
from agv_laws.guidance import GuidanceSensor

INTERFACE = (
    Var("curve", PARAMETER, "1", "1 circle, 2 ellipse, 3 lemniscate", 3, ge=min(params.CURVES),
        le=max(params.CURVES)),
    Var("a_cir", PARAMETER, "m", "circle radius, (37)-(38)", params.A_CIR,
        ge=params.MIN_SIZE),
    Var("a_eli", PARAMETER, "m", "ellipse semi-axis along x, (39)-(40)", params.A_ELI,
        ge=params.MIN_SIZE),
    Var("b_eli", PARAMETER, "m", "ellipse semi-axis along y, (39)-(40)", params.B_ELI,
        ge=params.MIN_SIZE),
    Var("a_lem", PARAMETER, "m", "lemniscate size, (41)-(42)", params.A_LEM,
        ge=params.MIN_SIZE),
    Var("V_amp", PARAMETER, "m/s", "amplitude of v_refd, section 6", params.V_AMP, ge=0.0),
    Var("omega_v", PARAMETER, "rad/s", "frequency of v_refd = V_amp*|sin(omega_v t)|, not in paper",
        params.OMEGA_V, ge=params.MIN_OMEGA_V),
    Var("x_d", OUTPUT, "m", "desired x"),
    Var("y_d", OUTPUT, "m", "desired y"),
    Var("phi_d", OUTPUT, "rad", "desired heading (tangent angle, continuous)"),
    Var("dx_d", OUTPUT, "m/s", "desired x velocity"),
    Var("dy_d", OUTPUT, "m/s", "desired y velocity"),
    Var("v_refd", OUTPUT, "m/s", "reference longitudinal speed"),
    Var("s", OUTPUT, "m", "arc length travelled by the desired point"),
    Var("kappa_d", OUTPUT, "1/m", "signed curvature at the desired point"),
    Var("w_d", OUTPUT, "rad/s", "desired yaw rate v_refd*kappa_d"),
    # guidance error (appended: the value references above are unchanged)
    Var("a", PARAMETER, "m", "offset of the sensed point ahead of the pose x_h, y_h, phi_h, (22)",
        params.LPC_A, ge=0.0),
    Var("x_h", INPUT, "m", "x of the pose carrying the sensed point"),
    Var("y_h", INPUT, "m", "y of the pose carrying the sensed point"),
    Var("phi_h", INPUT, "rad", "heading of the pose carrying the sensed point"),
    Var("e_gui", OUTPUT, "m", "guidance error: signed distance of the sensed point from the path "
        "(+ = path to the left)"),
    Var("s_gui", OUTPUT, "m", "arc length of the path point closest to the sensed point"),
    # for the geometric trackers (appended: the value references above are unchanged)
    Var("L_ahead", PARAMETER, "m", "look-ahead distance along the path beyond the closest point",
        params.L_AHEAD, ge=0.0),
    Var("phi_gui", OUTPUT, "rad", "tangent angle of the path at the closest point, in (-pi, pi]"),
    Var("x_la", OUTPUT, "m", "x of the look-ahead point (L_ahead beyond the closest point)"),
    Var("y_la", OUTPUT, "m", "y of the look-ahead point"),
    # the along-track error (appended: the value references above are unchanged)
    Var("e_along", OUTPUT, "m", "along-track error: the lag s - s_gui of the sensed point "
        "behind the desired point, measured along the path (+ = behind)"),
)


OUTPUTS = tuple(v.name for v in INTERFACE if v.kind == OUTPUT)


@tuple_outputs(OUTPUTS)  # outputs: one tuple per step (agv_laws.fmi_adapter)
@fmi2_slave(INTERFACE)  # start values, checks, RANGES from the rows; whole FMU state
class TrajectoryPlanner(Fmi2Slave):
    author = "agv-cosim"
    description = "Reference trajectory sampled at the arc length of v_refd"
    get_real = fast_get_real  # per-call cost: see agv_laws.fmi_adapter
    set_real = fast_set_real
    # outputs exit_initialization_mode computes from parameters (initial="calculated"): the
    # desired point at s = 0, which depends on the curve only (the speed outputs are 0 at
    # t = 0, the arc length is 0 and e_gui, s_gui are 0 before the first pose is read)
    INITIAL_OUTPUTS = {name: ("curve", "a_cir", "a_eli", "b_eli", "a_lem")
                       for name in ("x_d", "y_d", "phi_d", "kappa_d")}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._path = None
        self._sensor = None  # GuidanceSensor of the pose inputs
        self._t0 = 0.0

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t0 = start_time

    def exit_initialization_mode(self):
        shape = {1: lambda: circle(self.a_cir), 2: lambda: ellipse(self.a_eli, self.b_eli),
                 3: lambda: lemniscate(self.a_lem)}[self.curve]()
        self._path = ArcLengthCurve(*shape)
        self._sensor = GuidanceSensor(self._path, self.a, self.L_ahead)
        _, _, phi, _, _, _ = self._path.sample(0.0, 0.0)
        self.phi_d = phi
        # before the first step no pose has been read: the pose inputs still hold their start
        # values, not the vehicle's (a master sets them from the plant before the first
        # step), so e_gui and s_gui are 0 ("no reading") rather than the distance of an
        # arbitrary point; a consumer that reads the planner at t = 0 (Jacobi coupling) then
        # gets no error instead of a wrong one
        self._publish(0.0, arc_length_closed_form(0.0, self.V_amp, self.omega_v), (0.0,) * 5)

    def _publish(self, t, s, reading):
        """Set the outputs to their values at time ``t`` [s] since the start, ``s`` [m] the
        desired point's arc length then, and ``reading`` the guidance sensor's
        ``(e_gui, s_gui, phi_gui, x_la, y_la)`` (GuidanceSensor.read)."""
        e_gui, s_gui, phi_gui, x_la, y_la = reading
        v = self.V_amp * abs(math.sin(self.omega_v * t))
        x, y, phi, dx, dy, kappa = self._path.sample(s, v)
        # in OUTPUTS order: x_d, y_d, phi_d, dx_d, dy_d, v_refd, s, kappa_d, w_d, e_gui, s_gui,
        # phi_gui, x_la, y_la, e_along
        self._y = (x, y, unwrap(self.phi_d, phi), dx, dy, v, s, kappa, v * kappa, e_gui, s_gui,
                   phi_gui, x_la, y_la, s - s_gui)

    def do_step(self, current_time, step_size):
        t = current_time + step_size - self._t0
        s = arc_length_closed_form(t, self.V_amp, self.omega_v)
        self._publish(t, s, self._sensor.read(self.x_h, self.y_h, self.phi_h, s))
        return True

"""AgvPlant.fmu: hybrid tricycle-differential AGV, equations (1)-(11) and Algorithm 1."""


from pythonfmu import Fmi2Slave

from agv_laws import params
from agv_laws.fmi_adapter import (INPUT, OUTPUT, PARAMETER, Var, fast_get_real, fast_set_real,
                                  fmi2_slave, tuple_outputs)
from agv_laws.plant import (FREE, OUTPUT_NAMES, PlantParams, fast_plant, initial_state, me_derivatives,
                            me_event, me_indicators, output_values)

INTERFACE = (
    Var("L_h", PARAMETER, "m", "drive-unit track, Table 1", params.L_H, gt=0.0),
    Var("L_b", PARAMETER, "m", "drive-unit pivot to rear axle, Table 1", params.L_B, gt=0.0),
    Var("R_h", PARAMETER, "m", "drive-wheel radius, Table 1", params.R_H, gt=0.0),
    Var("R_b", PARAMETER, "m", "rear-wheel radius, Table 1 (unused by the equations)", params.R_B),
    Var("m", PARAMETER, "kg", "mass m_T, Table 1, (2)-(3)", params.M_T, gt=0.0),
    Var("I_h", PARAMETER, "kg.m2", "drive-unit yaw inertia, Table 1, (2)", params.I_H, gt=0.0),
    Var("C_roll", PARAMETER, "1", "rolling coefficient, Table 1, (3)", params.C_ROLL, ge=0.0),
    Var("C_aero", PARAMETER, "1", "drag coefficient, Table 1, (3)", params.C_AERO, ge=0.0),
    Var("F_sh", PARAMETER, "N.m", "Coulomb yaw friction, Table 1, (4)", params.F_SH, ge=0.0),
    Var("F_vh", PARAMETER, "N.m.s/rad", "viscous yaw friction, Table 1, (4)", params.F_VH, ge=0.0),
    Var("F_sw", PARAMETER, "N.m", "Coulomb wheel friction, Table 1, (1)", params.F_SW, ge=0.0),
    Var("F_vw", PARAMETER, "N.m.s/rad", "viscous wheel friction, Table 1, (1)", params.F_VW, ge=0.0),
    Var("rho_air", PARAMETER, "kg/m3", "air density in (3), not in paper", params.RHO_AIR, ge=0.0),
    Var("S_agv", PARAMETER, "m2", "frontal area in (3), not in paper", params.S_AGV, ge=0.0),
    Var("v_eps", PARAMETER, "m/s", "speed scale of the tanh sign regularisation", params.V_EPS, gt=0.0),
    Var("gamma_min", PARAMETER, "rad", "steering limit (9), -1.7976931348623157e+308 "
        "(minus the largest double) or -inf = none", params.GAMMA_MIN),
    Var("gamma_max", PARAMETER, "rad", "steering limit (9), 1.7976931348623157e+308 "
        "(the largest double) or +inf = none", params.GAMMA_MAX),
    Var("x0", PARAMETER, "m", "initial drive-unit x", 0.0, finite=True),
    Var("y0", PARAMETER, "m", "initial drive-unit y", 0.0, finite=True),
    Var("phi0", PARAMETER, "rad", "initial heading of drive unit and body", 0.0, finite=True),
    Var("dt_max", PARAMETER, "s", "largest internal RK4 step", params.DT_MAX, gt=0.0),
    Var("M_L", INPUT, "N.m", "left wheel torque"),
    Var("M_R", INPUT, "N.m", "right wheel torque"),
    Var("v_L", OUTPUT, "m/s", "left wheel speed R_h*theta_dot_L, (5)"),
    Var("v_R", OUTPUT, "m/s", "right wheel speed R_h*theta_dot_R, (5)"),
    Var("V_h", OUTPUT, "m/s", "longitudinal speed of the drive unit, (8)"),
    Var("x_h", OUTPUT, "m", "drive-unit x, (6)"),
    Var("y_h", OUTPUT, "m", "drive-unit y, (6)"),
    Var("phi_h", OUTPUT, "rad", "drive-unit heading, (6)"),
    Var("phi_h_dot", OUTPUT, "rad/s", "yaw rate, (6)"),
    Var("x_b", OUTPUT, "m", "body rear-axle x, (7)"),
    Var("y_b", OUTPUT, "m", "body rear-axle y, (7)"),
    Var("phi_b", OUTPUT, "rad", "body heading, (7)"),
    Var("gamma", OUTPUT, "rad", "steering angle phi_h - phi_b, (9)"),
    Var("a_lat", OUTPUT, "m/s2", "lateral acceleration V_h*phi_h_dot"),
    Var("res_10", OUTPUT, "m/s", "residual of constraint (10)"),
    Var("res_11", OUTPUT, "m/s", "residual of constraint (11)"),
    Var("hitch", OUTPUT, "m", "distance error of the hitch |p_h - p_b - L_b e_b|"),
    # appended: the value references above are unchanged
    Var("gamma_rate_max", PARAMETER, "rad/s", "steering-rate limit |d gamma/dt| = |phi_h_dot - "
        "phi_b_dot| of the drive unit relative to the body, a bound on its yaw rate in every "
        "RK4 stage and after every sub-step, >= 0; "
        "1.7976931348623157e+308 (the largest double) or +inf = none",
        params.GAMMA_RATE_MAX, ge=0.0, finite=False),
    Var("v_wheel_max", PARAMETER, "m/s", "wheel-speed limit |v_L|, |v_R| of the drive motors, "
        "applied to the motion in every RK4 stage and after every sub-step, >= 0; "
        "1.7976931348623157e+308 (the largest double) or +inf = none",
        params.V_WHEEL_MAX, ge=0.0, finite=False),
)


@tuple_outputs(OUTPUT_NAMES)  # outputs: one tuple per step (agv_laws.fmi_adapter)
@fmi2_slave(INTERFACE)  # start values, checks, RANGES from the rows; whole FMU state
class AgvPlant(Fmi2Slave):
    author = "agv-cosim"
    description = "Hybrid tricycle-differential AGV plant, eqs (1)-(11)"
    get_real = fast_get_real  # per-call cost: see agv_laws.fmi_adapter
    set_real = fast_set_real
    DERIVED_STATE = ("_fast",)  # fast_plant(_p): a generated function, rebuilt, never in a state
    # outputs exit_initialization_mode computes from parameters (initial="calculated"), with
    # the parameters each depends on (InitialUnknowns); the others keep their start values
    INITIAL_OUTPUTS = {
        "x_h": ("x0",), "y_h": ("y0",), "phi_h": ("phi0",),
        "x_b": ("x0", "phi0", "L_b"), "y_b": ("y0", "phi0", "L_b"), "phi_b": ("phi0",),
        "hitch": ("x0", "y0", "phi0", "L_b"),
    }

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = PlantParams()  # the rows' start values (tests/laws/test_plant.py)
        self._p = None
        self._fast = None  # fast_plant(self._p): the step's integrator
        self._x = None
        self._at_stop = FREE  # Model Exchange's discrete state (agv_laws.plant.me_event)
        self._y = output_values(defaults, initial_state(defaults, 0.0, 0.0, 0.0))

    def exit_initialization_mode(self):
        p = PlantParams(**{n: float(getattr(self, n)) for n in PlantParams.__dataclass_fields__})
        p.check()  # across parameters (each in its range: the rows, fmi2_slave)
        self._p = p
        self.rebuild_derived_state()
        self._x = initial_state(p, self.x0, self.y0, self.phi0)
        self._at_stop = FREE
        self._y = output_values(p, self._x)

    def rebuild_derived_state(self):
        """_fast, a function of _p (agv_laws.fmi_state: rebuilt on restore, not serialised)."""
        self._fast = fast_plant(self._p) if self._p is not None else None

    def do_step(self, current_time, step_size):
        self._x = self._fast(self._x, self.M_L, self.M_R, step_size, self.dt_max)
        self._y = output_values(self._p, self._x)
        return True

    # Model Exchange, in the FMI 3.0 AgvPlant only (agv_laws.fmi3.model_exchange declares it):
    # the state x is these outputs, in its order; its derivatives are agv_laws.plant's
    # (docs/fmi3.md, "Model Exchange"); the steering stop is the discrete state _at_stop
    # (FREE, AT_MAX, AT_MIN), set at events, part of the FMU state like every attribute
    CONTINUOUS_STATES = ("V_h", "phi_h_dot", "x_h", "y_h", "phi_h", "x_b", "y_b", "phi_b")
    EVENT_INDICATORS = (
        ("z_gamma_max", "1", "free: gamma_max - gamma [rad]; at gamma_max: how hard the free "
         "motion drives the hitch into the stop [rad/s2]; 1 without that stop"),
        ("z_gamma_min", "1", "free: gamma - gamma_min [rad]; at gamma_min: how hard the free "
         "motion drives the hitch into the stop [rad/s2]; 1 without that stop"),
    )

    def me_set_state(self, x):
        """Model Exchange: the continuous state ``x`` (CONTINUOUS_STATES) and its outputs."""
        self._x = list(x)
        self._y = output_values(self._p, self._x)

    def me_rates(self):
        """Model Exchange: d x / dt at the held torques in the mode _at_stop
        (agv_laws.plant.me_derivatives; the relaxation of limited speeds has the time
        constant dt_max)."""
        return me_derivatives(self._p, self._x, self.M_L, self.M_R, self.dt_max, self._at_stop)

    def me_indicators(self):
        """Model Exchange: the steering stop's two event indicators
        (agv_laws.plant.me_indicators)."""
        return me_indicators(self._p, self._x, self.M_L, self.M_R, self._at_stop)

    def me_event(self):
        """Model Exchange, in Event Mode (the initial event iteration, a state event, an
        input event): the mode _at_stop and the impact on the stop
        (agv_laws.plant.me_event); True if the continuous state changed."""
        x, self._at_stop, changed = me_event(self._p, self._x, self.M_L, self.M_R, self._at_stop)
        if changed:
            self.me_set_state(x)
        return changed

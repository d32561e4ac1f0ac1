"""PoseSensor.fmu: the measured pose, Gaussian noise sampled and held (agv_laws.sensor)."""

from pythonfmu import Fmi2Slave

from agv_laws import params
from agv_laws.fmi_adapter import INPUT, OUTPUT, PARAMETER, Var, fast_get_real, fast_set_real, fmi2_slave
from agv_laws.sensor import PoseSensor as Law
from agv_laws.sensor import SensorParams

INTERFACE = (
    Var("sigma_xy", PARAMETER, "m", "standard deviation of the position noise (each axis)",
        params.SENSOR_SIGMA_XY, ge=0.0),
    Var("sigma_phi", PARAMETER, "rad", "standard deviation of the heading noise",
        params.SENSOR_SIGMA_PHI, ge=0.0),
    Var("T_s", PARAMETER, "s", "measurement period, a whole multiple of the communication "
        "step; 0 = every step", params.SENSOR_T_S, ge=0.0),
    Var("seed", PARAMETER, "1", "seed of the noise stream (SplitMix64, agv_laws.noise), 0 to "
        "2147483647", params.SENSOR_SEED, ge=0, le=2 ** 31 - 1),
    Var("x", INPUT, "m", "true x of the measured pose"),
    Var("y", INPUT, "m", "true y of the measured pose"),
    Var("phi", INPUT, "rad", "true heading of the measured pose"),
    Var("x_m", OUTPUT, "m", "measured x (0 before the first step)"),
    Var("y_m", OUTPUT, "m", "measured y"),
    Var("phi_m", OUTPUT, "rad", "measured heading"),
    # appended: the value references above are unchanged
    Var("sigma_gm_xy", PARAMETER, "m", "stationary standard deviation of the correlated "
        "(first-order Gauss-Markov) position error, each axis; 0 = none",
        params.SENSOR_SIGMA_GM_XY, ge=0.0),
    Var("tau_xy", PARAMETER, "s", "correlation time of the position error, > 0", params.SENSOR_TAU_XY,
        gt=0.0),
    Var("sigma_gm_phi", PARAMETER, "rad", "stationary standard deviation of the correlated "
        "(first-order Gauss-Markov) heading error; 0 = none", params.SENSOR_SIGMA_GM_PHI, ge=0.0),
    Var("tau_phi", PARAMETER, "s", "correlation time of the heading error, > 0", params.SENSOR_TAU_PHI,
        gt=0.0),
)


@fmi2_slave(INTERFACE)  # start values, checks, RANGES from the rows; whole FMU state
class PoseSensor(Fmi2Slave):
    author = "agv-cosim"
    description = ("Pose sensor: additive Gaussian white and Gauss-Markov noise, sample and "
                   "hold (agv_laws.sensor)")
    get_real = fast_get_real  # per-call cost: see agv_laws.fmi_adapter
    set_real = fast_set_real

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._law = None

    def exit_initialization_mode(self):
        self._law = Law(SensorParams(**{name: kind(getattr(self, name)) for name, kind in
                                        SensorParams.__annotations__.items()}))

    def do_step(self, current_time, step_size):
        self.x_m, self.y_m, self.phi_m = self._law.step(self.x, self.y, self.phi, step_size)
        return True

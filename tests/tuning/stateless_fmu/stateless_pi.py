"""StatelessPi.fmu (tests only): a stock pythonfmu PI wheel-speed controller with the
PiSpeedController interface that declares no FMU-state support (built without
``--handle-state``: canGetAndSetFMUstate="false") and keeps its integral in a private
attribute, which pythonfmu's own fmi2GetFMUstate does not save (tests/tuning/test_sweep.py)."""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class StatelessPi(Fmi2Slave):
    author = "agv-cosim tests"
    description = "PI wheel-speed controller, private integral, no FMU-state support"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.Kp = 100.0
        self.Ki = 1000.0
        self.v_ref = 0.0
        self.v = 0.0
        self.M = 0.0
        self._integral = 0.0  # private: not a variable, not in pythonfmu's saved state
        for name in ("Kp", "Ki"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed))
        for name in ("v_ref", "v"):
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous))
        self.register_variable(Real("M", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        err = self.v_ref - self.v
        self._integral += err * step_size
        self.M = self.Kp * err + self.Ki * self._integral
        return True

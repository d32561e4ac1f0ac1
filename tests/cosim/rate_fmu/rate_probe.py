"""RateProbe.fmu: a test FMU that reports how the master steps it (tests/cosim/test_master.py).

Outputs after each doStep: ``t_end`` = current_time + step_size, ``h_seen`` = step_size,
``u_seen`` = the input ``u`` it read at that step, ``steps`` = number of doStep calls.
"""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class RateProbe(Fmi2Slave):
    author = "agv-cosim tests"
    description = "Reports current time, step size, input and step count of each doStep"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.t_end = self.h_seen = self.u_seen = self.steps = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input,
                                    variability=Fmi2Variability.continuous))
        for name in ("t_end", "h_seen", "u_seen", "steps"):
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        self.t_end = current_time + step_size
        self.h_seen = step_size
        self.u_seen = self.u
        self.steps += 1.0
        return True

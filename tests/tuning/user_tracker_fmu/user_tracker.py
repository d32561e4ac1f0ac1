"""UserTracker.fmu: a user's own tracker (plain pythonfmu, no project code), for
tests/tuning/test_your_tracker.py: the feedback law (26) at the controlled point ``a`` with its own
default gain ``K`` = 3 (the LPC's is 1.5), so its row differs from the LPC's."""

import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real

INPUTS = ("x_d", "y_d", "dx_d", "dy_d", "x_h", "y_h", "phi_h")


class UserTracker(Fmi2Slave):
    author = "a user"
    description = "Feedback-linearising tracker of a user's own (gain K, offset a)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.K, self.a = 3.0, 0.08
        for name in ("K", "a"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed))
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous))
        for name in ("u", "w", "e"):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        c, s = math.cos(self.phi_h), math.sin(self.phi_h)
        ex = self.x_d - (self.x_h + self.a * c)
        ey = self.y_d - (self.y_h + self.a * s)
        vx, vy = self.dx_d + self.K * ex, self.dy_d + self.K * ey
        self.u = c * vx + s * vy
        self.w = (-s * vx + c * vy) / self.a
        self.e = math.hypot(ex, ey)
        return True

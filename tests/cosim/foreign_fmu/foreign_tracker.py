"""ForeignTracker.fmu: a tracker written outside the project (plain pythonfmu, no agv_laws),
for tests/cosim/test_wiring.py.

Its law is (26) with a fixed offset of 8 cm and no parameter ``a`` (so nothing links to
it). Beyond the LPC's inputs it reads ``kappa_d`` and ``w_d`` (planner), ``x_b`` and
``gamma`` (plant) and ``look`` (nothing in Figure 2 has an output of that name), and echoes
each as ``seen_<name>`` after every step, so a test can see what the master fed it.
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real

INPUTS = ("x_d", "y_d", "phi_d", "dx_d", "dy_d", "v_refd", "x_h", "y_h", "phi_h",
          "kappa_d", "w_d", "x_b", "gamma", "look")
ECHOED = ("kappa_d", "w_d", "x_b", "gamma", "look")
OFFSET = 0.08  # [m] the controlled point, fixed (no parameter a)


class ForeignTracker(Fmi2Slave):
    author = "someone else"
    description = "Feedback-linearising tracker with extra inputs and no parameter a"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.K = 1.5
        self.register_variable(Real("K", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous))
        for name in ("u", "w", "e") + tuple(f"seen_{n}" for n in ECHOED):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        c, s = math.cos(self.phi_h), math.sin(self.phi_h)
        ex = self.x_d - (self.x_h + OFFSET * c)
        ey = self.y_d - (self.y_h + OFFSET * s)
        vx, vy = self.dx_d + self.K * ex, self.dy_d + self.K * ey
        self.u = c * vx + s * vy
        self.w = (-s * vx + c * vy) / OFFSET
        self.e = math.hypot(ex, ey)
        for name in ECHOED:
            setattr(self, f"seen_{name}", getattr(self, name))
        return True

"""FaultPiController.fmu (tests only): the PiSpeedController interface with injected faults.

At simulated time ``fault_time`` [s] it misbehaves according to ``fault_mode``:
0 none, 1 do_step returns False (fmi2Discard), 2 raises (pythonfmu: fmi2Fatal with the
message logged), 3 outputs NaN, 4 sleeps ``sleep_s`` [s] inside do_step, 5 outputs 1e300.
"""

import math
import time

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real


class FaultPiController(Fmi2Slave):
    author = "agv-cosim tests"
    description = "PI wheel-speed controller with injected faults (test fixture)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.Kp = 100.0
        self.Ki = 1000.0
        self.M_max = math.inf
        self.fault_mode = 0
        self.fault_time = 1.0
        self.sleep_s = 1.0
        self.v_ref = 0.0
        self.v = 0.0
        self.M = 0.0
        self._integral = 0.0
        for name in ("Kp", "Ki", "fault_time", "sleep_s"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed))
        self.register_variable(Integer("fault_mode", causality=Fmi2Causality.parameter,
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
        if current_time + 0.5 * step_size < self.fault_time:
            return True
        mode = self.fault_mode
        if mode == 1:
            self.log("injected discard")
            return False
        if mode == 2:
            raise RuntimeError(f"injected fault at t = {current_time:.3f} s")
        if mode == 3:
            self.M = float("nan")
        elif mode == 4:
            time.sleep(self.sleep_s)
        elif mode == 5:
            self.M = 1e300
        return True

"""A Model Exchange FMU inside the co-simulation master (issue #32: the FMI 3.0 AgvPlant and
its native twin AgvPlantC).

:class:`MeSlave` is a :class:`orchestrator.cosim.fmi.Slave` whose instance is an FMI 3.0
Model Exchange one (fmi3InstantiateModelExchange) and whose "step" integrates it with fmpy's
CVODE (``fmpy.sundials.CVodeSolver``, BDF, dense Jacobian by differences) from one
communication point to the next, as ``fmpy.simulate_fmu`` does for a Model Exchange FMU:

- after fmi3ExitInitializationMode, the initial event iteration (fmi3UpdateDiscreteStates
  until no update is needed) and fmi3EnterContinuousTimeMode, then the solver on the states;
- a step from ``t`` to ``t + h``: the inputs the master has just set are held over the step
  (as the co-simulation plant holds them), so the solver restarts at ``t`` (CVodeReInit: the
  inputs jump at every communication point) and runs to ``t + h``; for an FMU with event
  indicators that jump is an input event first (Event Mode and fmi3UpdateDiscreteStates, as
  ``fmpy.simulate_fmu`` handles a discontinuous input: a mode that the new inputs end, e.g.
  the plant's steering stop, ends there, since a sign change at the restart is not a root
  CVODE reports); at a state event (an event
  indicator changes sign, located by CVODE's root finding) it enters Event Mode, iterates
  fmi3UpdateDiscreteStates, returns to Continuous-Time Mode and restarts at the event;
- a failure inside the solver, a requested termination, more than ``MAX_EVENTS`` state
  events in one communication step (chattering) or more than ``MAX_ITERATIONS`` calls of
  fmi3UpdateDiscreteStates at one event is the step's fmi3Error with a line in the
  instance's log (so the master reports it as it reports a failed fmi3DoStep).

The tolerance is CVODE's: relative ``RTOL``, absolute ``RTOL`` times each state's nominal
(1.0: fmpy's rule). The set and get calls are the FMI 3.0 ones of
:func:`orchestrator.cosim.fmi.fmi3_calls`. The C kernel does not step such an instance (the
master runs the Python loop for a system with one; ``loop="c"`` is refused). Chosen by the
run setting ``plant = "me"`` (:mod:`orchestrator.defaults`).
"""

import numpy as np
from fmpy.fmi3 import FMU3Model

from orchestrator.cosim.fmi import _LOG3, Slave, fmi3_calls
from orchestrator.errors import ConfigError

RTOL = 1e-10  # [-] CVODE's relative tolerance (and absolute, per unit of nominal) in the master
# Bounds that turn a model which never settles into a failed step instead of a hang: the
# plant has at most two events in a communication step of 1 ms (an impact on a stop, a
# release), and its fmi3UpdateDiscreteStates settles in one call (me_event is idempotent).
MAX_EVENTS = 100  # state events in one communication step (more: chattering)
MAX_ITERATIONS = 100  # fmi3UpdateDiscreteStates calls at one event
INTERFACES = ("cs", "me")  # a component's interface: co-simulation, Model Exchange


class _Held:
    """The solver's ``input``: the inputs are held over the step (set by the master)."""

    @staticmethod
    def apply(*args, **kwargs):
        pass


class MeSlave(Slave):
    """One FMI 3.0 Model Exchange instance, stepped as a co-simulation slave (module docstring)."""

    FMU3 = FMU3Model

    def __init__(self, name, fmu_file, extraction, logging_on=True):
        md = fmu_file.md
        if fmu_file.fmi != 3 or md.modelExchange is None:
            raise ConfigError(f"component {name}: {fmu_file.path} has no FMI 3.0 Model Exchange "
                              "interface (plant = \"me\" needs the FMI 3.0 AgvPlant or AgvPlantC, fmus/fmi3/)")
        if md.modelExchange.modelIdentifier != fmu_file.model_identifier:
            raise ConfigError(f"component {name}: its Model Exchange and co-simulation model "
                              "identifiers differ; this master loads one binary")
        self.nx, self.nz = md.numberOfContinuousStates, md.numberOfEventIndicators
        self.solver = None
        super().__init__(name, fmu_file, extraction, logging_on)

    def _instantiate3(self, logging_on):
        """fmi3InstantiateModelExchange with this instance's log route as its environment."""
        import ctypes
        import os
        f = self.fmu
        f.logMessage = _LOG3
        resources = os.path.join(f.unzipDirectory, "resources") + os.path.sep
        f.component = f.fmi3InstantiateModelExchange(
            f.instanceName.encode("utf-8"), f.guid.encode("utf-8"), resources.encode("utf-8"),
            False, bool(logging_on), ctypes.c_void_p(self._key), _LOG3)
        if not f.component:
            raise RuntimeError("fmi3InstantiateModelExchange returned NULL")

    def call(self, function, *args):
        """:meth:`Slave.call`; after fmi3ExitInitializationMode the initial event iteration,
        Continuous-Time Mode and the solver (module docstring)."""
        status = super().call(function, *args)
        if function == "exitInitializationMode":
            self._events()
            super().call("enterContinuousTimeMode")
            self.solver = self._solver(self._experiment[1])
        return status

    def _events(self):
        """fmi3UpdateDiscreteStates until no discrete state needs an update; True if the
        continuous states changed."""
        changed = False
        for _ in range(MAX_ITERATIONS):
            need, terminate, _, values_changed, _, _ = self.call("updateDiscreteStates")
            changed = changed or values_changed
            if terminate:
                raise RuntimeError("the FMU requested termination at an event")
            if not need:
                return changed
        raise RuntimeError(f"fmi3UpdateDiscreteStates still needed an update after "
                           f"{MAX_ITERATIONS} iterations at one event")

    def _solver(self, start):
        from fmpy.sundials import CVodeSolver
        f = self.fmu
        self._failures = []
        return CVodeSolver(nx=self.nx, nz=self.nz, get_x=f.getContinuousStates,
                           set_x=self._guard(f.setContinuousStates),
                           get_dx=self._guard(f.getContinuousStateDerivatives),
                           get_z=self._guard(f.getEventIndicators),
                           get_nominals=f.getNominalsOfContinuousStates,
                           set_time=self._guard(f.setTime), input=_Held, startTime=start,
                           relativeTolerance=RTOL, maxNumSteps=100000)

    def _guard(self, fn):
        """``fn`` for a solver callback: a failed FMI call is recorded, not raised through
        ctypes (which would print it and go on); the step then fails."""
        failures = self._failures

        def call(*args):
            try:
                return fn(*args)
            except Exception as exc:
                failures.append(str(exc))
        return call

    def reset(self):
        """:meth:`Slave.reset`; the solver is made anew after the next initialisation."""
        self.solver = None
        return super().reset()

    def fast_calls(self):
        """(set, step, get) for the Python loop: fmi3SetFloat64 and fmi3GetFloat64 as for a
        co-simulation FMU, and a step that integrates over the communication step."""
        set_, _, get_ = fmi3_calls(self.fmu.dll, self.log)
        return set_, self._step, get_

    def kernel_calls(self):
        raise ConfigError(f"component {self.name}: a Model Exchange instance is stepped by the "
                          "Python loop only (loop=\"python\" or \"auto\")")

    def _step(self, comp, t, h, no_set_prior):
        """Integrate from ``t`` to ``t + h`` with the inputs held; an FMI status (0 or 3)."""
        end, f, solver = t + h, self.fmu, self.solver
        try:
            if self.nz:  # the inputs jumped at t: an input event (as fmpy.simulate_fmu's)
                f.enterEventMode()
                self._events()
                f.enterContinuousTimeMode()
            solver.reset(t)
            time, events = t, 0
            while time < end and not np.isclose(time, end, rtol=0.0, atol=1e-12 * max(1.0, abs(end))):
                event, _, time = solver.step(time, end)
                if self._failures:
                    raise RuntimeError(self._failures[0])
                f.setTime(time)
                if event:
                    events += 1
                    if events > MAX_EVENTS:
                        raise RuntimeError(f"more than {MAX_EVENTS} state events in one "
                                           f"communication step, the last at t = {time:.17g} s "
                                           "(chattering: an event indicator changes sign again "
                                           "at once)")
                    f.enterEventMode()
                    self._events()
                    f.enterContinuousTimeMode()
                    solver.reset(time)
        except Exception as exc:
            self._failures.clear()
            self.log.append(f"Model Exchange step from t = {t:.9g} s by {h:g} s failed: {exc}")
            return 3
        return 0

"""Model Exchange for an FMI 3.0 FMU class that declares it (issue #32: the AgvPlant).

A class on pythonfmu3's ``Fmi3Slave`` whose script declares ``CONTINUOUS_STATES`` (names of
its variables, in the order of its state vector) and ``EVENT_INDICATORS`` (rows ``(name,
unit, text)``), with the methods ``me_set_state(x)``, ``me_rates()``,
``me_indicators()`` and ``me_event()`` (the law's, in the FMU's script), is also a
Model Exchange FMU: :func:`install` (from :func:`agv_laws.fmi3.fmi3_slave`) makes it one to
pythonfmu3 (a virtual subclass of its ``ModelExchange`` mixin, so that its model description
has the ``<ModelExchange>`` element) and gives it the functions pythonfmu3's binary calls:

- fmi3GetContinuousStates / fmi3SetContinuousStates: the state vector itself
  (``me_set_state`` recomputes the outputs); fmi3GetContinuousStateDerivatives: the law's
  right-hand side; fmi3GetNominalsOfContinuousStates: pythonfmu3's (1.0 each);
- fmi3GetEventIndicators: ``me_indicators()``; fmi3UpdateDiscreteStates: ``me_event()``
  (True: the continuous states changed; a discrete state, such as the plant's steering-stop
  mode, is an attribute of the instance, in its FMU state, not a variable; no time event);
- fmi3SetTime: the value of the independent variable ``time`` (the attribute behind it).

:func:`register_variables` (from :func:`agv_laws.fmi3.register`, after ``time``) registers
one local ``der(<state>)`` per state (``derivative`` = the state's value reference) and one
local per event indicator: their value references follow every FMI 2.0 one. The FMI 2.0
FMU of the same script ignores all of this (pythonfmu 0.7.0 builds co-simulation only).
"""

from pythonfmu3 import Fmi3Causality, Fmi3Variability, Float64
from pythonfmu3.modelexchange import Fmi3UpdateDiscreteStatesResult, ModelExchange

CLOCK = "_time"  # [s] the attribute behind the independent variable (agv_laws.fmi3: _CLOCK)


def declares(cls):
    """True if the FMU class ``cls`` declares Model Exchange (``CONTINUOUS_STATES``)."""
    return bool(getattr(cls, "CONTINUOUS_STATES", ()))


def register_variables(slave):
    """Register the derivatives and the event indicators of ``slave`` (module docstring)."""
    cls = type(slave)
    if not declares(cls):
        return
    by_name = {v.name: vr for vr, v in slave.vars.items()}
    for i, name in enumerate(cls.CONTINUOUS_STATES):
        state = slave.vars[by_name[name]]
        slave.register_variable(Float64(
            f"der({name})", causality=Fmi3Causality.local, variability=Fmi3Variability.continuous,
            derivative=by_name[name], description=f"time derivative of {name} [{_unit(state)}]",
            getter=lambda i=i: slave.me_rates()[i]))
    for i, (name, unit, text) in enumerate(cls.EVENT_INDICATORS):
        slave.register_variable(Float64(
            name, causality=Fmi3Causality.local, variability=Fmi3Variability.continuous,
            description=f"event indicator: {text} [{unit}]",
            getter=lambda i=i: slave.me_indicators()[i]), has_event_indicator=True)


def _unit(var):
    """The unit of the time derivative of a registered variable, from the ``[unit]`` of its
    description: ``m`` -> ``m/s``, ``m/s`` -> ``m/s2``."""
    text = var.description or ""
    unit = text[text.rfind("[") + 1:-1] if text.endswith("]") else "1"
    return unit + "2" if unit.endswith("/s") else unit + "/s"


def _get_continuous_states(self):
    return list(self._x)


def _set_continuous_states(self, values):
    self.me_set_state(values)


def _get_number_of_continuous_states(self):
    return len(type(self).CONTINUOUS_STATES)


def _get_continuous_state_derivatives(self):
    return list(self.me_rates())


def _get_event_indicators(self):
    return list(self.me_indicators())


def _get_number_of_event_indicators(self):
    return len(type(self).EVENT_INDICATORS)


def _update_discrete_states(self):
    r = Fmi3UpdateDiscreteStatesResult(valuesOfContinuousStatesChanged=bool(self.me_event()))
    # pythonfmu3 0.3.4's C++ reads these two names, not its dataclass's
    # (discreteStateNeedsUpdate, nominalsOfContinuousStatesChanged): unset, a host that starts
    # the flags true (fmusim) would repeat the call forever. me_event is idempotent: no second
    # iteration is needed, and the nominals never change.
    r.discreteStatesNeedUpdate = False
    r.nominalContinuousStatesChanged = False
    return r


def _set_time(self, time):
    self.__dict__[CLOCK] = time


def _get_nominals_of_continuous_states(self, size):
    return [1.0] * size


def install(cls):
    """Make the FMI 3.0 FMU class ``cls`` a Model Exchange FMU too, if it declares it."""
    if not declares(cls):
        return cls
    for name in ("me_set_state", "me_rates", "me_indicators", "me_event"):
        if not callable(getattr(cls, name, None)):
            raise TypeError(f"{cls.__name__} declares CONTINUOUS_STATES but has no {name}()")
    cls.get_continuous_states = _get_continuous_states
    cls.set_continuous_states = _set_continuous_states
    cls.get_number_of_continuous_states = _get_number_of_continuous_states
    cls.get_continuous_state_derivatives = _get_continuous_state_derivatives
    cls.get_event_indicators = _get_event_indicators
    cls.get_number_of_event_indicators = _get_number_of_event_indicators
    cls.update_discrete_states = _update_discrete_states
    cls.get_nominals_of_continuous_states = _get_nominals_of_continuous_states
    cls.set_time = _set_time
    ModelExchange.register(cls)
    return cls

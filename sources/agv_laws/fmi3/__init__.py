"""The FMI 3.0 side of the FMU adapters: the same scripts on pythonfmu3's ``Fmi3Slave``.

(A package of its own, agv_laws/fmi3/, so that agv_laws/ keeps to the folder size of #31; only
an FMI 3.0 FMU imports it, and only it imports pythonfmu3.)

Every FMU script of ``sources/`` is written once, on pythonfmu's ``Fmi2Slave``. The FMI 3.0
build (orchestrator/building/fmi3.py) derives from it a script whose class is the same class
on pythonfmu3's ``Fmi3Slave`` (the import line and the base, nothing else), and
:func:`agv_laws.fmi_adapter.fmi2_slave` and :func:`agv_laws.fmi_adapter.register` hand such a
class here (they tell the two apart by the base, :func:`agv_laws.fmi_adapter.is_fmi3`):

- :func:`register`: the same ``Var`` rows as Float64 (reals) and Int32 (integer parameters)
  variables with the same causality, variability and ``initial``, in the same order (the
  same value references), then the independent variable ``time`` (FMI 3.0 requires one),
  whose value is the end of the last step;
- :func:`fmi3_slave`: what ``fmi2_slave`` gives an FMI 2.0 class beyond what both share
  (start values, parameter checks, ``RANGES``): the whole FMU state (:mod:`agv_laws.fmi_state`,
  the same data-only bytes), fast fmi3GetFloat64/fmi3SetFloat64 on the attributes, and the
  refusal of fixed parameters after initialisation, and Model Exchange for a class that
  declares it (:mod:`agv_laws.fmi3.model_exchange`: the AgvPlant). (pythonfmu3
  0.3.4 reports every Python exception as fmi3Fatal, as pythonfmu 0.7.0 does for FMI 2.0;
  orchestrator/building/fmi3.py says what the build does about it.)

The model description of the FMI 3.0 FMU is not this module's: the build translates the FMI
2.0 one (units, ranges, dependencies, documentation) and checks that its value references
are those this module registers.
"""

import operator

from pythonfmu3 import Fmi3Causality, Fmi3Initial, Fmi3Slave, Fmi3Variability, Float64, Int32

from agv_laws import fmi_state
from agv_laws.fmi_adapter import PARAMETER, _is_output_tuple, _remember
from agv_laws.interface import declaration
from agv_laws.fmi3 import model_exchange

TIME = "time"  # the independent variable, registered after the interface
_CLOCK = model_exchange.CLOCK  # [s] the attribute behind it: the end of the last step (state)


def register(slave, interface):
    """Register every ``Var`` of ``interface`` on the FMI 3.0 ``slave`` (see the module
    docstring); the start value is the attribute, as for FMI 2.0."""
    calculated = getattr(type(slave), "INITIAL_OUTPUTS", {})
    for v in interface:
        causality, variability, initial = declaration(v, calculated)
        int32 = v.kind == PARAMETER and isinstance(getattr(slave, v.name), int)
        extra = {"initial": getattr(Fmi3Initial, initial)} if initial else {}
        var = (Int32 if int32 else Float64)(
            v.name, causality=getattr(Fmi3Causality, causality),
            variability=getattr(Fmi3Variability, variability), description=f"{v.text} [{v.unit}]",
            **extra)
        slave.register_variable(var)
    if slave.__dict__.get(_CLOCK) is None:
        slave.__dict__[_CLOCK] = 0.0
        d = slave.__dict__
        slave.register_variable(Float64(
            TIME, causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous,
            description="simulation time [s]", getter=lambda: d[_CLOCK]))
        model_exchange.register_variables(slave)  # a class that declares it: after time


def _names(slave, vrs, setting):
    """The attribute names of the Float64 variables ``vrs`` (None: not all plain attributes,
    or, ``setting``, one not settable: pythonfmu3's own path then)."""
    names = []
    for vr in vrs:
        var = slave.vars[vr]
        if not isinstance(var, Float64):
            raise TypeError(f"Variable with valueReference={vr} is not of type Float64!")
        name = var.name
        plain = "." not in name and name in slave.__dict__ and not hasattr(type(slave), name)
        fixed = var.variability == Fmi3Variability.fixed
        if not plain or (setting and (var.setter is None or fixed)):
            return None
        names.append(name)
    return tuple(names)


def fast_get_float64(self, vrs):
    """fmi3GetFloat64: the values of the Float64 variables ``vrs``, as a list (the attribute
    look-ups resolved once per reference list, as ``fast_get_real`` for FMI 2.0)."""
    key = tuple(vrs)
    try:
        getter, single = self._fast_get[key]
    except (AttributeError, KeyError):
        if _is_output_tuple(self, key):
            getter, single = operator.itemgetter("_y"), False
        else:
            names = _names(self, key, False)
            if names is None:
                return Fmi3Slave.get_float64(self, vrs)
            getter = operator.itemgetter(*names) if names else (lambda d: ())
            single = len(names) == 1
        _remember(self, "_fast_get", key, (getter, single))
    values = getter(self.__dict__)
    return [values] if single else list(values)


def fast_set_float64(self, vrs, values):
    """fmi3SetFloat64: set the Float64 variables ``vrs`` to ``values``."""
    key = tuple(vrs)
    try:
        names = self._fast_set[key]
    except (AttributeError, KeyError):
        names = _names(self, key, True)
        if names is None:
            return checked_set(self, vrs, values, Fmi3Slave.set_float64)
        _remember(self, "_fast_set", key, names)
    self.__dict__.update(zip(names, values))


def checked_set(slave, vrs, values, setter):
    """``setter(slave, vrs, values)`` unless one of ``vrs`` is a fixed parameter and the
    initialisation has ended (ValueError, before anything is written)."""
    if slave.__dict__.get(fmi_state.PHASE):
        for vr, value in zip(vrs, values):
            var = slave.vars.get(vr)
            if var is not None and var.variability == Fmi3Variability.fixed:
                raise ValueError(
                    f"{var.name} is a fixed parameter, settable only before "
                    f"fmi3ExitInitializationMode (FMI 3.0): refused {value!r}, the FMU keeps "
                    f"{var.name} = {getattr(slave, var.name)!r}")
    return setter(slave, vrs, values)


def _set_int32(self, vrs, values):
    return checked_set(self, vrs, values, Fmi3Slave.set_int32)


def fmi3_slave(cls):
    """What :func:`agv_laws.fmi_adapter.fmi2_slave` gives an FMU class on pythonfmu3's
    Fmi3Slave beyond what both versions share (start values, parameter checks, the
    end-of-initialisation mark, ``INTERFACE``, ``RANGES``): the whole FMU state, the fast
    Float64 access, the fixed-parameter refusal and the clock of ``time`` (module docstring)."""
    do_step = cls.do_step
    setup = cls.setup_experiment

    def step(self, current_time, step_size):
        result = do_step(self, current_time, step_size)
        self.__dict__[_CLOCK] = current_time + step_size
        return result

    def setup_experiment(self, start_time, *args):
        self.__dict__[_CLOCK] = start_time
        return setup(self, start_time, *args)

    step.__doc__, setup_experiment.__doc__ = do_step.__doc__, setup.__doc__
    cls.do_step = step
    cls.setup_experiment = setup_experiment
    if "get_real" in vars(cls) or "set_real" in vars(cls):  # the FMI 2.0 fast access asked for
        cls.get_float64 = fast_get_float64
        cls.set_float64 = fast_set_float64
    else:
        cls.set_float64 = lambda self, vrs, values: checked_set(self, vrs, values,
                                                                Fmi3Slave.set_float64)
    cls.set_int32 = _set_int32
    fmi_state.install(cls)
    return model_exchange.install(cls)  # Model Exchange too, if the class declares it

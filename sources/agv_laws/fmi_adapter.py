"""Declarative registration of FMU variables for the pythonfmu adapters.

Each FMU class declares its interface as a tuple of ``Var`` rows at the top of
its file (:mod:`agv_laws.interface`: the row, its start value and bounds);
``register(slave, interface)`` turns them into pythonfmu variables
with causality, variability, ``initial`` and the unit in the description, so
that ``fmpy.validation.validate_fmu`` reports no problems, and ``fmi2_slave(interface)``
gives the class its start values, its parameter checks and its ``RANGES``.
"""

import operator
from xml.etree.ElementTree import SubElement

try:  # an FMI 3.0 FMU carries pythonfmu3, not pythonfmu (agv_laws.fmi3); its host may lack it
    from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
except ImportError:  # pragma: no cover - only inside an FMI 3.0 FMU on a host without pythonfmu
    Fmi2Slave = Real = None

from agv_laws import fmi_state
from agv_laws.interface import (ANNOTATION, ANNOTATION_TOOL, INPUT, LOCAL, OUTPUT, PARAMETER,  # noqa: F401
                                Var, annotation, check_parameters, declaration, ranges)

_XSD_SPECIAL = {"inf": "INF", "-inf": "-INF", "nan": "NaN"}


class XsdReal(Real or object):
    """Real whose start value reads back as exactly the double it is.

    pythonfmu writes 16 significant digits, which for some doubles is another double, and
    for the "no limit" start value, the largest double (``params.NO_LIMIT``), a number
    beyond it that reads as inf: such a start is written as ``repr`` writes it (17 digits
    at most). Non-finite values are written as xs:double spells them (pythonfmu's ``inf``
    is rejected by the FMI schema); no parameter of this project defaults to one.
    """

    def to_xml(self):
        parent = super().to_xml()
        for child in parent.iter("Real"):
            start = child.get("start")
            if start in _XSD_SPECIAL:
                child.set("start", _XSD_SPECIAL[start])
            elif start is not None and float(start) != float(self.start):
                child.set("start", repr(float(self.start)))
        return parent



def register(slave, interface):
    """Register every ``Var`` of ``interface`` on ``slave``; the start value is the attribute.

    An output the class lists in ``INITIAL_OUTPUTS`` (computed by exit_initialization_mode
    from parameters) is ``initial="calculated"``, every other output ``"exact"`` (it keeps its
    start value until the first fmi2DoStep). A slave of pythonfmu3's Fmi3Slave (the FMI 3.0
    build of the same script) registers the same rows as FMI 3.0 variables
    (:func:`agv_laws.fmi3.register`)."""
    if is_fmi3(type(slave)):
        from agv_laws import fmi3
        return fmi3.register(slave, interface)
    calculated = getattr(type(slave), "INITIAL_OUTPUTS", {})
    for v in interface:
        causality, variability, initial = declaration(v, calculated)
        if v.kind == PARAMETER:
            cls = Integer if isinstance(getattr(slave, v.name), int) else XsdReal
        else:
            cls = Real
        extra = {"initial": getattr(Fmi2Initial, initial)} if initial else {}
        var = cls(v.name, causality=getattr(Fmi2Causality, causality),
                  variability=getattr(Fmi2Variability, variability), description=f"{v.text} [{v.unit}]",
                  **extra)
        slave.register_variable(var)


def tuple_outputs(names):
    """Class decorator: the outputs ``names`` live in one tuple ``self._y`` (in this order),
    which ``do_step`` replaces once per step (``self._y = values``) instead of setting one
    attribute per output. Each name becomes a property of that tuple (readable and, for
    the start values FMI 2.0 lets a host set before initialisation, writable), and
    ``fast_get_real`` answers a request for exactly these outputs, in this order (what the
    master asks every step), with ``list(self._y)``. The instance must set ``self._y``
    before ``register``."""
    def decorate(cls):
        for i, name in enumerate(names):
            def get(self, i=i):
                return self._y[i]

            def set_(self, value, i=i):
                y = self._y
                self._y = y[:i] + (value,) + y[i + 1:]
            setattr(cls, name, property(get, set_))
        cls._TUPLE_OUTPUTS = tuple(names)
        return cls
    return decorate


def _is_output_tuple(slave, key):
    """True if the reference list ``key`` is the class's tuple outputs, in order."""
    names = getattr(type(slave), "_TUPLE_OUTPUTS", None)
    try:
        return names is not None and tuple(slave.vars[vr].name for vr in key) == names
    except KeyError:  # an unknown reference: pythonfmu's path raises the error
        return False


# Faster fmi2GetReal / fmi2SetReal for slaves whose variables are plain attributes
# (every variable registered by ``register``). pythonfmu's own versions look up,
# type-check and call a getter/setter lambda per value on every call; these resolve
# a value-reference list to attribute names once and then read or write the
# instance dictionary directly. The checks are those of pythonfmu, done once per
# distinct list: a non-Real reference raises TypeError, an unknown one KeyError.
# An FMU class opts in with ``get_real = fast_get_real`` and ``set_real = fast_set_real``.
_CACHE_LIMIT = 64  # distinct value-reference lists remembered per instance


def _real_names(slave, vrs, setting):
    names = []
    for vr in vrs:
        var = slave.vars[vr]
        if not isinstance(var, Real):
            raise TypeError(f"Variable with valueReference={vr} is not of type Real!")
        name = var.name
        plain = "." not in name and name in slave.__dict__ and not hasattr(type(slave), name)
        fixed = var.variability == Fmi2Variability.fixed  # refused after initialisation
        if not plain or (setting and (var.setter is None or fixed)):
            return None  # not a plain attribute: use pythonfmu's generic path
        names.append(name)
    return tuple(names)


def fast_get_real(self, vrs):
    """fmi2GetReal: the values of the Real variables ``vrs``, as a list.

    The first call with a reference list also installs, as this instance's own
    ``get_real``, a closure that answers that same list (the master asks the same one
    every step) with one list comparison and one ``itemgetter`` on the instance
    dictionary, without the method binding, the tuple key or the cache look-up; any
    other list goes through the cache below."""
    key = tuple(vrs)
    try:
        getter, single = self._fast_get[key]
    except (AttributeError, KeyError):
        if _is_output_tuple(self, key):  # see tuple_outputs
            getter, single = operator.itemgetter("_y"), False
        else:
            names = _real_names(self, key, False)
            if names is None:
                return Fmi2Slave.get_real(self, vrs)
            getter = operator.itemgetter(*names) if names else (lambda d: ())
            single = len(names) == 1
        _remember(self, "_fast_get", key, (getter, single))
        if "get_real" not in self.__dict__:
            self.get_real = _specialised_get(self, list(vrs), getter, single)
    values = getter(self.__dict__)
    return [values] if single else list(values)


def _specialised_get(slave, known, getter, single):
    d = slave.__dict__

    if single:
        def get_real(vrs):
            if vrs == known:
                return [getter(d)]
            return fast_get_real(slave, vrs)
    else:
        def get_real(vrs):
            if vrs == known:
                return list(getter(d))
            return fast_get_real(slave, vrs)
    return get_real


def fast_set_real(self, vrs, values):
    """fmi2SetReal: set the Real variables ``vrs`` to ``values`` (the first list seen is
    specialised as in ``fast_get_real``)."""
    key = tuple(vrs)
    try:
        names = self._fast_set[key]
    except (AttributeError, KeyError):
        names = _real_names(self, key, True)
        if names is None:
            return checked_set(self, vrs, values, Fmi2Slave.set_real)
        _remember(self, "_fast_set", key, names)
        if "set_real" not in self.__dict__:
            self.set_real = _specialised_set(self, list(vrs), names)
    self.__dict__.update(zip(names, values))


def _specialised_set(slave, known, names):
    update = slave.__dict__.update

    def set_real(vrs, values):
        if vrs == known:
            update(zip(names, values))
        else:
            fast_set_real(slave, vrs, values)
    return set_real


def _remember(slave, attr, key, value):
    cache = slave.__dict__.setdefault(attr, {})
    if len(cache) < _CACHE_LIMIT:
        cache[key] = value


# Fixed parameters after initialisation (FMI 2.0: settable only until
# fmi2ExitInitializationMode). pythonfmu 0.7.0 turns every Python exception into fmi2Fatal
# and has no way for Python code to return fmi2Error. With a C compiler the build puts a
# guard in front of pythonfmu's linux64 binary (orchestrator/building/guard.py) that refuses
# such a write with fmi2Error before it reaches Python; this check is what remains without
# it (no compiler at build time, the win64 binary): an exception raised before anything is
# written, so the host gets fmi2Fatal with this message in its log and the FMU never
# computes with a value it did not take. The C twins return fmi2Error.
def checked_set(slave, vrs, values, setter):
    """Call ``setter(slave, vrs, values)`` (pythonfmu's set_real or set_integer) unless one of
    ``vrs`` is a fixed parameter and the slave's initialisation has ended (ValueError)."""
    if slave.__dict__.get("_initialised"):
        for vr, value in zip(vrs, values):
            var = slave.vars.get(vr)
            if var is not None and var.variability == Fmi2Variability.fixed:
                raise ValueError(
                    f"{var.name} is a fixed parameter, settable only before "
                    f"fmi2ExitInitializationMode (FMI 2.0): refused {value!r}, the FMU keeps "
                    f"{var.name} = {getattr(slave, var.name)!r}")
    return setter(slave, vrs, values)


def _checked_set_integer(self, vrs, values):
    """fmi2SetInteger with the fixed-parameter check of ``checked_set``."""
    return checked_set(self, vrs, values, Fmi2Slave.set_integer)


def start_values(slave, interface):
    """Set every variable of ``interface`` that ``slave`` does not hold yet: a parameter to
    its row's ``start``, any other variable to 0.0 (the outputs of ``tuple_outputs`` through
    ``self._y``, all 0.0 unless the class set it). ValueError for a parameter without one."""
    d = slave.__dict__
    names = getattr(type(slave), "_TUPLE_OUTPUTS", ())
    if names and "_y" not in d:
        slave._y = (0.0,) * len(names)
    for v in interface:
        if v.name in d or v.name in names:
            continue
        if v.kind == PARAMETER and v.start is None:
            raise ValueError(f"{type(slave).__name__}: parameter {v.name} has no start value "
                             "(the row's start, or set it in __init__)")
        setattr(slave, v.name, v.start if v.kind == PARAMETER else 0.0)


def fmi2_slave(interface):
    """Class decorator of every FMU class, for its ``interface`` (``Var`` rows): what the
    rows give and what pythonfmu 0.7.0 leaves to the slave.

    - ``__init__``: the class's own (pythonfmu's if it has none: an FMU class defines one
      only for state beyond its variables), then ``start_values`` and ``register``;
    - ``INTERFACE`` (the rows) and ``RANGES`` (:func:`agv_laws.interface.ranges`), written as
      min/max and ``Bounds`` annotations into the model description (``_to_xml``);
    - ``exit_initialization_mode``: :func:`agv_laws.interface.check_parameters` (every
      parameter in its range, in row order), then the class's own (its checks across
      parameters and its set-up), then the end-of-initialisation mark;
    - FMU state of the whole instance (:mod:`agv_laws.fmi_state`: the law objects, the
      integrator, the search memory, the values), for fmi2GetFMUstate, fmi2SetFMUstate and
      (de)serialisation; the build declares ``canGetAndSetFMUstate`` and
      ``canSerializeFMUstate``;
    - the refusal of fixed parameters after initialisation (``checked_set``).

    (The class itself must stay ``class X(Fmi2Slave):``: the FMI 3.0 build derives its
    script from this one by that text, orchestrator/building/fmi3.py.) A class on pythonfmu3's
    Fmi3Slave gets the same rows, start values, checks and mark, and the FMI 3.0 equivalents
    of the rest (:func:`agv_laws.fmi3.fmi3_slave`)."""
    interface = tuple(interface)

    def decorate(cls):
        init = cls.__init__
        exit_init = cls.exit_initialization_mode

        def __init__(self, **kwargs):
            init(self, **kwargs)
            start_values(self, interface)
            register(self, interface)

        def exit_initialization_mode(self):
            check_parameters(self, interface)
            result = exit_init(self)
            self._initialised = True
            return result

        __init__.__doc__ = init.__doc__
        exit_initialization_mode.__doc__ = exit_init.__doc__
        cls.__init__ = __init__
        cls.exit_initialization_mode = exit_initialization_mode
        cls.INTERFACE = interface
        cls.RANGES = ranges(interface)
        if is_fmi3(cls):
            from agv_laws import fmi3
            return fmi3.fmi3_slave(cls)
        if cls.set_integer is Fmi2Slave.set_integer:
            cls.set_integer = _checked_set_integer
        if cls.set_real is Fmi2Slave.set_real:
            cls.set_real = lambda self, vrs, values: checked_set(self, vrs, values, Fmi2Slave.set_real)
        fmi_state.install(cls)
        cls.to_xml = _to_xml
        return cls
    return decorate


def is_fmi3(cls):
    """True if ``cls`` derives from pythonfmu3's slave base (an FMI 3.0 FMU), told by name so
    that an FMI 2.0 FMU never imports pythonfmu3."""
    return any(b.__name__ == "Fmi3SlaveBase" and b.__module__.startswith("pythonfmu3")
               for b in cls.__mro__)


def _to_xml(self, model_options=None):
    """pythonfmu's model description with the ModelStructure as it is (``model_structure``)
    and the bounds of the rows: ``min``/``max`` (``RANGES``, inclusive as FMI 2.0 has them)
    and, on every checked parameter, ``<Annotations><Tool name="agv-cosim"><Bounds finite=..
    minExclusive=.. maxExclusive=.. refusal=../>`` (agv_laws.interface), from which the build
    generates the native twin's check."""
    root = Fmi2Slave.to_xml(self, model_options or {})
    model_structure(self, root)
    rows = {v.name: v for v in type(self).INTERFACE}
    for sv in root.iter("ScalarVariable"):
        lo, hi = self.RANGES.get(sv.get("name"), (None, None))
        typed = next(iter(sv))
        for attr, bound in (("min", lo), ("max", hi)):
            if bound is not None:
                typed.set(attr, str(bound) if typed.tag == "Integer" else repr(float(bound)))
        bounds = annotation(rows[sv.get("name")]) if sv.get("name") in rows else None
        if bounds:
            tool = SubElement(SubElement(sv, "Annotations"), "Tool", name=ANNOTATION_TOOL)
            SubElement(tool, ANNOTATION, bounds)
    return root


def model_structure(slave, root):
    """Rewrite ``<ModelStructure>`` of the description ``root`` of ``slave``.

    - ``<Outputs>``: every output with ``dependencies=""``: every FMU computes its outputs
      in ``do_step`` (or at the end of initialisation) and never from the inputs of the
      same communication point, so no output depends directly on an input (no direct
      feedthrough, no algebraic loop in Figure 2; tests/fmus/test_model_structure.py sets inputs
      and reads the outputs back unchanged);
    - ``<InitialUnknowns>`` (FMI 2.0: every output with initial="calculated"): the outputs
      of ``INITIAL_OUTPUTS`` with the parameters each is computed from.
    """
    index = {v.name: i + 1 for i, v in enumerate(slave.vars.values())}
    calculated = getattr(type(slave), "INITIAL_OUTPUTS", {})
    for old in root.findall("ModelStructure"):
        root.remove(old)
    structure = SubElement(root, "ModelStructure")
    outputs = [v.name for v in slave.vars.values() if v.causality == Fmi2Causality.output]
    if outputs:
        node = SubElement(structure, "Outputs")
        for name in outputs:
            SubElement(node, "Unknown", index=str(index[name]), dependencies="")
    if calculated:
        node = SubElement(structure, "InitialUnknowns")
        for name in sorted(calculated, key=index.__getitem__):  # FMI 2.0: ascending index
            deps = sorted(index[d] for d in calculated[name])
            SubElement(node, "Unknown", index=str(index[name]),
                       dependencies=" ".join(map(str, deps)))

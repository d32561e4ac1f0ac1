"""FMU state of the pythonfmu FMUs: the whole instance, not only its registered variables.

How pythonfmu 0.7.0's C++ wrapper forwards the FMI 2.0 state functions (read in its
source, PySlaveInstance.cpp): fmi2GetFMUstate calls ``instance._get_fmu_state()`` and keeps
the returned Python object as the fmi2FMUstate (fmi2FreeFMUstate drops its reference);
fmi2SetFMUstate calls ``instance._set_fmu_state(that object)``, as often as the host
likes; fmi2SerializedFMUstateSize and fmi2SerializeFMUstate call
``FmuClass._fmu_state_to_bytes(object)`` on the class, and fmi2DeSerializeFMUstate calls
``FmuClass._fmu_state_from_bytes(bytes)`` on the class, giving an object that
fmi2SetFMUstate then restores. pythonfmu's own versions snapshot the getters of the
registered variables only (JSON), which misses every law object's internals.

Here the state is every attribute of the instance except pythonfmu's own bookkeeping and
the adapter's caches (``NOT_STATE``) and what the class derives from the rest
(``DERIVED_STATE``): the parameters, inputs, outputs, the law objects (PI integral, PID
integral and previous error, plant integrator state, planner path and search memory) and
the end-of-initialisation mark. A snapshot is a deep copy (the law objects are never shared
with the running instance; restoring copies again, so one state can be restored any number
of times).

**The bytes are data, never code.** They may come from a file the host did not write (fmusim
``--initial-fmu-state-file``, a shared checkpoint), so they are a header line naming the
format and the FMU class, then JSON of plain values: numbers, strings, booleans, null, lists,
and objects of exactly one tagged form each (``encode``):

- ``{"tuple": [...]}``;
- ``{"object": NAME, "fields": {...}}``, NAME one of the law classes of ``CLASSES`` (a fixed
  table of this module, not a name looked up anywhere else): a dataclass or named tuple is
  built by its constructor, any other class gets its fields as attributes (``object.__new__``,
  no ``__init__``), and a field may neither be a dunder name nor shadow a method;
- ``{"curve": [SHAPE, ARGS, SEGMENTS, NODES]}``: an :class:`agv_laws.curves.ArcLengthCurve`,
  rebuilt from the shape's parameters (``agv_laws.curves.SHAPES``) and its table sizes
  (bounded by ``MAX_SEGMENTS``, ``MAX_NODES``), so its tables are bitwise those of the saved
  one;
- ``{"shape_function": [SHAPE, ARGS, ROLE]}``: the point, deriv or frame function of a shape.

Restoring never imports, calls or evaluates anything named by the bytes beyond that table and
those constructors; anything else (an unknown tag or class, a wrong field, a value of another
type than the instance's, a missing or extra attribute, nesting deeper than ``MAX_DEPTH``,
more than ``MAX_BYTES``) is a ValueError naming what is wrong, which pythonfmu answers with
an FMI error status.
"""

import copy
import dataclasses
import json
import math

from agv_laws import control, curves, guidance, plant, sensor

# pythonfmu's Fmi2Slave.__init__ attributes (and pythonfmu3's Fmi3SlaveBase.__init__ ones), and
# the caches of agv_laws.fmi_adapter: not state
NOT_STATE = frozenset((
    "vars", "log_queue", "instance_name", "resources", "visible", "guid", "author", "license",
    "version", "copyright", "modelName", "description", "default_experiment",
    "_fast_get", "_fast_set", "get_real", "set_real",
    "event_indicators", "type_definitions", "units",  # pythonfmu3's Fmi3SlaveBase (FMI 3.0)
))
PHASE = "_initialised"  # set once initialisation has ended (fmi_adapter): in later states only
_TAG = b"agv-cosim FMU state 2 (JSON)\n"
_OLD_TAG = b"agv-cosim FMU state 1\n"  # the pickle format before 0.2.0: never read
# the law classes a state may hold, by the name its bytes give them
CLASSES = {f"{c.__module__.rsplit('.', 1)[-1]}.{c.__qualname__}": c for c in (
    control.PiController, control.PidTracker, curves.PathProjection, guidance.GuidanceSensor,
    sensor.PoseSensor, sensor.SensorParams, plant.PlantParams)}
_NAMES = {c: name for name, c in CLASSES.items()}
_ROLES = ("point", "deriv", "frame")
MAX_BYTES = 1 << 20  # a state of these FMUs takes a few kB
MAX_DEPTH = 16  # nesting of lists, tuples and objects
MAX_SEGMENTS = 4096  # of a rebuilt ArcLengthCurve (the planner uses 128)
MAX_NODES = 32  # Chebyshev nodes a segment (the planner uses 8)


def _skipped(self):
    """Attributes that are not state: pythonfmu's and the adapter's (``NOT_STATE``) and
    those the class derives from its state (``DERIVED_STATE``, rebuilt on restore)."""
    return NOT_STATE | frozenset(getattr(type(self), "DERIVED_STATE", ()))


def _state_keys(self):
    skip = _skipped(self)
    return {k for k in self.__dict__ if k not in skip}


def get_fmu_state(self):
    """The whole state of the instance (a deep copy of its own attributes)."""
    return copy.deepcopy({k: self.__dict__[k] for k in _state_keys(self)})


def set_fmu_state(self, state):
    """Restore ``state`` (from ``get_fmu_state`` or ``fmu_state_from_bytes``) into the
    instance. The state must have exactly the instance's attributes (``PHASE`` only where
    initialisation had ended, a boolean), each of the type the
    instance holds (or None where either is None: a state taken before initialisation); a
    class with ``DERIVED_STATE`` then rebuilds those attributes from the restored state
    (``rebuild_derived_state``: e.g. the plant's generated integrator, a function of its
    parameters that no state carries)."""
    d = self.__dict__
    _check_against(self, state)
    if PHASE in state and type(state[PHASE]) is not bool:
        raise ValueError(f"cannot restore this FMU state into {type(self).__name__}: "
                         f"{PHASE} is not a boolean")
    d.update(copy.deepcopy(state))  # update, not replace: the fast getters hold this dict
    if PHASE not in state:
        d.pop(PHASE, None)
    if getattr(type(self), "DERIVED_STATE", ()):
        self.rebuild_derived_state()


def _check_against(self, state):
    keys = _state_keys(self) | {PHASE}
    got = set(state) | {PHASE} if isinstance(state, dict) else set()
    if got != keys:
        wrong = sorted(got - keys) or sorted(keys - got)
        raise ValueError(f"cannot restore this FMU state into {type(self).__name__}: its "
                         f"attributes differ from the instance's ({', '.join(wrong) or 'none'})")
    for name in keys - {PHASE}:
        old, new = self.__dict__[name], state[name]
        if old is not None and new is not None and type(old) is not type(new):
            raise ValueError(f"cannot restore this FMU state into {type(self).__name__}: "
                             f"{name} is a {type(new).__name__}, the instance holds a "
                             f"{type(old).__name__}")


def encode(value):
    """``value`` as JSON-ready data (the tagged forms of the module docstring); TypeError
    for anything else (a state of these FMUs never holds it)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    t = type(value)
    if t is list:
        return [encode(v) for v in value]
    if t is tuple:
        return {"tuple": [encode(v) for v in value]}
    if t is curves.ArcLengthCurve:
        name, args, _ = _shape_of(value.point)
        return {"curve": [name, list(args), value.segments, value.nodes]}
    if callable(value) and hasattr(value, "shape"):
        name, args, role = _shape_of(value)
        return {"shape_function": [name, list(args), role]}
    if t in _NAMES:
        if dataclasses.is_dataclass(value):
            fields = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
        elif hasattr(value, "_asdict"):
            fields = value._asdict()
        else:
            fields = vars(value)
        return {"object": _NAMES[t], "fields": {k: encode(v) for k, v in fields.items()}}
    raise TypeError(f"an FMU state cannot hold a {t.__module__}.{t.__qualname__}")


def _shape_of(f):
    shape = getattr(f, "shape", None)
    if not (isinstance(shape, tuple) and len(shape) == 3 and shape[0] in curves.SHAPES):
        raise TypeError(f"an FMU state cannot hold the function {f!r} (not a shape of "
                        f"agv_laws.curves.SHAPES)")
    return shape


class _Decoder:
    """One state's decoding; curves of the same shape and tables are one object, as saved
    (the planner's path and its guidance sensor's path are the same curve)."""

    def __init__(self):
        self.curves = {}

    def value(self, v, depth=0):
        if depth > MAX_DEPTH:
            raise ValueError(f"nested deeper than {MAX_DEPTH} levels")
        if v is None or isinstance(v, (bool, int, float, str)):
            return v
        if isinstance(v, list):
            return [self.value(x, depth + 1) for x in v]
        if not isinstance(v, dict):
            raise ValueError(f"a {type(v).__name__} is not a state value")
        keys = set(v)
        if keys == {"tuple"} and isinstance(v["tuple"], list):
            return tuple(self.value(x, depth + 1) for x in v["tuple"])
        if keys == {"object", "fields"}:
            return self.object(v["object"], v["fields"], depth)
        if keys == {"curve"}:
            return self.curve(v["curve"])
        if keys == {"shape_function"}:
            return self.shape_function(v["shape_function"])
        raise ValueError(f"an object with keys {sorted(keys)[:4]} is not a state value")

    def object(self, name, fields, depth):
        cls = CLASSES.get(name) if isinstance(name, str) else None
        if cls is None:
            raise ValueError(f"{str(name)[:40]!r} is not a law class an FMU state holds "
                             f"(one of {', '.join(sorted(CLASSES))})")
        if not isinstance(fields, dict):
            raise ValueError(f"the fields of {name} are not an object")
        for field in fields:
            if not (field.isidentifier() and not field.startswith("__")
                    and not callable(getattr(cls, field, None))):
                raise ValueError(f"{field[:40]!r} is not a field of {name}")
        values = {k: self.value(x, depth + 1) for k, x in fields.items()}
        if dataclasses.is_dataclass(cls) or hasattr(cls, "_fields"):
            try:
                return cls(**values)
            except TypeError as e:
                raise ValueError(f"wrong fields for {name}: {e}") from None
        obj = object.__new__(cls)
        obj.__dict__.update(values)
        return obj

    @staticmethod
    def _shape(spec, n):
        if not (isinstance(spec, list) and len(spec) == n and spec[0] in curves.SHAPES
                and isinstance(spec[1], list)
                and all(type(a) is float and math.isfinite(a) for a in spec[1])):
            raise ValueError(f"{str(spec)[:60]} is not a curve of {sorted(curves.SHAPES)} "
                             f"with finite parameters")
        try:
            functions = curves.SHAPES[spec[0]](*spec[1])
        except TypeError:
            raise ValueError(f"wrong parameters for the {spec[0]}: {spec[1]}") from None
        return (spec[0], tuple(spec[1])), functions

    def curve(self, spec):
        key, functions = self._shape(spec, 4)
        segments, nodes = spec[2], spec[3]
        if not (type(segments) is int and 1 <= segments <= MAX_SEGMENTS
                and type(nodes) is int and 2 <= nodes <= MAX_NODES):
            raise ValueError(f"a curve of {segments!r} segments and {nodes!r} nodes (allowed: "
                             f"1-{MAX_SEGMENTS} segments, 2-{MAX_NODES} nodes)")
        full = key + (segments, nodes)
        if full not in self.curves:
            self.curves[full] = curves.ArcLengthCurve(*functions, segments=segments, nodes=nodes)
        return self.curves[full]

    def shape_function(self, spec):
        if not (isinstance(spec, list) and len(spec) == 3 and spec[2] in _ROLES):
            raise ValueError(f"{str(spec)[:60]} is not a shape function ({', '.join(_ROLES)})")
        key, functions = self._shape(spec, 3)
        for full, c in self.curves.items():  # the saved curve's own function, when decoded
            if full[:2] == key:
                return getattr(c, spec[2])
        return functions[_ROLES.index(spec[2])]


def fmu_state_to_bytes(cls, state):
    """``state`` as bytes: the header line (format, FMU class) and JSON of plain data."""
    body = json.dumps({k: encode(v) for k, v in state.items()}, separators=(",", ":"),
                      sort_keys=True)
    return _TAG + f"{cls.__name__}\n".encode() + body.encode()


def fmu_state_from_bytes(cls, data):
    """The state serialised by ``fmu_state_to_bytes`` of the same FMU class (ValueError
    otherwise, naming what is wrong); data only, see the module docstring."""
    data = bytes(data)
    where = f"cannot restore this FMU state into {cls.__name__}"
    if len(data) > MAX_BYTES:
        raise ValueError(f"{where}: it has {len(data)} bytes, more than the {MAX_BYTES} "
                         f"a state of these FMUs can take")
    head = _TAG + f"{cls.__name__}\n".encode()
    if not data.startswith(head):
        if data.startswith(_TAG):
            got = "a state of " + data[len(_TAG):].split(b"\n", 1)[0].decode("utf-8", "replace")[:60]
        elif data.startswith(_OLD_TAG):
            got = "of the pickle format before agv-cosim 0.2.0, which is no longer read"
        else:
            got = "not an agv-cosim FMU state"
        raise ValueError(f"{where}: it is {got}")
    try:
        body = json.loads(data[len(head):].decode("utf-8"))
        if not isinstance(body, dict):
            raise ValueError("its body is not an object")
        decoder = _Decoder()
        return {str(k): decoder.value(v) for k, v in body.items()}
    except (ValueError, RecursionError, UnicodeDecodeError) as e:
        raise ValueError(f"{where}: {e}") from None


def install(cls):
    """Give the FMU class ``cls`` these four methods (under pythonfmu's names)."""
    cls._get_fmu_state = get_fmu_state
    cls._set_fmu_state = set_fmu_state
    cls._fmu_state_to_bytes = classmethod(fmu_state_to_bytes)
    cls._fmu_state_from_bytes = classmethod(fmu_state_from_bytes)
    return cls

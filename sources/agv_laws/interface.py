"""The ``Var`` row: one FMU variable, declared once, with its start value and its bounds.

Each FMU file (sources/*.py) declares its interface as a tuple of ``Var`` rows at its top.
Everything about a variable follows from its row:

- the pythonfmu variable (causality, variability, ``initial``, "text [unit]" description):
  :func:`agv_laws.fmi_adapter.register`;
- the start value of a parameter (``start``) and 0.0 for every other variable:
  :func:`agv_laws.fmi_adapter.fmi2_slave`;
- the ranges a parameter must lie in, in four forms that cannot disagree:

  1. the Python check at fmi2ExitInitializationMode (:func:`check_parameters`, called by
     ``fmi2_slave``), whose refusal text is :func:`refusal` + ``", got <repr(value)>"``;
  2. ``RANGES`` of the FMU class (:func:`ranges`), written as ``min``/``max`` into the model
     description, together with a ``<Annotations><Tool name="agv-cosim"><Bounds .../>`` entry
     per bounded variable that says what FMI 2.0 cannot (``ANNOTATION``);
  3. the C check of the native twin: ``orchestrator/building/model_description.c_header``
     turns those entries into the table ``AGV_CHECKS`` of ``fmu_vars.h``, which the native
     runtime (sources/c/agv_fmu.c, ``check_ranges``) applies before the model's
     ``initialize`` and before its ``restored`` (a deserialised state);
  4. a generated row of the FMU's page (the ``min``/``max`` of the model description).

Adding a setting or a bound is one row (plus its test). The fields of a row:

``name``
    the FMI variable name (a Python identifier: it is the attribute of the slave and the
    ``VR_<name>`` of the C twin).
``kind``
    ``PARAMETER`` (fixed, set before initialisation), ``INPUT``, ``OUTPUT`` or ``LOCAL``.
``unit``
    the unit as the descriptions write it (``"m/s"``, ``"1"`` for dimensionless;
    orchestrator.building.model_description.base_units).
``text``
    the description (the unit is appended by ``register``).
``start``
    a parameter's start value (its type makes the variable an FMI Integer if ``int``, else a
    Real); None for the other kinds (they start at 0.0) or for a parameter whose class sets
    it in its own ``__init__``.
``ge``, ``gt``, ``le``, ``lt``
    the bounds of a parameter: ``value >= ge`` (closed) or ``value > gt`` (open) below,
    ``value <= le`` or ``value < lt`` above; None = no bound on that side. At most one of
    ``ge``/``gt`` and one of ``le``/``lt``.
``finite``
    whether the value must be finite (no +-inf); None (the default) = finite exactly when a
    bound is given. ``finite=False`` with a lower bound is a limit that may be "none":
    ``+inf`` (or ``params.NO_LIMIT``) passes. A parameter with neither bounds nor
    ``finite=True`` is not checked (not even for NaN); one that is checked refuses NaN.

FMI 2.0's ``min``/``max`` are inclusive, so an open bound is written as the ``min``/``max``
at the bound itself (``gt=0.0`` gives ``min="0.0"``, as ``ge=0.0`` does): the declared
range is the closure of the accepted one, and the annotation's ``minExclusive="true"`` /
``maxExclusive="true"`` says that the bound itself is refused too (``finite="true"``: +-inf
refused; ``refusal``: the text). FMI 3.0 writes its ``min``/``max`` the same way.
"""

import math
from typing import NamedTuple, Optional, Union

PARAMETER = "parameter"
INPUT = "input"
OUTPUT = "output"
LOCAL = "local"

Number = Union[int, float]

# Each kind as both FMI versions declare it: (causality, variability, initial), the names of
# their enum members (pythonfmu's Fmi2Causality, ..., pythonfmu3's Fmi3Causality, ...); initial
# None: not declared (the causality's default). An output the class lists in
# ``INITIAL_OUTPUTS`` is "calculated" instead (:func:`declaration`).
DECLARATIONS = {
    PARAMETER: ("parameter", "fixed", None),
    INPUT: ("input", "continuous", None),
    OUTPUT: ("output", "continuous", "exact"),
    LOCAL: ("local", "continuous", "exact"),
}

# the tool name of the per-variable annotation (model description, ScalarVariable/Annotations)
ANNOTATION_TOOL = "agv-cosim"
ANNOTATION = "Bounds"
# integer ranges of at most this many values are refused as "must be one of [...]"
_CHOICES = 10
# the words of a limit that may be "none" (finite=False with a lower bound only)
_NO_LIMIT = " (1.7976931348623157e+308 or inf = no limit)"


class Var(NamedTuple):
    """One variable of an FMU interface (the fields: this module's docstring)."""

    name: str
    kind: str
    unit: str
    text: str
    start: Optional[Number] = None
    ge: Optional[Number] = None
    gt: Optional[Number] = None
    le: Optional[Number] = None
    lt: Optional[Number] = None
    finite: Optional[bool] = None


def declaration(v, calculated=()):
    """``(causality, variability, initial)`` of ``Var`` ``v`` (:data:`DECLARATIONS`): an output
    named in ``calculated`` (the class's ``INITIAL_OUTPUTS``) is ``initial="calculated"``.
    ValueError for a kind that is none of the four."""
    try:
        causality, variability, initial = DECLARATIONS[v.kind]
    except KeyError:
        raise ValueError(f"unknown variable kind {v.kind!r} for {v.name}") from None
    if v.kind == OUTPUT and v.name in calculated:
        initial = "calculated"
    return causality, variability, initial


def lower(v):
    """``(bound, exclusive)`` of the lower bound of row ``v``, or None."""
    if v.ge is not None and v.gt is not None:
        raise ValueError(f"{v.name}: both ge and gt given")
    return (v.gt, True) if v.gt is not None else (v.ge, False) if v.ge is not None else None


def upper(v):
    """``(bound, exclusive)`` of the upper bound of row ``v``, or None."""
    if v.le is not None and v.lt is not None:
        raise ValueError(f"{v.name}: both le and lt given")
    return (v.lt, True) if v.lt is not None else (v.le, False) if v.le is not None else None


def must_be_finite(v):
    """Whether row ``v`` refuses +-inf (``finite``, or by default: it has a bound)."""
    if v.finite is not None:
        return v.finite
    return lower(v) is not None or upper(v) is not None


def checked(v):
    """Whether row ``v`` is a parameter with a check (a bound or ``finite``)."""
    return v.kind == PARAMETER and (must_be_finite(v) or lower(v) is not None
                                    or upper(v) is not None)


def within(v, value):
    """Whether ``value`` passes the check of row ``v`` (the C runtime's check_ranges too)."""
    value = float(value)
    if math.isnan(value) or (must_be_finite(v) and math.isinf(value)):
        return False
    lo, hi = lower(v), upper(v)
    if lo is not None and not (value > lo[0] if lo[1] else value >= lo[0]):
        return False
    if hi is not None and not (value < hi[0] if hi[1] else value <= hi[0]):
        return False
    return True


def _number(x):
    """A bound as the refusals write it: ``0`` for 0.0, ``1.5707963267948966`` as repr."""
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def refusal(v):
    """What row ``v`` requires, as the refusals say it: ``"k_soft must be finite and > 0
    m/s"``, ``"curve must be one of [1, 2, 3] (1 circle, 2 ellipse, 3 lemniscate)"`` (an
    Integer of at most 10 values, with the row's text); the check appends ``", got <repr of
    the value>"``."""
    unit = "" if v.unit == "1" else " " + v.unit
    lo, hi = lower(v), upper(v)
    integer = isinstance(v.start, int)
    if lo and hi:
        if integer and not lo[1] and not hi[1] and hi[0] - lo[0] < _CHOICES:
            choices = ", ".join(str(k) for k in range(lo[0], hi[0] + 1))
            what = f"one of [{choices}] ({v.text})"  # the text says what each one means
        else:
            what = (f"in {'(' if lo[1] else '['}{_number(lo[0])}, {_number(hi[0])}"
                    f"{')' if hi[1] else ']'}{unit}")
    elif lo or hi:
        bound, exclusive = lo or hi
        op = (">" if lo else "<") + ("" if exclusive else "=")
        what = f"{op} {_number(bound)}{unit}"
        if must_be_finite(v) and not integer:
            what = "finite and " + what
        elif lo and not integer:
            what += _NO_LIMIT
    else:
        what = "finite"
    return f"{v.name} must be {what}"


def check_parameters(obj, interface):
    """ValueError ``"<refusal>, got <repr>"`` for the first checked parameter of
    ``interface`` (in its order) whose value, the attribute of ``obj``, is out of range."""
    for v in interface:
        if checked(v):
            value = getattr(obj, v.name)
            if not within(v, value):
                raise ValueError(f"{refusal(v)}, got {value!r}")


def ranges(interface):
    """``{name: (min, max)}`` of the bounded parameters of ``interface`` (None = unbounded
    on that side): the inclusive ``min``/``max`` of the model description (an open bound at
    the bound itself, see the module docstring)."""
    out = {}
    for v in interface:
        lo, hi = lower(v), upper(v)
        if v.kind == PARAMETER and (lo or hi):
            out[v.name] = (lo[0] if lo else None, hi[0] if hi else None)
    return out


def annotation(v):
    """The attributes of row ``v``'s ``<Bounds>`` annotation (strings), or None if it has no
    check: ``finite``, ``minExclusive``, ``maxExclusive`` ("true"/"false") and ``refusal``."""
    if not checked(v):
        return None
    lo, hi = lower(v), upper(v)
    flag = {True: "true", False: "false"}
    return {"finite": flag[must_be_finite(v)], "minExclusive": flag[bool(lo and lo[1])],
            "maxExclusive": flag[bool(hi and hi[1])], "refusal": refusal(v)}

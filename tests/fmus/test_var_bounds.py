"""Each FMU parameter's bounds are declared once, in its ``Var`` row (issue #31, point 2).

For every bound of every row of every FMU (sources/*.py, agv_laws.interface), read here from
the row's own fields (``ge``/``gt``/``le``/``lt``/``finite``), not through the helpers that
turn rows into the other forms:

(a) the class's ``RANGES`` holds it;
(b) the model descriptions of both twins declare it as ``min``/``max`` (inclusive, FMI 2.0)
    with a ``<Bounds>`` annotation that says whether it is exclusive and whether +-inf is
    refused; a parameter without bounds has neither;
(c) the native twin's generated ``fmu_vars.h`` has the C check of it (``AGV_CHECKS``);
(d) both twins enforce it: the nearest value outside (the next double beyond a closed
    bound, the bound itself for an open one; one past an Integer bound) is refused at
    fmi2ExitInitializationMode by both with the same one-line text, the nearest value inside
    is accepted by both; +-inf is refused exactly where the row says the value is finite.
"""

import importlib
import math
import re
import zipfile
from xml.etree import ElementTree as ET

import pytest

from agv_laws.interface import PARAMETER
from agv_laws.plant import PlantParams
from orchestrator.cosim.fmi import FmuFile, Slave, extraction_for
from orchestrator.cosim.fmu_store import PYTHON_FMUS
from orchestrator.cosim.system import NATIVE_TWINS
from orchestrator.errors import FmuCallError

INT32 = (-2 ** 31, 2 ** 31 - 1)  # what fmi2SetInteger can carry


def _classes():
    out = {}
    for fmu, script in sorted(PYTHON_FMUS.items()):
        module = importlib.import_module(script[:-3])
        out[fmu] = getattr(module, fmu[:-4])
    return out


CLASSES = _classes()


def _bounds(v):
    """(lower, upper) of row ``v``, each ``(bound, exclusive)`` or None, from its fields."""
    lo = (v.gt, True) if v.gt is not None else (v.ge, False) if v.ge is not None else None
    hi = (v.lt, True) if v.lt is not None else (v.le, False) if v.le is not None else None
    return lo, hi


def _finite(v):
    lo, hi = _bounds(v)
    return v.finite if v.finite is not None else bool(lo or hi)


def _rows(fmu):
    return [v for v in CLASSES[fmu].INTERFACE if v.kind == PARAMETER]


CASES = [(fmu, v.name) for fmu in CLASSES for v in _rows(fmu)]


def _row(fmu, name):
    return next(v for v in _rows(fmu) if v.name == name)


def _xml_variable(path, name):
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    return next(sv for sv in root.iter("ScalarVariable") if sv.get("name") == name)


def _c_checks(path):
    """{name: (type, flags, min, max, text)} of AGV_CHECKS in the FMU's sources/fmu_vars.h."""
    with zipfile.ZipFile(path) as z:
        header = z.read("sources/fmu_vars.h").decode()
    table = header[header.index("#define AGV_CHECKS"):]
    rows = re.findall(r'\{VR_(\w+), (AGV_REAL|AGV_INTEGER), ([A-Z_ |0]+), (\S+), (\S+), "(.*)"\}', table)
    return {name: (t, set(flags.split(" | ")) - {"0"}, float(lo), float(hi), text)
            for name, t, flags, lo, hi, text in rows}


@pytest.mark.parametrize("fmu", sorted(CLASSES))
def test_every_start_value_is_inside_its_bounds(fmu):
    """The rows' start values pass their own checks (an FMU that refuses its defaults would
    refuse every run); the plant's PlantParams defaults are its rows' start values."""
    for v in _rows(fmu):
        assert v.start is not None, v.name
        lo, hi = _bounds(v)
        x = v.start
        assert not (lo and (x <= lo[0] if lo[1] else x < lo[0])), v.name
        assert not (hi and (x >= hi[0] if hi[1] else x > hi[0])), v.name
        assert not (_finite(v) and math.isinf(x)), v.name
    defaults = PlantParams()
    if fmu == "AgvPlant.fmu":
        for name in PlantParams.__dataclass_fields__:
            assert _row(fmu, name).start == getattr(defaults, name), name


@pytest.mark.parametrize("fmu, name", CASES)
def test_every_bound_reaches_ranges_model_descriptions_and_fmu_vars(fmu_dir, fmu, name):
    v = _row(fmu, name)
    lo, hi = _bounds(v)
    checked = bool(lo or hi) or _finite(v)
    # (a) RANGES
    expected = (lo[0] if lo else None, hi[0] if hi else None)
    assert CLASSES[fmu].RANGES.get(name, (None, None)) == expected
    # (b) both model descriptions: inclusive min/max at the bound, the annotation's flags
    for path in (fmu_dir / fmu, fmu_dir / NATIVE_TWINS[fmu]):
        sv = _xml_variable(path, name)
        typed = next(iter(sv))
        cast = int if typed.tag == "Integer" else float
        assert (typed.get("min") is not None and cast(typed.get("min"))) == (lo is not None and lo[0]), path
        assert (typed.get("max") is not None and cast(typed.get("max"))) == (hi is not None and hi[0]), path
        note = sv.find("Annotations/Tool[@name='agv-cosim']/Bounds")
        assert (note is not None) == checked, path
        if note is not None:
            assert note.get("minExclusive") == ("true" if lo and lo[1] else "false")
            assert note.get("maxExclusive") == ("true" if hi and hi[1] else "false")
            assert note.get("finite") == ("true" if _finite(v) else "false")
            assert note.get("refusal", "").startswith(f"{name} must be ")
    # (c) the native twin's generated check
    checks = _c_checks(fmu_dir / NATIVE_TWINS[fmu])
    assert (name in checks) == checked
    if checked:
        t, flags, cmin, cmax, text = checks[name]
        assert t == ("AGV_INTEGER" if isinstance(v.start, int) else "AGV_REAL")
        want = {"AGV_FINITE"} if _finite(v) else set()
        if lo:
            want |= {"AGV_MIN"} | ({"AGV_MIN_OPEN"} if lo[1] else set())
            assert cmin == lo[0]
        if hi:
            want |= {"AGV_MAX"} | ({"AGV_MAX_OPEN"} if hi[1] else set())
            assert cmax == hi[0]
        assert flags == want
        assert text == note.get("refusal")


def _initialise(path, name, integer, value):
    """None if the FMU at ``path`` initialises with parameter ``name`` = ``value``, else
    (status, log line) of its refusal."""
    f = FmuFile(str(path))
    s = Slave("b", f, extraction_for(f))
    try:
        vr = f.variables[name].valueReference
        s.call("setupExperiment", None, 0.0, 1.0)
        s.call("setInteger" if integer else "setReal", [vr], [value])
        s.call("enterInitializationMode")
        try:
            s.call("exitInitializationMode")
        except FmuCallError as e:
            return e.status, e.log
        s.initialized = True
        return None
    finally:
        s.free()


def _probes(v):
    """[(value, accepted?)]: the nearest values on either side of each bound, and +-inf."""
    lo, hi = _bounds(v)
    integer = isinstance(v.start, int)
    out = []
    for bound, side in ((lo, -1), (hi, +1)):  # side: where "outside" lies
        if bound is None:
            continue
        b, exclusive = bound
        if integer:
            outside, inside = b + side, b
        elif exclusive:
            outside, inside = b, math.nextafter(b, -side * math.inf)
        else:
            outside, inside = math.nextafter(b, side * math.inf), b
        if not integer or INT32[0] <= outside <= INT32[1]:
            out.append((outside, False))
        out.append((inside, True))
    if not integer and (lo or hi or _finite(v)):
        for inf in (math.inf, -math.inf):
            beyond = (lo and inf < 0) or (hi and inf > 0)
            out.append((inf, not _finite(v) and not beyond))
        out.append((math.nan, False))
    return out


# found by this test, not fixed here (the bounds say "> 0", the law needs more): at the
# nearest double above 0 the Python planner raises at initialisation (fmi2Fatal: a_lem
# "float division by zero", omega_v "cannot convert float NaN to integer"), its C twin
# accepts and computes with inf/NaN; a_cir, a_eli, b_eli are not reached with curve = 3
@pytest.mark.parametrize("fmu, name", [c for c in CASES if _probes(_row(*c))])
def test_both_twins_refuse_just_outside_and_accept_just_inside(fmu_dir, fmu, name):
    v = _row(fmu, name)
    integer = isinstance(v.start, int)
    for value, accepted in _probes(v):
        py = _initialise(fmu_dir / fmu, name, integer, value)
        c = _initialise(fmu_dir / NATIVE_TWINS[fmu], name, integer, value)
        if accepted:
            assert py is None and c is None, (value, py, c)
        else:
            assert py is not None and c is not None, (value, py, c)
            assert c[0] == "fmi2Error" and py[0] in ("fmi2Error", "fmi2Fatal")
            assert c[1] == py[1] and c[1].startswith(f"{name} must be "), (value, py, c)
            assert c[1].endswith(f", got {value!r}"), c[1]

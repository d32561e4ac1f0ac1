"""FMI metadata of the built FMUs, and the native twins' interfaces generated from it.

- ``add_metadata(xml)``: what pythonfmu 0.7.0 cannot declare, added to a pythonfmu
  modelDescription.xml at build time: ``<UnitDefinitions>`` (every unit in SI base units)
  and ``unit="..."`` on every Real variable, taken from the "[unit]" that ends each
  variable's description (agv_laws.fmi_adapter.register writes it), ``displayUnit="deg"``
  (``deg/s``) on angles (angular rates), and a
  ``<DefaultExperiment>`` (0 to 40 s at 1 ms, the Figure 2 run).
- ``native_description(xml, model_identifier, sources)``: the model description of a
  native (C) twin: the Python FMU's, with its own modelName, modelIdentifier and GUID and
  ``needsExecutionTool="false"``; variables, units, structure and experiment are copied,
  so the twin's interface is the Python FMU's by construction.
- ``build_description(model_identifier, sources)``: FMI 3.0's ``sources/buildDescription.xml``
  of a native twin (its FMI 3.0 model description: orchestrator.building.build_c3).
- ``c_header(xml)``: ``fmu_vars.h`` for the native runtime (sources/c/agv_fmu.h), from an FMI
  2.0 or 3.0 model description: the FMI version, the GUID (instantiation token),
  one ``VR_<name>`` per value reference, the variable table with the start values and the
  range checks ``AGV_CHECKS``: one row per parameter with a ``<Bounds>`` annotation (its
  ``min``/``max``, the annotation's ``finite``, ``minExclusive``, ``maxExclusive`` and
  ``refusal``; written by agv_laws.fmi_adapter from the FMU's ``Var`` rows,
  agv_laws.interface), which the runtime applies before the model's initialize and restored.

A change of a Python FMU's interface therefore reaches its native twin at the next build
(``orchestrator.building.build_c`` hashes ``interface_key`` of the Python FMU).
"""

import math
import re
import uuid
import xml.etree.ElementTree as ET

from orchestrator.errors import BuildError

# DefaultExperiment of every FMU: the paper's 40 s run at the 1 ms communication step
# (orchestrator.cosim.system.System's defaults).
DEFAULT_EXPERIMENT = {"startTime": "0", "stopTime": "40", "stepSize": "0.001"}

# SI base-unit exponents (FMI 2.0 <BaseUnit> attributes) of the symbols the descriptions use
_SYMBOLS = {
    "kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "A": {"A": 1}, "K": {"K": 1},
    "mol": {"mol": 1}, "cd": {"cd": 1}, "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
}
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")  # FMI 2.0 attribute order
# how tools show a unit: FMI 2.0 <DisplayUnit> (value_display = factor*value + offset)
DISPLAY_UNITS = {"rad": ("deg", 180.0 / math.pi), "rad/s": ("deg/s", 180.0 / math.pi)}
_FACTOR = re.compile(r"([A-Za-z]+)(-?\d+)?")
_UNIT_IN_DESCRIPTION = re.compile(r"\[([^\[\]]+)\]\s*$")
# the native twins' GUIDs: name-based (RFC 4122 version 5) on the model identifier and the
# interface, so the same interface always gives the same GUID and any change a new one
_GUID_NAMESPACE = uuid.UUID("6f3a1c52-3b0e-5d7a-9c41-a9f2d2c3e001")


def base_units(unit):
    """SI base-unit exponents of ``unit`` written as in the descriptions: symbols joined by
    '.', integer powers as a suffix (``m2``, ``s-1``), at most one '/' whose right side may
    be parenthesised (``rad/(s2.m)``), ``1`` for dimensionless. BuildError if unknown."""
    def side(text, sign, exps):
        text = text.strip()
        if text.startswith("(") and text.endswith(")"):
            text = text[1:-1]
        if text == "1":
            return
        for factor in text.split("."):
            m = _FACTOR.fullmatch(factor)
            if not m or m.group(1) not in _SYMBOLS:
                raise BuildError(f"unit {unit!r}: unknown factor {factor!r}")
            power = int(m.group(2) or 1) * sign
            for base, e in _SYMBOLS[m.group(1)].items():
                exps[base] = exps.get(base, 0) + e * power
    num, slash, den = unit.partition("/")
    if "/" in den:
        raise BuildError(f"unit {unit!r}: more than one '/'")
    exps = {}
    side(num, 1, exps)
    if slash:
        side(den, -1, exps)
    return {b: exps[b] for b in BASE_UNITS if exps.get(b)}


def description_unit(description):
    """The unit at the end of a description, "... [m/s]" -> "m/s" (None without one)."""
    m = _UNIT_IN_DESCRIPTION.search(description or "")
    return m.group(1).strip() if m else None


def _child_index(root, names):
    """Index after the last child of ``root`` whose tag is in ``names`` (0 if none)."""
    idx = 0
    for i, child in enumerate(root):
        if child.tag in names:
            idx = i + 1
    return idx


def add_metadata(xml_bytes, python_host=None):
    """The pythonfmu model description ``xml_bytes`` with UnitDefinitions, a unit on every
    Real variable and the DefaultExperiment (bytes). BuildError if a Real variable has no
    "[unit]" in its description. ``python_host``: ``{"cpython": "3.11", "requiresPython":
    ">=3.11"}``, written as ``<VendorAnnotations><Tool name="agv-cosim"><PythonHost .../>``
    (what the master checks before loading: orchestrator.cosim.binaries.check_python_host)."""
    root = ET.fromstring(xml_bytes)
    check_unique_references(root)
    units = {}
    for sv in root.iter("ScalarVariable"):
        real = sv.find("Real")
        if real is None:
            continue
        unit = description_unit(sv.get("description"))
        if unit is None:
            raise BuildError(f"{root.get('modelName')}: variable {sv.get('name')} has no [unit] "
                             "at the end of its description")
        units[unit] = base_units(unit)
        real.set("unit", unit)
    for tag in ("UnitDefinitions", "DefaultExperiment", "VendorAnnotations"):
        for old in root.findall(tag):
            root.remove(old)
    defs = ET.Element("UnitDefinitions")
    for name in sorted(units):
        u = ET.SubElement(defs, "Unit", name=name)
        ET.SubElement(u, "BaseUnit", {k: str(v) for k, v in units[name].items()})
        if name in DISPLAY_UNITS:
            display, factor = DISPLAY_UNITS[name]
            ET.SubElement(u, "DisplayUnit", name=display, factor=repr(factor))
    for sv in root.iter("ScalarVariable"):  # angles shown in degrees (values stay SI)
        real = sv.find("Real")
        if real is not None and real.get("unit") in DISPLAY_UNITS:
            real.set("displayUnit", DISPLAY_UNITS[real.get("unit")][0])
    # FMI 2.0 order: ModelExchange, CoSimulation, UnitDefinitions, TypeDefinitions,
    # LogCategories, DefaultExperiment, VendorAnnotations, ModelVariables, ModelStructure
    root.insert(_child_index(root, ("ModelExchange", "CoSimulation")), defs)
    root.insert(_child_index(root, ("ModelExchange", "CoSimulation", "UnitDefinitions",
                                    "TypeDefinitions", "LogCategories")),
                ET.Element("DefaultExperiment", DEFAULT_EXPERIMENT))
    if python_host:
        vendor = ET.Element("VendorAnnotations")
        ET.SubElement(ET.SubElement(vendor, "Tool", name="agv-cosim"), "PythonHost", python_host)
        root.insert(_child_index(root, ("ModelExchange", "CoSimulation", "UnitDefinitions",
                                        "TypeDefinitions", "LogCategories",
                                        "DefaultExperiment")), vendor)
    return _serialise(root)


def check_unique_references(root):
    """BuildError unless every variable of the model description ``root`` (an Element) has a
    value reference of its own within its type, read-only variables (outputs, calculated
    parameters, locals) included: the project's FMUs declare no aliases (FMI 2.0 allows them,
    and the master accepts them among read-only variables of foreign FMUs), so a value
    reference names one variable in every tool. The native twins take these references."""
    seen = {}
    for sv in root.iter("ScalarVariable"):
        kind = next((c.tag for c in sv if c.tag in ("Real", "Integer", "Boolean", "String",
                                                      "Enumeration")), None)
        key = (kind, sv.get("valueReference"))
        if key in seen:
            raise BuildError(f"{root.get('modelName')}: variables {seen[key]!r} and "
                             f"{sv.get('name')!r} share the {kind} value reference {key[1]}; "
                             "each variable needs its own")
        seen[key] = sv.get("name")


def _serialise(root):
    ET.indent(root, space="\t")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


_IDENTITY = re.compile(rb'\s(?:guid|instantiationToken|generationDateAndTime)="[^"]*"')


def interface_key(xml_bytes):
    """The model description without what changes at every pythonfmu build (its GUID or
    instantiation token and generation date): what a native twin is generated from, so its
    GUID and build hash."""
    head, sep, rest = xml_bytes.partition(b">")  # the XML declaration ...
    head2, sep2, rest2 = rest.partition(b">")   # ... and the root element's start tag
    return (head + sep + _IDENTITY.sub(b"", head2) + sep2 + rest2).decode("utf-8")


def native_description(xml_bytes, model_identifier, sources):
    """The model description (bytes) of the native twin ``model_identifier`` of the Python
    FMU whose (post-processed) model description is ``xml_bytes``; ``sources``: the C file
    names listed in <SourceFiles>."""
    root = ET.fromstring(xml_bytes)
    guid = str(uuid.uuid5(_GUID_NAMESPACE, model_identifier + "\n" + interface_key(xml_bytes)))
    attrib = dict(root.attrib)
    attrib.pop("generationDateAndTime", None)  # same sources, same bytes
    attrib.update(modelName=model_identifier, guid=guid,
                  generationTool="agv-cosim build_c (native C, no Python)",
                  description=(attrib.get("description", "") + ", native C").lstrip(", "))
    root.attrib.clear()
    root.attrib.update(attrib)
    for old in root.findall("ModelExchange") + root.findall("CoSimulation") + \
            root.findall("VendorAnnotations"):  # no Python host needed
        root.remove(old)
    cs = ET.Element("CoSimulation", {
        "modelIdentifier": model_identifier, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true", "canNotUseMemoryManagementFunctions": "true"})
    files = ET.SubElement(cs, "SourceFiles")
    for name in sources:
        ET.SubElement(files, "File", name=name)
    root.insert(0, cs)
    return _serialise(root)


def build_description(model_identifier, sources):
    """``sources/buildDescription.xml`` (bytes) of an FMI 3.0 native twin: the C files
    ``sources`` (in ``sources/`` with the headers, C99, no definitions needed)."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    config = ET.SubElement(root, "BuildConfiguration", modelIdentifier=model_identifier)
    files = ET.SubElement(config, "SourceFileSet", language="C99")
    for name in sources:
        ET.SubElement(files, "SourceFile", name=name)
    ET.SubElement(files, "IncludeDirectory", name=".")
    return _serialise(root)


_C_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_CAUSALITY = {"parameter": "AGV_PARAMETER", "input": "AGV_INPUT", "output": "AGV_OUTPUT",
              "local": "AGV_LOCAL", "calculated": "AGV_CALCULATED", "independent": "AGV_INDEPENDENT"}
_FMI3_KINDS = {"Float64": "Real", "Int32": "Integer"}  # the runtime's two types, FMI 3.0's names


def _c_double(text):
    x = float(text)
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    if math.isnan(x):
        return "NAN"
    return repr(x)  # the shortest text that reads back as the same double, in C as in Python


BOUNDS_PATH = "Annotations/Tool[@name='agv-cosim']/Bounds"  # agv_laws.interface.ANNOTATION
BOUNDS3_PATH = "Annotations/Annotation[@type='agv-cosim']/Bounds"  # the same, FMI 3.0 (fmi3.py)


def _variables(root):
    """``(variable, kind, typed, bounds)`` of every variable of the FMI 2.0 or 3.0 model
    description ``root``: the element with name, value reference and causality, "Real",
    "Integer" or None (another type), the element with start, min and max, and the
    ``<Bounds>`` annotation or None."""
    if root.get("fmiVersion", "").startswith("3."):
        for v in root.find("ModelVariables"):
            yield v, _FMI3_KINDS.get(v.tag), v, v.find(BOUNDS3_PATH)
        return
    for sv in root.iter("ScalarVariable"):
        typed = next((sv.find(t) for t in ("Real", "Integer") if sv.find(t) is not None), None)
        yield sv, None if typed is None else typed.tag, typed, sv.find(BOUNDS_PATH)


def _c_string(text):
    """``text`` as a C string literal (printable ASCII; backslash and quote escaped)."""
    if not all(" " <= ch <= "~" for ch in text):
        raise BuildError(f"refusal text {text!r} is not printable ASCII")
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def c_checks(root, source_name):
    """The rows of ``AGV_CHECKS`` (C initialisers) of the model description ``root``: one
    per variable with a ``<Bounds>`` annotation, in value-reference order (the order of the
    Python FMU's checks: its rows)."""
    rows = []
    for sv, kind, typed, bounds in _variables(root):
        if bounds is None:
            continue
        name = sv.get("name")
        if kind is None or sv.get("causality") != "parameter":
            raise BuildError(f"{source_name}: variable {name!r} has bounds but is no Real or "
                             "Integer parameter")
        flags = []
        if bounds.get("finite") == "true":
            flags.append("AGV_FINITE")
        for attr, flag in (("min", "AGV_MIN"), ("max", "AGV_MAX")):
            if typed.get(attr) is not None:
                flags.append(flag)
                if bounds.get(attr + "Exclusive") == "true":
                    flags.append(flag + "_OPEN")
            elif bounds.get(attr + "Exclusive") == "true":
                raise BuildError(f"{source_name}: variable {name!r} has an exclusive {attr} "
                                 f"but no {attr}")
        t = "AGV_REAL" if kind == "Real" else "AGV_INTEGER"
        lo, hi = (_c_double(typed.get(a, "0")) for a in ("min", "max"))
        rows.append(f"    {{VR_{name}, {t}, {' | '.join(flags) or '0'}, {lo}, {hi}, "
                    f"{_c_string(bounds.get('refusal', ''))}}}, \\")
    return rows


_DERIVATIVE = re.compile(r"der\(([A-Za-z_][A-Za-z0-9_]*)\)")


def _c_name(name):
    """The C name of the variable ``name`` in ``fmu_vars.h``: ``der(<x>)``, a state's
    derivative, is ``der_<x>``; any other name is its own."""
    m = _DERIVATIVE.fullmatch(name)
    return f"der_{m.group(1)}" if m else name


def _continuous_states(root, rows, source_name):
    """The value references of the continuous states of the model description ``root`` and
    of their derivatives, in its order (its ModelStructure's ContinuousStateDerivative
    elements; empty without Model Exchange); BuildError for a derivative that is not a
    Float64 local of a Float64 variable."""
    structure = root.find("ModelStructure")
    if structure is None or root.find("ModelExchange") is None:
        return [], []
    derivative_of = {int(v.get("valueReference")): v.get("derivative") for v in root.find("ModelVariables")}
    states, derivatives = [], []
    for d in structure.iter("ContinuousStateDerivative"):
        vr = int(d.get("valueReference"))
        of = derivative_of.get(vr)
        if vr not in rows or rows[vr][1] != "Real" or rows[vr][2] != "local" or of is None \
                or int(of) not in rows or rows[int(of)][1] != "Real":
            raise BuildError(f"{source_name}: ContinuousStateDerivative {vr} is not the Float64 "
                             "local derivative of a Float64 variable")
        states.append(int(of))
        derivatives.append(vr)
    return states, derivatives


def _event_indicators(root, rows, source_name):
    """The value references of the event indicators of the model description ``root``, in
    its order (its ModelStructure's EventIndicator elements; empty without Model Exchange);
    BuildError for one that is not a Float64 local."""
    structure = root.find("ModelStructure")
    if structure is None or root.find("ModelExchange") is None:
        return []
    out = []
    for u in structure.iter("EventIndicator"):
        vr = int(u.get("valueReference"))
        if vr not in rows or rows[vr][1] != "Real" or rows[vr][2] != "local":
            raise BuildError(f"{source_name}: EventIndicator {vr} is not a Float64 local")
        out.append(vr)
    return out


def c_header(xml_bytes, source_name):
    """``fmu_vars.h`` (text) for the native runtime, from the model description ``xml_bytes``
    (the native one, FMI 2.0 or 3.0: its GUID or instantiation token is the one the binary
    checks; FMI 3.0's ``time`` becomes ``AGV_VR_TIME``)."""
    root = ET.fromstring(xml_bytes)
    fmi3 = root.get("fmiVersion", "").startswith("3.")
    rows = {}
    for sv, kind, typed, _ in _variables(root):
        name, vr = sv.get("name"), int(sv.get("valueReference"))
        if kind is None or not _C_NAME.fullmatch(_c_name(name)) or vr in rows:
            raise BuildError(f"{source_name}: variable {name!r} (value reference {vr}) cannot be "
                             "mapped to C (only Real and Integer (Float64 and Int32) variables "
                             "with C names and distinct value references are supported)")
        causality = sv.get("causality", "local")
        if causality not in _CAUSALITY:
            raise BuildError(f"{source_name}: variable {name!r} has causality {causality!r}")
        if causality == "output" and sv.get("initial") == "calculated":
            causality = "calculated"  # computed at initialisation: no start value to set
        if causality == "independent" and not (fmi3 and kind == "Real"):
            raise BuildError(f"{source_name}: variable {name!r}: an independent variable is FMI "
                             "3.0's Float64 time only")
        rows[vr] = (name, kind, causality, typed.get("start", "0"), sv.get("description", ""))
    states, derivatives = _continuous_states(root, rows, source_name)
    indicators = _event_indicators(root, rows, source_name)
    n = max(rows) + 1 if rows else 1
    lines = [
        f"/* fmu_vars.h of {root.get('modelName')}: generated from {source_name} by",
        " * orchestrator/building/model_description.py at build time. Do not edit. */",
        "#ifndef AGV_FMU_VARS_H", "#define AGV_FMU_VARS_H", "#include <math.h>", "",
        f"#define AGV_FMI_VERSION {3 if fmi3 else 2}",
        f"/* the {'instantiation token' if fmi3 else 'GUID'}: the binary's own model description's */",
        f'#define AGV_GUID "{root.get("instantiationToken" if fmi3 else "guid")}"',
        f'#define AGV_MODEL_IDENTIFIER "{root.find("CoSimulation").get("modelIdentifier")}"',
        f"#define AGV_N_VARS {n}", "",
    ]
    independent = [vr for vr in rows if rows[vr][2] == "independent"]
    if fmi3 and len(independent) != 1:
        raise BuildError(f"{source_name}: an FMI 3.0 model description needs one independent "
                         f"variable (time), found {len(independent)}")
    if independent:  # time: the end of the last step (agv_fmu.c)
        lines += [f"#define AGV_VR_TIME {independent[0]}", ""]
    lines += ["enum agv_value_reference {"]
    for vr in sorted(rows):
        name, kind, causality, start, desc = rows[vr]
        lines.append(f"    VR_{_c_name(name)} = {vr}, /* {kind} {causality}: {desc.replace('*/', '* /')} */")
    lines += ["};", "", "/* AGV_HAS_<name>: which variables this interface has (a model file may serve",
              " * interfaces with and without a variable: #ifdef AGV_HAS_<name>) */"]
    lines += [f"#define AGV_HAS_{_c_name(rows[vr][0])} 1" for vr in sorted(rows)]
    lines += ["", "/* Model Exchange (FMI 3.0): the continuous states, in the model description's order",
              " * (its ContinuousStateDerivative elements), and their derivatives; none: 0 */",
              f"#define AGV_N_STATES {len(states)}"]
    if states:
        lines += [f"#define AGV_STATES {{{', '.join(f'VR_{_c_name(rows[v][0])}' for v in states)}}}",
                  f"#define AGV_DERIVATIVES {{{', '.join(f'VR_{_c_name(rows[v][0])}' for v in derivatives)}}}",
                  f"#define AGV_FIRST_DERIVATIVE {min(derivatives)}",
                  f"#define AGV_LAST_DERIVATIVE {max(derivatives)}"]
    lines += ["/* its event indicators, in the model description's order (its EventIndicator",
              " * elements); none: 0 */", f"#define AGV_N_EVENT_INDICATORS {len(indicators)}"]
    if indicators:
        lines += [f"#define AGV_EVENT_INDICATORS {{{', '.join(f'VR_{_c_name(rows[v][0])}' for v in indicators)}}}",
                  f"#define AGV_FIRST_EVENT_INDICATOR {min(indicators)}",
                  f"#define AGV_LAST_EVENT_INDICATOR {max(indicators)}"]
    lines += ["", "#define AGV_VARIABLES { \\"]
    for vr in range(n):
        if vr in rows:
            name, kind, causality, start, _ = rows[vr]
            t = "AGV_REAL" if kind == "Real" else "AGV_INTEGER"
            lines.append(f'    {{"{name}", {t}, {_CAUSALITY[causality]}, {_c_double(start)}}}, \\')
        else:
            lines.append("    {0, 0, 0, 0.0}, \\")
    lines += ["}", "", "/* the range checks of the parameters (agv_check, agv_fmu.h), from the Bounds",
              " * annotations of the model description; the runtime's check_ranges applies them",
              " * in this order, before the model's initialize and restored */",
              "#define AGV_CHECKS { \\"]
    lines += c_checks(root, source_name)
    lines += ["    {0, 0, 0, 0.0, 0.0, NULL} \\", "}", "", "#endif", ""]
    return "\n".join(lines)

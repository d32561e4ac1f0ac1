"""The FMI 3.0 versions of the Python FMUs (issue #32): ``fmus/fmi3/<Name>.fmu``.

Nothing about a block is written twice. For each FMU of ``sources/`` the build

1. derives the FMI 3.0 script from the block's own script (:func:`fmi3_script`): the same
   file with its two pythonfmu lines, ``from pythonfmu import Fmi2Slave`` and
   ``class <Name>(Fmi2Slave):``, on pythonfmu3's ``Fmi3Slave`` instead (the adapters,
   ``agv_laws.fmi_adapter`` and ``agv_laws.fmi3``, turn the same ``Var`` rows and the same
   class into FMI 3.0 variables). It is named ``<script>_fmi3.py``, so that an FMI 2.0 and an
   FMI 3.0 FMU of one block can run in one Python interpreter (each imports its own module);
2. builds it with pythonfmu3 (pinned in pyproject.toml) with the same capability flags as the
   FMI 2.0 build;
3. writes its modelDescription.xml by translating the FMI 2.0 FMU's post-processed one
   (:func:`fmi3_description`): Float64 for Real, Int32 for Integer, the same names, value
   references, units and display units, min/max, causality, variability, initial, start
   values, descriptions, bounds annotations, dependencies, default experiment and Python-host
   annotation, plus
   the independent variable ``time`` FMI 3.0 requires; it checks that every value reference
   is the one pythonfmu3's own description (what the Python code registers) gives;
4. adds the FMI 2.0 FMU's documentation page, retitled.

The FMI 3.0 FMUs are therefore built after, and from, the FMI 2.0 ones in ``fmus/``; their
source hash covers the FMI 2.0 FMU's and this build's own files and pythonfmu3's version.

With a C compiler, the FMU's x86_64-linux binary is then the fixed-parameter guard
``sources/c/hosts/pythonfmu3_guard.c`` (the FMI 3.0 counterpart of
:mod:`orchestrator.building.guard`: pythonfmu3 0.3.4, like pythonfmu 0.7.0, reports every
Python exception as fmi3Fatal, so the guard refuses a write to a fixed parameter after
initialisation with fmi3Error before it reaches Python), with pythonfmu3's binary beside it as
``<id>_pythonfmu.so``; its table is generated from the FMI 3.0 model description
(:func:`guard_table`). Without a compiler, or for the x86_64-windows binary, the refusal is
fmi3Fatal. The native twins' FMI 3.0 versions: :mod:`orchestrator.building.build_c3`.
docs/fmi3.md says what a host sees.
"""

import functools
import hashlib
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from orchestrator.building import build_c, documentation, guard
from orchestrator.cosim.fmu_store import LAWS, PYTHON_FMUS, install, intact, manifest
from orchestrator.errors import BuildError
from orchestrator.paths import FMU_DIR, SOURCES_DIR, require_checkout
from orchestrator.toolchain import compile_bounded, compiler_version, first_error

FMI3_DIR = FMU_DIR / "fmi3"
PLATFORM = "x86_64-linux"  # FMI 3.0's name of linux64
SUFFIX = "_fmi3"  # of the derived script's module name
_IMPORT = re.compile(r"^from pythonfmu import Fmi2Slave$", re.M)
_CLASS = re.compile(r"^class (\w+)\(Fmi2Slave\):$", re.M)
_TYPES = {"Real": "Float64", "Integer": "Int32"}
# FMI 2.0 CoSimulation attributes with the same meaning in FMI 3.0 (State: capital S)
_CAPABILITIES = {"needsExecutionTool": "needsExecutionTool",
                 "canHandleVariableCommunicationStepSize": "canHandleVariableCommunicationStepSize",
                 "canBeInstantiatedOnlyOncePerProcess": "canBeInstantiatedOnlyOncePerProcess",
                 "canGetAndSetFMUstate": "canGetAndSetFMUState",
                 "canSerializeFMUstate": "canSerializeFMUState"}
GUARD_SOURCE = build_c.C_SOURCES / "hosts" / "pythonfmu3_guard.c"
GUARD_TYPES = ("Float64", "Int32", "Int64", "UInt64", "Boolean", "String")  # the guard's tables
ANNOTATION = "agv-cosim"  # <Annotations><Annotation type=...>: the FMI 2.0 VendorAnnotations Tool


def fmi3_script(text, where):
    """The FMI 3.0 script (str) derived from the FMU script ``text``; BuildError unless it has
    exactly one of each of the two pythonfmu lines (see the module docstring)."""
    if len(_IMPORT.findall(text)) != 1 or len(_CLASS.findall(text)) != 1:
        raise BuildError(f"{where}: the FMI 3.0 build needs exactly one line "
                         "'from pythonfmu import Fmi2Slave' and one 'class <Name>(Fmi2Slave):'")
    text = _IMPORT.sub("from pythonfmu3 import Fmi3Slave", text)
    return _CLASS.sub(r"class \1(Fmi3Slave):", text)


def _fmi3_variable(sv):
    """The FMI 3.0 variable element of the FMI 2.0 ScalarVariable ``sv``."""
    typed = next(iter(sv))
    if typed.tag not in _TYPES:
        raise BuildError(f"variable {sv.get('name')!r}: type {typed.tag} has no FMI 3.0 mapping here")
    attrib = {k: sv.get(k) for k in ("name", "valueReference", "description", "causality",
                                     "variability", "initial") if sv.get(k) is not None}
    for k in ("start", "min", "max", "unit", "displayUnit"):
        if typed.get(k) is not None:
            attrib[k] = typed.get(k)
    var = ET.Element(_TYPES[typed.tag], attrib)
    tools = sv.findall(f"Annotations/Tool[@name='{ANNOTATION}']")  # the bounds of the rows
    if tools:
        annotations = ET.SubElement(var, "Annotations")
        for tool in tools:
            ET.SubElement(annotations, "Annotation", type=ANNOTATION).extend(list(tool))
    return var


def fmi3_description(fmi2_xml, pythonfmu3_xml):
    """The FMI 3.0 model description (bytes) of a block, from its FMI 2.0 one (post-processed,
    bytes) and pythonfmu3's (bytes: the instantiation token, the log categories and the value
    references its Python code registers, which must be the FMI 2.0 ones)."""
    py3 = ET.fromstring(pythonfmu3_xml)
    registered = {v.get("name"): v.get("valueReference") for v in py3.find("ModelVariables")}
    return translate(fmi2_xml, token=py3.get("instantiationToken"),
                     tool=py3.get("generationTool"),  # "PythonFMU3 <version>": read by the master
                     date=py3.get("generationDateAndTime"), categories=py3.find("LogCategories"),
                     registered=registered,
                     model_exchange=py3 if py3.find("ModelExchange") is not None else None)


def translate(fmi2_xml, *, token, tool, date=None, categories=None, registered=None,
              model_exchange=None):
    """The FMI 3.0 model description (bytes) translated from the FMI 2.0 one ``fmi2_xml`` (see
    the module docstring), with the instantiation ``token``, the generation ``tool`` and
    ``date``, the ``LogCategories`` element ``categories`` and, ``registered`` (name -> value
    reference, ``time`` included), the value references the FMU's code registers (BuildError
    where one differs); without it ``time`` takes the reference after the others. With
    ``model_exchange`` (pythonfmu3's description of a class that declares Model Exchange,
    :mod:`agv_laws.fmi3.model_exchange`; for a native twin its Python twin's FMI 3.0 model
    description, which has them), also the ``<ModelExchange>`` element, its derivatives and
    event indicators (with the value references there) and their ModelStructure elements."""
    old = ET.fromstring(fmi2_xml)
    name = old.get("modelName")
    attrib = {"fmiVersion": "3.0", "modelName": name, "instantiationToken": token}
    for k in ("description", "author", "version", "copyright", "license"):
        if old.get(k) is not None:
            attrib[k] = old.get(k)
    attrib["generationTool"] = tool
    if date is not None:
        attrib["generationDateAndTime"] = date
    attrib["variableNamingConvention"] = old.get("variableNamingConvention", "flat")
    root = ET.Element("fmiModelDescription", attrib)
    cs2 = old.find("CoSimulation")
    cs = {"modelIdentifier": cs2.get("modelIdentifier")}
    cs.update({new: cs2.get(k) for k, new in _CAPABILITIES.items() if cs2.get(k) is not None})
    cs.update(providesIntermediateUpdate="false", canReturnEarlyAfterIntermediateUpdate="false",
              hasEventMode="false")
    me = model_exchange is not None  # the class declares it (agv_laws.fmi3.model_exchange)
    if me:
        common = ("modelIdentifier", "needsExecutionTool", "canBeInstantiatedOnlyOncePerProcess",
                  "canGetAndSetFMUState", "canSerializeFMUState")
        ET.SubElement(root, "ModelExchange", {k: cs[k] for k in common if k in cs},
                      needsCompletedIntegratorStep="false")
    ET.SubElement(root, "CoSimulation", cs)
    units = old.find("UnitDefinitions")
    if units is None:
        units = ET.Element("UnitDefinitions")
    if units.find("Unit[@name='s']") is None:  # the unit of time
        ET.SubElement(ET.SubElement(units, "Unit", name="s"), "BaseUnit", s="1")
        units[:] = sorted(units, key=lambda u: u.get("name"))
    root.append(units)  # <Unit name><BaseUnit .../><DisplayUnit name factor/>: as in FMI 2.0
    if categories is not None:
        root.append(categories)
    if old.find("DefaultExperiment") is not None:
        root.append(old.find("DefaultExperiment"))
    variables = ET.SubElement(root, "ModelVariables")
    index = {}  # FMI 2.0 index (1-based) -> value reference
    svs = list(old.find("ModelVariables"))
    computed = registered is None
    if computed:
        registered = {sv.get("name"): sv.get("valueReference") for sv in svs}
        registered["time"] = str(1 + max((int(v) for v in registered.values()), default=-1))
    for i, sv in enumerate(svs, start=1):
        if registered.get(sv.get("name")) != sv.get("valueReference"):
            raise BuildError(f"{name}: variable {sv.get('name')!r} has value reference "
                             f"{registered.get(sv.get('name'))} in the FMI 3.0 code, "
                             f"{sv.get('valueReference')} in the FMI 2.0 FMU")
        index[str(i)] = sv.get("valueReference")
        variables.append(_fmi3_variable(sv))
    me_vars = _me_variables(model_exchange) if me else []
    if computed:  # the derivatives keep the value references the Python FMU registers
        registered.update((v.get("name"), v.get("valueReference")) for v in me_vars)
    extra = set(registered) - {sv.get("name") for sv in svs}
    if extra != {"time", *(v.get("name") for v in me_vars)}:
        raise BuildError(f"{name}: the FMI 3.0 code registers {sorted(extra)} beyond the FMI 2.0 "
                         "variables; expected only 'time' (and Model Exchange's)")
    ET.SubElement(variables, "Float64", name="time", valueReference=registered["time"],
                  causality="independent", variability="continuous",
                  description="simulation time [s]", unit="s")
    variables.extend(me_vars)
    structure = ET.SubElement(root, "ModelStructure")
    ms = old.find("ModelStructure")
    for tag, new in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        node = ms.find(tag)
        for u in (node if node is not None else ()):
            deps = u.get("dependencies")
            a = {"valueReference": index[u.get("index")]}
            if deps is not None:
                a["dependencies"] = " ".join(index[d] for d in deps.split())
            ET.SubElement(structure, new, a)
        if me and new == "Output":
            _me_structure(structure, model_exchange, me_vars, "ContinuousStateDerivative")
    if me:
        _me_structure(structure, model_exchange, me_vars, "InitialUnknown")
        _me_structure(structure, model_exchange, me_vars, "EventIndicator")
    host = old.find(f"VendorAnnotations/Tool[@name='{ANNOTATION}']")
    if host is not None:
        ann = ET.SubElement(ET.SubElement(root, "Annotations"), "Annotation", type=ANNOTATION)
        ann.extend(list(host))
    ET.indent(root, space="\t")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def _me_variables(py3):
    """The Model Exchange variables of pythonfmu3's description ``py3`` (Elements): the
    derivatives (``derivative=``) and the event indicators, as pythonfmu3 registered them."""
    indicators = {u.get("valueReference") for u in py3.find("ModelStructure").iter("EventIndicator")}
    out = []
    for v in py3.find("ModelVariables"):
        if v.get("derivative") is not None or v.get("valueReference") in indicators:
            attrib = {k: v.get(k) for k in ("name", "valueReference", "description", "causality",
                                            "variability", "derivative") if v.get(k) is not None}
            out.append(ET.Element("Float64", attrib))
    return out


def _me_structure(structure, py3, me_vars, tag):
    """Append pythonfmu3's ModelStructure elements ``tag`` of the Model Exchange variables
    ``me_vars`` (ContinuousStateDerivative, InitialUnknown or EventIndicator) to ``structure``."""
    refs = {v.get("valueReference") for v in me_vars}
    for u in py3.find("ModelStructure").iter(tag):
        if u.get("valueReference") in refs:
            ET.SubElement(structure, tag, valueReference=u.get("valueReference"))


def guard_table(xml_bytes):
    """``guard_table.h`` (str) of the FMI 3.0 guard for the FMI 3.0 model description
    ``xml_bytes``: the renamed binary's file name and, per type of ``GUARD_TYPES``, an array
    indexed by value reference of each variable's name and kind (the rules of
    :func:`orchestrator.building.guard.table`)."""
    root = ET.fromstring(xml_bytes)
    model_id = root.find("CoSimulation").get("modelIdentifier")
    rows = {t: {} for t in GUARD_TYPES}
    for v in root.find("ModelVariables"):
        if v.tag not in rows:
            raise BuildError(f"{model_id}: the FMI 3.0 guard has no table for {v.tag} ({v.get('name')})")
        vr = int(v.get("valueReference"))
        if vr > 1 << 20:
            raise BuildError(f"value reference {vr} of {v.get('name')!r} is too large for the guard's table")
        rows[v.tag][vr] = (v.get("name"), guard._kind(v))
    lines = ["/* generated by orchestrator/building/fmi3.py from the FMU's modelDescription.xml */",
             f"#define GUARD_BINARY {guard._c_string(guard.inner_name(model_id))}"]
    for t in GUARD_TYPES:
        named = rows[t]
        n = max(named) + 1 if named else 0
        items = [f"{{{guard._c_string(named[vr][0])}, {named[vr][1]}}}" if vr in named
                 else "{NULL, GUARD_NONE}" for vr in range(n)] + ["{NULL, GUARD_NONE}"]
        lines.append(f"static const guard_var GUARD_VARS_{t}[] = {{{', '.join(items)}}};")
    return "\n".join(lines) + "\n"


def compile_guard(xml_bytes, out_dir, cc):
    """Compile the FMI 3.0 guard for the model description ``xml_bytes`` in ``out_dir``;
    return the .so's bytes."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "guard_table.h").write_text(guard_table(xml_bytes))
    so = out_dir / "guard3.so"
    cmd = [cc, *build_c.CFLAGS, f"-I{out_dir}", f"-I{build_c.fmi_headers()}", str(GUARD_SOURCE),
           "-o", str(so)]
    proc = compile_bounded(cmd, "the FMI 3.0 fixed-parameter guard")
    if proc.returncode != 0 or not so.is_file():
        raise BuildError(f"compiling the FMI 3.0 fixed-parameter guard failed: {first_error(proc)}")
    return so.read_bytes()


def guard_identity(cc):
    """What the FMI 3.0 guard of a build is made of (sources, flags, header, compiler)."""
    if cc is None:
        return "no guard: no C compiler"
    return "\0".join([GUARD_SOURCE.read_text(), guard.CORE.read_text(), " ".join(build_c.CFLAGS),
                      (build_c.fmi_headers() / "fmi3Functions.h").read_text(), compiler_version(cc)])


@functools.lru_cache(maxsize=None)
def pythonfmu3_version():
    """The installed pythonfmu3's version ("unknown" if it cannot be read)."""
    try:
        from importlib.metadata import version
        return version("pythonfmu3")
    except Exception:
        return "unknown"


def source_hash(fmu_name, fmi2_dir=FMU_DIR, cc=False):
    """What the FMI 3.0 FMU is built from: the FMI 2.0 FMU's recorded source hash, this
    module, the FMI 3.0 adapter, pythonfmu3's version and the guard (``cc``: the C compiler,
    None: none; default: look it up)."""
    h = hashlib.sha256((manifest(fmi2_dir).get(fmu_name) or "none").encode())
    for p in (Path(__file__), *sorted((LAWS / "fmi3").glob("*.py"))):
        h.update(p.read_bytes())
    h.update(pythonfmu3_version().encode())
    h.update(guard_identity(guard.cc_or_none() if cc is False else cc).encode())
    return h.hexdigest()


def stale(fmu_dir=FMI3_DIR, fmi2_dir=FMU_DIR):
    """Names of the FMI 3.0 FMUs missing, older than their FMI 2.0 FMU or sources, or not the
    files this build wrote."""
    recorded, cc = manifest(fmu_dir), guard.cc_or_none()
    return [n for n in PYTHON_FMUS if (SOURCES_DIR / PYTHON_FMUS[n]).exists()
            and (recorded.get(n) != source_hash(n, fmi2_dir, cc) or not intact(n, fmu_dir, recorded))]


def build_one(name, fmi2_fmu, tmp, cc=None):
    """Build the FMI 3.0 ``name`` into the directory ``tmp`` from its script and the FMI 2.0
    FMU file ``fmi2_fmu``, with the guard if ``cc`` (a C compiler) is given; return its path."""
    script = SOURCES_DIR / PYTHON_FMUS[name]
    src = Path(tmp) / "src"
    src.mkdir(exist_ok=True)
    derived = src / (script.stem + SUFFIX + ".py")
    derived.write_text(fmi3_script(script.read_text(encoding="utf-8"), script.name), encoding="utf-8")
    cmd = [sys.executable, "-m", "pythonfmu3", "build", "-f", str(derived), str(LAWS),
           "-d", str(tmp), "--no-external-tool", "--handle-state", "--serialize-state"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
    out = Path(tmp) / name
    if proc.returncode != 0 or not out.is_file():
        last = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
        raise BuildError(f"building the FMI 3.0 {name} from {script.name} failed: {last[0]}")
    with zipfile.ZipFile(fmi2_fmu) as z2:
        fmi2_xml = z2.read("modelDescription.xml")
        page = z2.read(documentation.PAGE).decode("utf-8")
    tmp_out = out.with_name(out.name + ".tmp")
    with zipfile.ZipFile(out) as zin, zipfile.ZipFile(tmp_out, "w", zipfile.ZIP_DEFLATED) as zout:
        xml = fmi3_description(fmi2_xml, zin.read("modelDescription.xml"))
        linux = f"binaries/{PLATFORM}/{out.stem}.so"
        for item in zin.infolist():
            data = xml if item.filename == "modelDescription.xml" else zin.read(item.filename)
            if item.filename == linux and cc is not None:  # the guard in front (module docstring)
                zout.writestr(item, compile_guard(xml, Path(tmp) / f"{out.stem}-guard3", cc))
                inner = zipfile.ZipInfo(f"binaries/{PLATFORM}/{guard.inner_name(out.stem)}",
                                        item.date_time)
                inner.compress_type, inner.external_attr = item.compress_type, item.external_attr
                item = inner
            zout.writestr(item, data)
        zout.writestr(documentation.PAGE, retitled(page, xml))
    tmp_out.replace(out)
    return out


def retitled(page, xml):
    """The FMI 2.0 FMU's documentation ``page`` for its FMI 3.0 version (model description
    ``xml``): the version and the instantiation token in place of the GUID."""
    token = ET.fromstring(xml).get("instantiationToken")
    return re.sub(r"<p>FMI 2\.0 co-simulation, (.*); GUID [^<]*\.</p>",
                  lambda m: f"<p>FMI 3.0 co-simulation, {m.group(1)}; instantiation token "
                            f"{token}.</p>", page, count=1)


def build(names=None, fmu_dir=FMI3_DIR, fmi2_dir=FMU_DIR, log=None):
    """Build the FMI 3.0 versions of ``names`` (default: every Python FMU) into ``fmu_dir``
    from the FMI 2.0 FMUs in ``fmi2_dir`` (built and up to date); return the list built."""
    require_checkout("building the FMI 3.0 FMUs")
    names = [n for n in (names or PYTHON_FMUS) if (SOURCES_DIR / PYTHON_FMUS[n]).exists()]
    from orchestrator.cosim import fmu_store
    from orchestrator.files import private_temporary
    fmu_dir = fmu_store.claim(fmu_dir, names)
    cc = guard.cc_or_none()  # None: pythonfmu3's binary unguarded (fmi3Fatal for a fixed parameter)
    with private_temporary("build-fmi3") as tmp:
        built = {}
        for name in names:
            fmi2 = Path(fmi2_dir) / name
            if not intact(name, fmi2_dir):
                raise BuildError(f"the FMI 3.0 {name} is built from the FMI 2.0 one, which is "
                                 f"missing or stale in {fmi2_dir}: run `python -m orchestrator build`")
            build_one(name, fmi2, tmp, cc)
            built[name] = source_hash(name, fmi2_dir, cc)
            if log:
                log(f"built fmi3/{name}")
        install(built, tmp, fmu_dir)
    return list(built)


def ensure_built(fmu_dir=FMI3_DIR, fmi2_dir=FMU_DIR, log=None):
    """Build whatever FMI 3.0 FMU is missing or stale; return the list built."""
    todo = stale(fmu_dir, fmi2_dir)
    return build(todo, fmu_dir, fmi2_dir, log) if todo else []

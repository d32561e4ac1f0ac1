"""SSP 1.0 export and import of the co-simulated system.

``export-ssp`` writes a folder that other SSP tools (libcosim, ecos) load as it is::

    OUT/SystemStructure.ssd     the system: components, typed connectors, connections
    OUT/resources/*.fmu         the FMUs it references
    OUT/resources/<comp>.ssv    one parameter set per component that has parameters
    OUT/<label>.ssp             the same as one zip archive

The SSD uses the literal prefixes ``ssd:``, ``ssc:``, ``ssv:`` and ``osp:``
(libcosim and ecos look names up with them). The step size is carried as
libcosim's ``<osp:FixedStepAlgorithm baseStepSize=... numWorkerThreads="0">``
(Python FMUs never step in parallel inside one process: every FMI call takes
the GIL, and libcosim's worker pool only adds overhead), a component's
``every`` as libcosim's ``<osp:StepSizeHint value=every*step>``, and what only
this project's master uses (coupling, loop breakers, track-loss monitor,
start bindings) in an ``org.agv-cosim`` annotation that other tools ignore.

Start bindings (the plant starts at the planner's first point) are resolved
at export: the planner FMU is instantiated and initialised through FMI and
its ``x_d``/``y_d`` are written into the plant's parameter set as ``x0``/``y0``.
Each component gets its own ``.ssv`` with unprefixed names because libcosim
applies a parameter set to a component by name and ignores the SSP ``prefix``.

``run --system PATH`` reads an SSD file, a folder holding
``SystemStructure.ssd`` or a ``.ssp`` archive back into a :class:`System` and
checks it against the FMUs before any instance exists.
"""

import math
import os
import shutil
import tempfile
import weakref
import zipfile
from pathlib import Path
from urllib.parse import urlparse
from urllib.request import url2pathname

from lxml import etree

from .errors import ConfigError, FmuFileError
from .fmi import FmuFile, Slave, extraction_for
from .system import RESULTS_DIR, Component, Connection, System, validate

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "agv": "urn:agv-cosim:ssp:1",
}
OSP_TYPE = "com.opensimulationplatform"
AGV_TYPE = "org.agv-cosim"
SSD_NAME = "SystemStructure.ssd"
FMU_MIME = "application/x-fmu-sharedlibrary"
# FMI 2.0 causality -> SSP connector kind (locals and the independent variable are not connectors)
KINDS = {"input": "input", "output": "output", "parameter": "parameter",
         "calculatedParameter": "calculatedParameter"}
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")


def _q(prefix, tag):
    return f"{{{NS[prefix]}}}{tag}"


def _el(parent, prefix, tag, **attrs):
    return etree.SubElement(parent, _q(prefix, tag), {k: str(v) for k, v in attrs.items()})


def _fmt(value):
    """xs:double / xs:int text that round-trips exactly."""
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    x = float(value)
    if math.isinf(x):
        return "INF" if x > 0 else "-INF"
    if math.isnan(x):
        return "NaN"
    return repr(x)


# ----------------------------------------------------------------------------- export

def resolve_start_bindings(system, files):
    """Values of the start bindings the user did not override, read through FMI.

    Each source component is instantiated with its parameters, initialised, and
    the bound output read at t0, exactly what the master does before the first
    step. Returns ``{component: {parameter: value}}``.
    """
    out = {}
    for b in system.start_bindings:
        if b.dst_var in system.components[b.dst].parameters:
            continue
        comp, f = system.components[b.src], files[b.src]
        slave = Slave(f"{b.src}-start", f, extraction_for(f))
        try:
            slave.call("setupExperiment", None, 0.0, system.stop)
            reals = {n: v for n, v in comp.parameters.items() if f.variables[n].type == "Real"}
            ints = {n: v for n, v in comp.parameters.items() if f.variables[n].type == "Integer"}
            if reals:
                slave.call("setReal", [f.variables[n].valueReference for n in reals],
                           [float(v) for v in reals.values()])
            if ints:
                slave.call("setInteger", [f.variables[n].valueReference for n in ints],
                           [int(v) for v in ints.values()])
            slave.call("enterInitializationMode")
            slave.call("exitInitializationMode")
            slave.initialized = True
            value = slave.call("getReal", [f.variables[b.src_var].valueReference])[0]
        finally:
            slave.free()
        out.setdefault(b.dst, {})[b.dst_var] = float(value)
    return out


def _connector_type(parent, v):
    if v.type == "Enumeration":
        _el(parent, "ssc", "Enumeration", name=v.declaredType.name if v.declaredType else v.name)
    else:
        _el(parent, "ssc", v.type)


def _parameter_set(name, values, files_comp):
    root = etree.Element(_q("ssv", "ParameterSet"), {"version": "1.0", "name": name},
                         nsmap={"ssv": NS["ssv"]})
    params = _el(root, "ssv", "Parameters")
    for var, value in values.items():
        p = _el(params, "ssv", "Parameter", name=var)
        kind = files_comp.variables[var].type
        _el(p, "ssv", kind, value=_fmt(value) if kind != "Boolean" else str(bool(value)).lower())
    return root


def system_to_ssd(system, files, fmu_sources, parameter_files):
    """The SSD tree of ``system``. ``fmu_sources``: component -> relative FMU path;
    ``parameter_files``: component -> relative .ssv path."""
    root = etree.Element(_q("ssd", "SystemStructureDescription"),
                         {"version": "1.0", "name": system.label, "generationTool": "agv-cosim"},
                         nsmap={k: NS[k] for k in ("ssd", "ssc", "ssv", "osp", "agv")})
    sysel = _el(root, "ssd", "System", name=system.label)
    elements = _el(sysel, "ssd", "Elements")
    for name, comp in system.components.items():
        f = files[name]
        c = _el(elements, "ssd", "Component", name=name, type=FMU_MIME, source=fmu_sources[name])
        conns = _el(c, "ssd", "Connectors")
        for v in f.md.modelVariables:
            if v.causality in KINDS:
                _connector_type(_el(conns, "ssd", "Connector", name=v.name, kind=KINDS[v.causality]), v)
        if name in parameter_files:
            pbs = _el(c, "ssd", "ParameterBindings")
            _el(pbs, "ssd", "ParameterBinding", source=parameter_files[name])
        if comp.every != 1:
            anns = _el(c, "ssd", "Annotations")
            a = _el(anns, "ssc", "Annotation", type=OSP_TYPE)
            _el(a, "osp", "StepSizeHint", value=_fmt(comp.every * system.step))
    connections = _el(sysel, "ssd", "Connections")
    for k in system.connections:
        _el(connections, "ssd", "Connection", startElement=k.src, startConnector=k.src_var,
            endElement=k.dst, endConnector=k.dst_var)
    exp = _el(root, "ssd", "DefaultExperiment", startTime="0", stopTime=_fmt(system.stop))
    anns = _el(exp, "ssd", "Annotations")
    a = _el(anns, "ssc", "Annotation", type=OSP_TYPE)
    alg = _el(a, "osp", "Algorithm")
    _el(alg, "osp", "FixedStepAlgorithm", baseStepSize=_fmt(system.step), numWorkerThreads="0")
    a = _el(anns, "ssc", "Annotation", type=AGV_TYPE)
    mon_comp, mon_var, mon_max = system.monitor
    m = _el(a, "agv", "Master", step=_fmt(system.step), coupling=system.coupling,
            loopBreakers=" ".join(system.loop_breakers), monitor=f"{mon_comp}.{mon_var}",
            monitorMax=_fmt(mon_max))
    for b in system.start_bindings:  # an ssc:Annotation holds one element: bindings go inside
        _el(m, "agv", "StartBinding", source=f"{b.src}.{b.src_var}", target=f"{b.dst}.{b.dst_var}")
    return root


def _write_xml(root, path):
    etree.ElementTree(root).write(str(path), xml_declaration=True, encoding="UTF-8", pretty_print=True)


def export_ssp(system, out_dir):
    """Write ``system`` as an SSP folder and ``<label>.ssp`` into ``out_dir``; return the paths.

    The folder is written next to ``out_dir`` and moved into place at the end; an
    existing ``out_dir`` is replaced only if it holds a previous export.
    """
    files = validate(system)
    values = {n: dict(c.parameters) for n, c in system.components.items()}
    for comp, extra in resolve_start_bindings(system, files).items():
        values[comp].update(extra)
    out_dir = Path(out_dir).resolve()
    if out_dir.exists() and not (out_dir / SSD_NAME).is_file():
        raise ConfigError(f"{out_dir} exists and is not an SSP export; choose another --out")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    os.chmod(tmp, 0o755)
    try:
        res = tmp / "resources"
        res.mkdir()
        fmu_sources, copied = {}, {}
        for name, comp in system.components.items():
            src = os.path.realpath(comp.fmu)
            if src not in copied:
                base = Path(src).stem
                target, k = f"{base}.fmu", 1
                while target in copied.values():
                    k += 1
                    target = f"{base}_{k}.fmu"
                shutil.copy2(src, res / target)
                copied[src] = target
            fmu_sources[name] = f"resources/{copied[src]}"
        parameter_files = {}
        for name, vals in values.items():
            if vals:
                rel = f"resources/{name}.ssv"
                _write_xml(_parameter_set(system.label, vals, files[name]), tmp / rel)
                parameter_files[name] = rel
        _write_xml(system_to_ssd(system, files, fmu_sources, parameter_files), tmp / SSD_NAME)
        ssp = tmp / f"{system.label}.ssp"
        with zipfile.ZipFile(ssp, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(tmp / SSD_NAME, SSD_NAME)
            for p in sorted(res.iterdir()):
                z.write(p, f"resources/{p.name}")
        if out_dir.exists():
            shutil.rmtree(out_dir)
        os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return {"ssd": out_dir / SSD_NAME, "ssp": out_dir / f"{system.label}.ssp", "dir": out_dir}


# ----------------------------------------------------------------------------- import

def _parse(path, what, schema):
    try:
        tree = etree.parse(str(path))
    except OSError:
        raise ConfigError(f"{what} not found: {path}") from None
    except etree.XMLSyntaxError as exc:
        raise ConfigError(f"{what} {path} is not well-formed XML: {exc}") from None
    from fmpy.ssp.ssd import validate_tree
    try:
        validate_tree(tree.getroot(), schema)
    except Exception as exc:
        lines = [ln for ln in str(exc).splitlines() if ln.strip()]
        detail = lines[1] if len(lines) > 1 else (lines[0] if lines else "schema error")
        raise ConfigError(f"{what} {path} does not follow the SSP 1.0 schema: {detail}") from None
    return tree.getroot()


def _ssd_path(path):
    """(SSD file, temporary directory to remove or None) for a file, folder or .ssp."""
    p = Path(path)
    if p.is_dir():
        ssd = p / SSD_NAME
        if not ssd.is_file():
            raise ConfigError(f"{p} holds no {SSD_NAME}")
        return ssd, None
    if not p.is_file():
        raise ConfigError(f"system file not found: {p}")
    if zipfile.is_zipfile(p):
        tmp = tempfile.mkdtemp(prefix="agv-ssp-")
        try:
            with zipfile.ZipFile(p) as z:
                for n in z.namelist():  # no member may leave the directory
                    target = os.path.realpath(os.path.join(tmp, n))
                    if not target.startswith(os.path.realpath(tmp) + os.sep):
                        raise ConfigError(f"{p}: archive member {n!r} points outside the archive")
                z.extractall(tmp)
        except zipfile.BadZipFile as exc:
            shutil.rmtree(tmp, ignore_errors=True)
            raise ConfigError(f"{p} is not a valid .ssp archive: {exc}") from None
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        ssd = Path(tmp) / SSD_NAME
        if not ssd.is_file():
            shutil.rmtree(tmp, ignore_errors=True)
            raise ConfigError(f"{p} holds no {SSD_NAME}")
        return ssd, tmp
    return p, None


def _type_of(connector):
    for t in TYPES:
        if connector.find(f"ssc:{t}", NS) is not None:
            return t
    return None


def _value(param, where):
    for t in ("Real", "Integer", "Boolean"):
        e = param.find(f"ssv:{t}", NS)
        if e is not None:
            text = e.get("value", "")
            try:
                if t == "Real":
                    return float(text)
                if t == "Integer":
                    return int(text)
                return {"true": 1, "false": 0, "1": 1, "0": 0}[text]
            except (ValueError, KeyError):
                raise ConfigError(f"{where}: value {text!r} is not a valid {t}") from None
    raise ConfigError(f"{where}: only Real, Integer and Boolean parameter values are supported")


def _read_parameters(binding, base, comp):
    """name -> value of one ssd:ParameterBinding (external .ssv or inline), prefix removed."""
    src = binding.get("source")
    if src:
        path = base / src
        if not path.is_file():
            raise ConfigError(f"component {comp}: parameter set {src} not found ({path})")
        pset = _parse(path, f"component {comp}: parameter set", "SystemStructureParameterValues.xsd")
        where = f"component {comp}: parameter set {src}"
    else:
        pset = binding.find("ssd:ParameterValues/ssv:ParameterSet", NS)
        if pset is None:
            raise ConfigError(f"component {comp}: a ParameterBinding needs a source or ParameterValues")
        where = f"component {comp}: inline parameter set"
    if binding.find("ssd:ParameterMapping", NS) is not None:
        raise ConfigError(f"component {comp}: parameter mappings are not supported")
    prefix = binding.get("prefix", "")
    out = {}
    for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        if prefix:
            if not name.startswith(prefix):
                continue
            name = name[len(prefix):]
        out[name] = _value(p, f"{where}, parameter {name}")
    return out


def read_system(path):
    """A :class:`System` from an SSD file, a folder with ``SystemStructure.ssd`` or a ``.ssp``.

    Everything is checked against the SSD's own declarations and the FMUs' model
    descriptions; any problem is a ConfigError (or FmuFileError) naming the
    component and variable, before anything is instantiated.
    """
    ssd_path, tmp = _ssd_path(path)
    try:
        system = _read(ssd_path)
    except BaseException:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
        raise
    if tmp:  # the extracted archive lives as long as the System that points into it
        weakref.finalize(system, shutil.rmtree, tmp, True)
    return system


def _read(ssd_path):
    root = _parse(ssd_path, "SSD", "SystemStructureDescription.xsd")
    base = ssd_path.parent
    sysel = root.find("ssd:System", NS)
    label = root.get("name") or sysel.get("name") or ssd_path.stem
    system = System(components={}, connections=[], label=label)
    exp = root.find("ssd:DefaultExperiment", NS)
    if exp is not None:
        if float(exp.get("startTime", "0")) != 0.0:
            raise ConfigError(f"{ssd_path}: startTime must be 0, got {exp.get('startTime')}")
        if exp.get("stopTime") is not None:
            system.stop = float(exp.get("stopTime"))
        fixed = exp.find("ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']"
                         "/osp:Algorithm/osp:FixedStepAlgorithm", NS)
        if fixed is not None:
            system.step = float(fixed.get("baseStepSize"))
        master = exp.find(f"ssd:Annotations/ssc:Annotation[@type='{AGV_TYPE}']/agv:Master", NS)
        bindings = master.findall("agv:StartBinding", NS) if master is not None else []
    else:
        master, bindings = None, []

    elements = sysel.find("ssd:Elements", NS)
    declared, hints = {}, {}
    for e in (elements if elements is not None else []):
        if not isinstance(e.tag, str):
            continue
        name = e.get("name")
        if e.tag != _q("ssd", "Component"):
            raise ConfigError(f"element {name!r}: only ssd:Component elements are supported "
                              f"(no nested systems or signal dictionaries)")
        if name in system.components:
            raise ConfigError(f"component {name!r} is declared twice")
        kind = e.get("type", FMU_MIME)
        if kind != FMU_MIME:
            raise ConfigError(f"component {name}: type {kind!r} is not an FMU ({FMU_MIME})")
        src = e.get("source")
        if src.startswith("file:"):
            src = url2pathname(urlparse(src).path)
        fmu = src if os.path.isabs(src) else str(base / src)
        if not os.path.isfile(fmu):
            raise FmuFileError(f"component {name}: FMU {e.get('source')} not found ({fmu})")
        comp = Component(name, fmu)
        for pb in e.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            comp.parameters.update(_read_parameters(pb, base, name))
        hint = e.find(f"ssd:Annotations/ssc:Annotation[@type='{OSP_TYPE}']/osp:StepSizeHint", NS)
        if hint is not None:
            hints[name] = float(hint.get("value"))
        declared[name] = {c.get("name"): (c.get("kind"), _type_of(c))
                          for c in e.findall("ssd:Connectors/ssd:Connector", NS)}
        system.components[name] = comp
    if not system.components:
        raise ConfigError(f"{ssd_path}: the system has no components")

    for c in sysel.findall("ssd:Connections/ssd:Connection", NS):
        k = Connection(c.get("startElement"), c.get("startConnector"),
                       c.get("endElement"), c.get("endConnector"))
        if len(c):
            raise ConfigError(f"connection {k}: transformations are not supported")
        for comp, var, want in ((k.src, k.src_var, ("output",)), (k.dst, k.dst_var, ("input",))):
            if comp not in system.components:
                raise ConfigError(f"connection {k}: no component {comp!r}")
            if var not in declared[comp]:
                raise ConfigError(f"connection {k}: component {comp} declares no connector {var!r}")
            kind = declared[comp][var][0]
            if kind not in want:
                end = "start" if want == ("output",) else "end"
                raise ConfigError(f"connection {k}: {comp}.{var} is an {kind} connector; "
                                  f"the {end} of a connection must be an {want[0]}")
        ts, td = declared[k.src][k.src_var][1], declared[k.dst][k.dst_var][1]
        if ts != td:
            raise ConfigError(f"connection {k}: types differ ({k.src}.{k.src_var} is {ts}, "
                              f"{k.dst}.{k.dst_var} is {td})")
        system.connections.append(k)

    if master is not None:
        system.coupling = master.get("coupling", system.coupling)
        system.loop_breakers = tuple(master.get("loopBreakers", "").split())
        if master.get("monitor"):
            mc, _, mv = master.get("monitor").partition(".")
            system.monitor = (mc, mv, float(master.get("monitorMax", "inf")))
    else:
        system.loop_breakers = tuple(n for n in system.loop_breakers if n in system.components)
    for b in bindings:
        (s, _, sv), (d, _, dv) = b.get("source").partition("."), b.get("target").partition(".")
        system.start_bindings.append(Connection(s, sv, d, dv))
    for name, hint in hints.items():
        k = round(hint / system.step)
        if k < 1 or abs(k * system.step - hint) > 1e-9 * hint:
            raise ConfigError(f"component {name}: StepSizeHint {hint:g} s is not a whole multiple "
                              f"of the base step {system.step:g} s")
        system.components[name].every = k
    check_against_fmus(system, declared)
    return system


def check_against_fmus(system, declared):
    """Every connected connector and every parameter exists in the component's FMU with the
    declared kind and type; an unconnected declared connector, if the FMU has it, agrees too."""
    connected = {(k.src, k.src_var) for k in system.connections} | \
                {(k.dst, k.dst_var) for k in system.connections}
    for name, comp in system.components.items():
        f = FmuFile(comp.fmu) if os.path.isfile(comp.fmu) else None
        if f is None:
            raise FmuFileError(f"component {name}: FMU not found: {comp.fmu}")
        fmu = os.path.basename(comp.fmu)
        for var, (kind, typ) in declared[name].items():
            v = f.variables.get(var)
            if v is None:
                if (name, var) in connected:
                    raise FmuFileError(f"component {name}: its FMU {fmu} has no variable {var!r} "
                                       f"(connector of the SSD)")
                continue
            if KINDS.get(v.causality) != kind:
                raise FmuFileError(f"component {name}: connector {var!r} is declared {kind} "
                                   f"but is {v.causality} in {fmu}")
            if v.type != typ:
                raise FmuFileError(f"component {name}: connector {var!r} is declared {typ} "
                                   f"but is {v.type} in {fmu}")
        for var in comp.parameters:
            v = f.variables.get(var)
            if v is None or v.causality != "parameter":
                raise FmuFileError(f"component {name}: its FMU {fmu} has no parameter {var!r} "
                                   f"(set in the SSD's parameter set)")


# ----------------------------------------------------------------------------- CLI

def system_from_args(args):
    """The System for ``run --system PATH`` with the CLI's overrides applied."""
    if getattr(args, "trajectory", None):
        raise ConfigError("give either a TRAJECTORY or --system, not both")
    if getattr(args, "controller", None):
        raise ConfigError("--controller cannot be combined with --system (edit the SSD instead)")
    if getattr(args, "scenario", None):
        raise ConfigError("--scenario cannot be combined with --system (edit the SSD instead)")
    system = read_system(args.system)
    from .cli import apply_overrides
    apply_overrides(system, args)
    return system


def cmd_export(args):
    from . import build as B
    from .cli import _uses_project_fmus, build_system
    system = build_system(args, args.trajectory)
    if _uses_project_fmus(system):
        B.ensure_built(log=lambda m: print(m))
    out = Path(args.out) if args.out else RESULTS_DIR / "ssp" / system.label
    with B.fmu_lock(shared=True):
        paths = export_ssp(system, out)
    print(f"{system.label}: {paths['ssd']}")
    print(f"  archive {paths['ssp']}; run it with: python -m orchestrator run --system {paths['dir']}")
    return 0


def register(subparsers):
    from .cli import _add_system_options
    from .system import TRAJECTORIES
    p = subparsers.add_parser(
        "export-ssp", help="write the system as SSP 1.0 (SystemStructure.ssd, FMUs, .ssv, .ssp)",
        description="Write the Figure 2 system as an SSP 1.0 folder (SystemStructure.ssd, "
                    "resources/*.fmu, one .ssv per component) and a zipped .ssp, loadable by "
                    "libcosim, ecos and `run --system`.")
    p.add_argument("trajectory", nargs="?", metavar="TRAJECTORY",
                   help=f"one of: {', '.join(TRAJECTORIES)} (or given by --scenario)")
    _add_system_options(p)
    p.add_argument("--out", metavar="DIR", help="output folder (default results/ssp/<trajectory>-<controller>)")
    p.set_defaults(func=cmd_export)

"""SSP 1.0 import: ``run --system PATH`` reads an SSD file, a folder holding
``SystemStructure.ssd`` or a ``.ssp`` archive back into a :class:`~orchestrator.cosim.system.System`.

Everything is checked against the SSP 1.0 schema, the SSD's own declarations and the FMUs'
model descriptions before any instance exists; any problem (a malformed annotation
included) is a one-line ConfigError (or FmuFileError) naming the component and variable.
The run's label is the ``label`` of the ``org.agv-cosim`` annotation (this project's exports
write it: their SSD and system names are identifiers made from it), else the SSD's name; it
becomes the run's label only after :func:`orchestrator.config` made it a safe directory name:
a name is a label, never a path. A ``.ssp`` archive is extracted
into a private temporary directory, member by member, with limits on the member count and
the extracted size.
"""

import math
import os
import shutil
import weakref
import zipfile
from pathlib import Path
from urllib.parse import urlparse
from urllib.request import url2pathname

from lxml import etree

from orchestrator.cosim.fmi import FmuFile
from orchestrator.cosim.system import Component, Connection, System, split_name
from orchestrator.cosim.figure2 import FEEDERS
from orchestrator.errors import ConfigError, FmuFileError
from orchestrator.files import private_tmpdir
from orchestrator.ssp.vocabulary import (AGV_TYPE, FMU_MIME, IMPLEMENTATIONS, KINDS, NS, OSP_TYPE,
                                         SSD_NAME, TYPES, q)

MAX_MEMBERS = 1000  # files in a .ssp archive
MAX_EXTRACTED = 2 << 30  # [bytes] extracted from one .ssp (2 GiB)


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
        tmp = private_tmpdir("ssp")
        try:
            with zipfile.ZipFile(p) as z:
                _extract(z, p, tmp)
        except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, EOFError) as exc:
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


def _extract(z, path, tmp):
    """Extract archive ``z`` into ``tmp``: no member may leave the directory, at most
    MAX_MEMBERS members and MAX_EXTRACTED bytes (counted while writing, not as declared)."""
    members = z.infolist()
    if len(members) > MAX_MEMBERS:
        raise ConfigError(f"{path}: {len(members)} archive members, more than {MAX_MEMBERS}")
    root = os.path.realpath(tmp)
    total = 0
    for m in members:
        target = os.path.realpath(os.path.join(tmp, m.filename))
        if not target.startswith(root + os.sep):
            raise ConfigError(f"{path}: archive member {m.filename[:80]!r} points outside the archive")
        if m.is_dir():
            os.makedirs(target, exist_ok=True)
            continue
        os.makedirs(os.path.dirname(target), exist_ok=True)
        with z.open(m) as src, open(target, "wb") as dst:
            while True:
                block = src.read(1 << 20)
                if not block:
                    break
                total += len(block)
                if total > MAX_EXTRACTED:
                    raise ConfigError(f"{path}: the archive extracts to more than "
                                      f"{MAX_EXTRACTED >> 20} MiB")
                dst.write(block)


def _number(element, attr, where, default=None, positive=False):
    """The xs:double attribute ``attr`` of ``element`` as a float (ConfigError naming it)."""
    text = element.get(attr)
    if text is None:
        if default is None:
            raise ConfigError(f"{where}: attribute {attr} is missing")
        return default
    try:
        x = float({"INF": "inf", "-INF": "-inf"}.get(text.strip(), text))
    except ValueError:
        raise ConfigError(f"{where}: {attr}={text[:40]!r} is not a number") from None
    if math.isnan(x) or (positive and not (x > 0 and math.isfinite(x))):
        raise ConfigError(f"{where}: {attr}={text[:40]!r} must be "
                          + ("a finite number > 0" if positive else "a number"))
    return x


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
    sysel = root.find("ssd:System", NS)
    label = root.get("name") or sysel.get("name") or ssd_path.stem
    system = System(components={}, connections=[], label=label)
    base_step, master = _read_experiment(root, ssd_path, system)
    declared, hints = _read_components(sysel, ssd_path, system)
    _read_connections(sysel, system, declared)
    _read_master(master, base_step, system)
    for name, hint in hints.items():
        k = round(hint / system.step)
        if k < 1 or abs(k * system.step - hint) > 1e-9 * hint:
            raise ConfigError(f"component {name}: StepSizeHint {hint:g} s is not a whole multiple "
                              f"of the base step {system.step:g} s")
        system.components[name].every = k
    check_against_fmus(system, declared)
    # the Figure 2 rule for inputs the SSD leaves unconnected (orchestrator.cosim.wiring)
    system.feeders = tuple(n for n in FEEDERS if n in system.components)
    return system


def _read_experiment(root, ssd_path, system):
    """The DefaultExperiment's stop time and fixed step into ``system``; returns the
    FixedStepAlgorithm's base step (or None) and the agv:Master annotation (or None)."""
    exp = root.find("ssd:DefaultExperiment", NS)
    base_step = None  # the FixedStepAlgorithm's, if the SSD has one
    if exp is not None:
        where = f"{ssd_path.name}: DefaultExperiment"
        if _number(exp, "startTime", where, 0.0) != 0.0:
            raise ConfigError(f"{where}: startTime must be 0, got {exp.get('startTime')[:40]}")
        if exp.get("stopTime") is not None:
            system.stop = _number(exp, "stopTime", where, positive=True)
        fixed = exp.find("ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']"
                         "/osp:Algorithm/osp:FixedStepAlgorithm", NS)
        if fixed is not None:
            system.step = base_step = _number(fixed, "baseStepSize", f"{ssd_path.name}: FixedStepAlgorithm",
                                              positive=True)
        master = exp.find(f"ssd:Annotations/ssc:Annotation[@type='{AGV_TYPE}']/agv:Master", NS)
    else:
        master = None
    return base_step, master


def _read_components(sysel, ssd_path, system):
    """The SSD's components into ``system``; returns their declared connectors
    (``{component: {connector: (kind, type)}}``) and step-size hints."""
    base = ssd_path.parent
    elements = sysel.find("ssd:Elements", NS)
    declared, hints = {}, {}
    for e in (elements if elements is not None else []):
        if not isinstance(e.tag, str):
            continue
        name = e.get("name")
        if e.tag != q("ssd", "Component"):
            raise ConfigError(f"element {name!r}: only ssd:Component elements are supported "
                              f"(no nested systems or signal dictionaries)")
        if name in system.components:
            raise ConfigError(f"component {name!r} is declared twice")
        kind = e.get("type", FMU_MIME)
        if kind != FMU_MIME:
            raise ConfigError(f"component {name}: type {kind!r} is not an FMU ({FMU_MIME})")
        src = e.get("source")
        if not src:
            raise ConfigError(f"component {name}: no source (the FMU file)")
        if src.startswith("file:"):
            src = url2pathname(urlparse(src).path)
        fmu = src if os.path.isabs(src) else str(base / src)
        if not os.path.isfile(fmu):
            raise FmuFileError(f"component {name}: FMU {e.get('source')} not found ({fmu})")
        # the schema allows only the three values; ModelExchange: orchestrator.cosim.model_exchange
        comp = Component(name, fmu, interface=IMPLEMENTATIONS[e.get("implementation", "any")])
        for pb in e.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            comp.parameters.update(_read_parameters(pb, base, name))
        hint = e.find(f"ssd:Annotations/ssc:Annotation[@type='{OSP_TYPE}']/osp:StepSizeHint", NS)
        if hint is not None:
            hints[name] = _number(hint, "value", f"component {name}: StepSizeHint", positive=True)
        declared[name] = {c.get("name"): (c.get("kind"), _type_of(c))
                          for c in e.findall("ssd:Connectors/ssd:Connector", NS)}
        system.components[name] = comp
    if not system.components:
        raise ConfigError(f"{ssd_path}: the system has no components")
    return declared, hints


def _read_connections(sysel, system, declared):
    """The SSD's connections into ``system``, each checked against the declared connectors."""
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


def _read_master(master, base_step, system):
    """The agv:Master annotation (the run's label, step, coupling, loop breakers, monitor)
    into ``system``; without one, only the loop breakers that name a component are kept."""
    if master is not None:
        # the run's own label: the SSD's names are identifiers made from it (export)
        system.label = master.get("label") or system.label
        if master.get("step") is not None:  # checked like every other number, never ignored
            step = _number(master, "step", "agv:Master", positive=True)
            if base_step is not None and step != base_step:
                raise ConfigError(f"agv:Master: step={master.get('step')[:40]!r} differs from the "
                                  f"FixedStepAlgorithm's baseStepSize {base_step!r}")
            system.step = step
        system.coupling = master.get("coupling", system.coupling)
        system.loop_breakers = tuple(master.get("loopBreakers", "").split())
        if master.get("monitor"):
            mc, mv = split_name(master.get("monitor"), "agv:Master monitor")
            if mc not in system.components:
                raise ConfigError(f"agv:Master monitor {master.get('monitor')[:80]!r}: no component "
                                  f"{mc!r}; components: {', '.join(system.components)}")
            system.monitor = (mc, mv, _number(master, "monitorMax", "agv:Master", math.inf,
                                              positive=False))
            if not system.monitor[2] > 0:
                raise ConfigError(f"agv:Master: monitorMax must be > 0, got {master.get('monitorMax')[:40]!r}")
    else:
        system.loop_breakers = tuple(n for n in system.loop_breakers if n in system.components)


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
        for var in comp.parameters:  # a parameter, or an input held constant (wiring.py)
            v = f.variables.get(var)
            if v is None or v.causality not in ("parameter", "input"):
                raise FmuFileError(f"component {name}: its FMU {fmu} has no parameter {var!r} "
                                   f"(set in the SSD's parameter set)")



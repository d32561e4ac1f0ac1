"""SSP 1.0 export of the co-simulated system (``python -m orchestrator export-ssp``).

``export_ssp(system, out)`` writes a folder that other SSP tools (libcosim, Ecos,
OMSimulator) load as it is::

    OUT/SystemStructure.ssd     the system: components, typed connectors, connections
    OUT/resources/*.fmu         the FMUs it references
    OUT/resources/<comp>.ssv    one parameter set per component that has parameters
    OUT/<label>.ssp             the same as one zip archive

The FMUs are the system's own, either FMI version (``export-ssp --fmi 3``: fmus/fmi3/); an
FMI 3.0 variable is an SSP 1.0 connector of its FMI 2.0 type (Float64 as ``ssc:Real``, Int32
as ``ssc:Integer``), and a Model Exchange plant (``--plant me``) is a component with
``implementation="ModelExchange"``.

What the master resolves once before the first step is written as plain values: the
plant's start pose (the planner FMU is instantiated and initialised through FMI and its
first point read, exactly what the master does) and the linked parameters. Each component
gets its own ``.ssv`` with unprefixed names because libcosim applies a parameter set to a
component by name and ignores the SSP ``prefix``. The folder is written atomically and
replaces only an earlier export of this project (:func:`orchestrator.files.atomic_dir`).
"""

import os
import shutil
import zipfile
from pathlib import Path

from lxml import etree

from orchestrator.cosim.fmi import Slave, extraction_for
from orchestrator.cosim.system import start_values, validate
from orchestrator.files import atomic_dir
from orchestrator.errors import ConfigError
from orchestrator.ssp.vocabulary import (AGV_TYPE, FMU_MIME, IDENT, KINDS, NS, OMS_SOLVER,
                                         OMS_TOLERANCE, OMS_TYPE, OSP_TYPE, SSD_NAME, fmt,
                                         identifier, q)


def _el(parent, prefix, tag, **attrs):
    return etree.SubElement(parent, q(prefix, tag), {k: str(v) for k, v in attrs.items()})


def first_outputs(system, files, names):
    """Values of the outputs ``names`` (``comp.var``) at t0, read through FMI: each source
    component is instantiated with its parameters and initialised, as the master does."""
    out = {}
    for comp_name in dict.fromkeys(n.partition(".")[0] for n in names):
        comp, f = system.components[comp_name], files[comp_name]
        slave = Slave(f"{comp_name}-start", f, extraction_for(f))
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
            wanted = [n for n in names if n.startswith(comp_name + ".")]
            values = slave.call("getReal", [f.variables[n.partition(".")[2]].valueReference
                                            for n in wanted])
            out.update(zip(wanted, values))
        finally:
            slave.free()
    return out


def resolved_parameters(system, files):
    """Every component's parameters as the master sets them: explicit and linked values
    (``validate`` resolved the links) plus the start pose."""
    values = {n: dict(c.parameters) for n, c in system.components.items()}
    if system.start_pose is not None:
        first = first_outputs(system, files, system.start_pose.source)
        for comp, extra in start_values(system, files, first.__getitem__).items():
            values[comp].update(extra)
    return values


def _connector_type(parent, v):
    if v.type == "Enumeration":
        _el(parent, "ssc", "Enumeration", name=v.declaredType.name if v.declaredType else v.name)
    else:
        _el(parent, "ssc", v.type)


def _parameter_set(name, values, files_comp):
    root = etree.Element(q("ssv", "ParameterSet"), {"version": "1.0", "name": name},
                         nsmap={"ssv": NS["ssv"]})
    params = _el(root, "ssv", "Parameters")
    for var, value in values.items():
        p = _el(params, "ssv", "Parameter", name=var)
        kind = files_comp.variables[var].type
        _el(p, "ssv", kind, value=fmt(value) if kind != "Boolean" else str(bool(value)).lower())
    return root


def system_to_ssd(system, files, fmu_sources, parameter_files):
    """The SSD tree of ``system``. ``fmu_sources``: component -> relative FMU path;
    ``parameter_files``: component -> relative .ssv path."""
    ident = identifier(system.label)  # OMSimulator needs identifiers; the label is in agv:Master
    root = etree.Element(q("ssd", "SystemStructureDescription"),
                         {"version": "1.0", "name": ident, "generationTool": "agv-cosim"},
                         nsmap={k: NS[k] for k in ("ssd", "ssc", "ssv", "osp", "agv", "oms")})
    sysel = _el(root, "ssd", "System", name=ident)
    elements = _el(sysel, "ssd", "Elements")
    for name, comp in system.components.items():
        f = files[name]
        c = _el(elements, "ssd", "Component", name=name, type=FMU_MIME, source=fmu_sources[name],
                **({"implementation": "ModelExchange"} if comp.interface == "me" else {}))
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
            _el(a, "osp", "StepSizeHint", value=fmt(comp.every * system.step))
    connections = _el(sysel, "ssd", "Connections")
    for k in system.connections:
        _el(connections, "ssd", "Connection", startElement=k.src, startConnector=k.src_var,
            endElement=k.dst, endConnector=k.dst_var)
    # OMSimulator: a fixed-step co-simulation system (its "weakly coupled" system with the
    # master "oms-ma") at the run's step, read from the first ssc:Annotation of the system;
    # relativeTolerance is OMSimulator's default (its importer reads a missing one as 0)
    a = _el(_el(sysel, "ssd", "Annotations"), "ssc", "Annotation", type=OMS_TYPE)
    info = _el(_el(a, "oms", "Annotations"), "oms", "SimulationInformation")
    _el(info, "oms", "FixedStepMaster", description=OMS_SOLVER, stepSize=fmt(system.step),
        relativeTolerance=fmt(OMS_TOLERANCE))
    exp = _el(root, "ssd", "DefaultExperiment", startTime="0", stopTime=fmt(system.stop))
    anns = _el(exp, "ssd", "Annotations")
    a = _el(anns, "ssc", "Annotation", type=OSP_TYPE)
    alg = _el(a, "osp", "Algorithm")
    _el(alg, "osp", "FixedStepAlgorithm", baseStepSize=fmt(system.step), numWorkerThreads="0")
    a = _el(anns, "ssc", "Annotation", type=AGV_TYPE)
    mon_comp, mon_var, mon_max = system.monitor
    _el(a, "agv", "Master", label=system.label, step=fmt(system.step), coupling=system.coupling,
        loopBreakers=" ".join(system.loop_breakers), monitor=f"{mon_comp}.{mon_var}",
        monitorMax=fmt(mon_max))
    return root


def check_names(system):
    """ConfigError unless every component name is an identifier (:data:`IDENT`), as
    OMSimulator requires; the system's label is mapped (:func:`identifier`) instead."""
    for name in system.components:
        if not IDENT.match(name):
            raise ConfigError(f"component name {name[:80]!r} cannot be exported: SSP tools "
                              f"(OMSimulator) need a letter, then letters, digits or '_'")


def _write_xml(root, path):
    etree.ElementTree(root).write(str(path), xml_declaration=True, encoding="UTF-8", pretty_print=True)


def export_ssp(system, out_dir):
    """Write ``system`` as an SSP folder and ``<label>.ssp`` into ``out_dir``.

    Parameters
    ----------
    system : System
        The system to export (from :func:`orchestrator.config.make_system`). Its component
        names must be identifiers (ConfigError); the SSD and system are named after its
        label with every character other than letters, digits and ``_`` mapped to ``_``,
        and the label itself is kept in the ``org.agv-cosim`` annotation.
    out_dir : path
        New, empty or an earlier export of this project (else ConfigError, before anything
        is written).

    Returns
    -------
    dict
        ``ssd``, ``ssp`` and ``dir``: the paths written.
    """
    from orchestrator.files import check_output_dir
    check_names(system)
    files = validate(system)
    ssp_name = f"{system.label}.ssp"
    check_output_dir(out_dir, kind="export-ssp")
    values = resolved_parameters(system, files)
    with atomic_dir(out_dir, "export-ssp") as tmp:
        res = tmp / "resources"
        res.mkdir()
        fmu_sources, copied = {}, {}
        for name, comp in system.components.items():
            src = os.path.realpath(comp.fmu)
            if src not in copied:
                base = os.path.splitext(os.path.basename(src))[0]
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
        with zipfile.ZipFile(tmp / ssp_name, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(tmp / SSD_NAME, SSD_NAME)
            for p in sorted(res.iterdir()):
                z.write(p, f"resources/{p.name}")
    out_dir = Path(os.path.abspath(out_dir))
    return {"ssd": out_dir / SSD_NAME, "ssp": out_dir / ssp_name, "dir": out_dir}

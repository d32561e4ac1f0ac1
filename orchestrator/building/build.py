"""Build the FMUs from ``sources/`` into ``fmus/``, each in a subprocess.

A build writes into a temporary directory and moves each finished FMU into
place with ``os.replace`` under a lock, so a run that reads ``fmus/`` never
sees a half-written file. ``fmus/manifest.json`` (:mod:`orchestrator.cosim.fmu_store`) records
the hash of the sources each FMU was built from and the checksum of the file installed;
``ensure_built`` rebuilds only what is stale.

pythonfmu 0.7.0 cannot declare units or a default experiment: each built FMU's
modelDescription.xml is rewritten before it is installed
(:func:`orchestrator.building.model_description.add_metadata`: UnitDefinitions, ``unit`` on every
Real variable from its description's "[unit]", DefaultExperiment). A full build then
compiles the native twins (:mod:`orchestrator.building.build_c`), whose interfaces are generated
from these model descriptions, then the FMI 3.0 versions of both sets into ``fmus/fmi3/``
(:mod:`orchestrator.building.fmi3`, :mod:`orchestrator.building.build_c3`).
"""

import functools
import hashlib
import os
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

from orchestrator.building import build_c, documentation, guard, model_description
from orchestrator.cosim.fmu_store import LAWS, PYTHON_FMUS, install, intact, manifest
from orchestrator.errors import BuildError
from orchestrator.paths import FMU_DIR, SOURCES_DIR, require_checkout

SOURCES = SOURCES_DIR


def _files_hash(paths):
    h = hashlib.sha256()
    for p in paths:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def source_hash(fmu_name, cc=False):
    """Hash of the script, the bundled law package, the metadata post-processing, the
    pythonfmu version used and the fixed-parameter guard (its source, flags and compiler,
    or none: :func:`orchestrator.building.guard.identity`). ``cc``: the C compiler (None:
    none; default: look it up)."""
    script = SOURCES / PYTHON_FMUS[fmu_name]
    laws = sorted(p for p in LAWS.rglob("*.py"))  # agv_laws/fmi3/ too: the FMU carries it
    made_by = [Path(__file__), Path(model_description.__file__),  # the build, post-processing
               Path(documentation.__file__), Path(documentation.binaries.__file__),
               Path(guard.__file__)]
    h = hashlib.sha256(_files_hash([script] + laws + made_by).encode())
    h.update(_pythonfmu_version().encode())
    h.update(guard.identity(guard.cc_or_none() if cc is False else cc).encode())
    return h.hexdigest()


@functools.lru_cache(maxsize=None)
def _pythonfmu_version():
    try:
        from importlib.metadata import version
        return version("pythonfmu")
    except Exception:
        return "unknown"


def stale(fmu_dir=FMU_DIR):
    """Names of the Python FMUs that are missing, older than their sources, or not the files
    the build wrote (checksum)."""
    recorded = manifest(fmu_dir)
    cc = guard.cc_or_none()
    out = []
    for name in PYTHON_FMUS:
        if not (SOURCES / PYTHON_FMUS[name]).exists():
            continue
        if recorded.get(name) != source_hash(name, cc) or not intact(name, fmu_dir, recorded):
            out.append(name)
    return out


def build(names=None, fmu_dir=FMU_DIR, log=None):
    """Build ``names`` (default: all) into ``fmu_dir``; return the list built."""
    require_checkout("building the FMUs")
    full = names is None  # a full build also compiles the C FMUs (orchestrator.building.build_c)
    names = [n for n in (names or PYTHON_FMUS) if (SOURCES / PYTHON_FMUS[n]).exists()]
    from orchestrator.cosim import fmu_store
    fmu_dir = fmu_store.claim(fmu_dir, names)  # the project's directory, no user's file replaced
    cc = guard.cc_or_none()  # None: the FMUs keep pythonfmu's binary unguarded (fmi2Fatal)
    if log and cc is None:
        log("no C compiler: the pythonfmu FMUs get no fixed-parameter guard (a write to a "
            "fixed parameter after initialisation is fmi2Fatal, not fmi2Error)")
    from orchestrator.files import private_temporary
    with private_temporary("build") as tmp:  # in this process's private, marked directory
        built = {}
        for name in names:
            script = SOURCES / PYTHON_FMUS[name]
            cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), str(LAWS),
                   "-d", tmp, "--no-external-tool",
                   "--handle-state", "--serialize-state"]  # agv_laws.fmi_adapter.fmi2_slave
            proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
            out = Path(tmp) / name
            if proc.returncode in (-signal.SIGINT, -signal.SIGTERM):
                raise KeyboardInterrupt
            if proc.returncode != 0 or not out.is_file():
                last = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
                raise BuildError(f"building {name} from {script.name} failed: {last[0]}")
            add_metadata(out, cc)
            built[name] = source_hash(name, cc)
            if log:
                log(f"built {name}")
        install(built, tmp, fmu_dir)
    if not full:
        return list(built)
    native = build_c.build(fmu_dir=fmu_dir, log=log)
    from orchestrator.building import build_c3, fmi3  # the FMI 3.0 versions, from the FMI 2.0 FMUs
    built3 = fmi3.build(fmu_dir=Path(fmu_dir) / "fmi3", fmi2_dir=fmu_dir, log=log)
    built3 += build_c3.build(fmu_dir=Path(fmu_dir) / "fmi3", fmi2_dir=fmu_dir, log=log)
    return list(built) + native + [f"fmi3/{n}" for n in built3]


def python_host():
    """What the pythonfmu FMUs built here need of a host's Python: the CPython version the
    build ran (the FMU's code runs in the host's interpreter) and the project's
    Requires-Python."""
    from importlib import metadata
    try:
        requires = metadata.metadata("agv-cosim")["Requires-Python"] or ""
    except metadata.PackageNotFoundError:
        requires = ""
    host = {"cpython": f"{sys.version_info[0]}.{sys.version_info[1]}"}
    if requires:
        host["requiresPython"] = requires
    return host


DOCUMENTATION = documentation.PAGE


def add_metadata(fmu, cc=None):
    """Rewrite the modelDescription.xml in the FMU zip ``fmu`` with units and the default
    experiment (:func:`orchestrator.building.model_description.add_metadata`), add
    ``documentation/index.html`` (:mod:`orchestrator.building.documentation`) and, with the C
    compiler ``cc``, put the fixed-parameter guard in front of pythonfmu's linux64 binary
    (:mod:`orchestrator.building.guard`: the guard is ``binaries/linux64/<id>.so``,
    pythonfmu's binary ``<id>_pythonfmu.so``); every other member is copied unchanged."""
    fmu = Path(fmu)
    tmp = fmu.with_name(fmu.name + ".tmp")
    linux = f"binaries/linux64/{fmu.stem}.so"
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        xml = model_description.add_metadata(zin.read("modelDescription.xml"), python_host())
        binary = zin.read(linux)
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = xml
            elif item.filename == linux and cc is not None:
                zout.writestr(item, guard.compile_guard(xml, fmu.with_name(fmu.stem + "-guard"), cc))
                inner = zipfile.ZipInfo(f"binaries/linux64/{guard.inner_name(fmu.stem)}", item.date_time)
                inner.compress_type, inner.external_attr = item.compress_type, item.external_attr
                item = inner
            if item.filename != DOCUMENTATION:
                zout.writestr(item, data)
        law = documentation.script_docstring(SOURCES / PYTHON_FMUS[fmu.name])
        zout.writestr(DOCUMENTATION, documentation.index_html(
            xml, law, documentation.requirement(xml, binary)))
    os.replace(tmp, fmu)


def ensure_built(fmu_dir=FMU_DIR, log=None):
    """Build whatever is missing or stale; return the list built."""
    require_checkout("building the FMUs")
    todo = stale(fmu_dir)
    built = (build(todo, fmu_dir, log) if todo else []) + build_c.ensure_built(fmu_dir, log)
    from orchestrator.building import build_c3, fmi3  # the FMI 3.0 versions follow the FMI 2.0 FMUs
    built3 = fmi3.ensure_built(Path(fmu_dir) / "fmi3", fmu_dir, log)
    built3 += build_c3.ensure_built(Path(fmu_dir) / "fmi3", fmu_dir, log)
    return built + [f"fmi3/{n}" for n in built3]

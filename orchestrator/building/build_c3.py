"""The FMI 3.0 versions of the native twins (issue #32): ``fmus/fmi3/<Name>C.fmu``.

The same model file ``sources/c/<Name>C.c`` and the same runtime core (``agv_fmu.c``,
``agv_pymath.c``) as the FMI 2.0 twin built by :mod:`orchestrator.building.build_c`, on the
FMI 3.0 entry points ``agv_fmi3.c`` instead of ``agv_fmi2.c``; nothing about a block is
written twice. Its interface is generated like the FMI 2.0 twin's:

- the model description is the FMI 2.0 twin's (itself from the Python FMU's, from the
  block's ``Var`` rows) translated as the Python FMUs' are
  (:func:`description`): Float64 reals,
  Int32 integer parameters, the same names, value references, units, bounds, dependencies,
  documentation and experiment, plus ``time``;
- ``fmu_vars.h`` is generated from that model description
  (:func:`orchestrator.building.model_description.c_header`: its instantiation token, which
  the binary checks, ``AGV_VR_TIME`` and, with Model Exchange, the states and derivatives);
- Model Exchange: a twin whose Python twin's FMI 3.0 FMU declares ``<ModelExchange>`` (the
  AgvPlant) declares it too, with the same derivatives, value references and structure,
  taken from that FMU's model description by the same code
  (:func:`orchestrator.building.fmi3.translate`), event indicators included; its model file
  provides the states, the right-hand side, the event indicators and the discrete update to
  the runtime (``AGV_MODEL_CONTINUOUS``, ``agv_fmu.h``).

So it is built after the FMI 2.0 twin (its page, retitled, is the FMU's documentation) and
the Python FMI 3.0 FMUs.
Binaries: ``binaries/x86_64-linux/<Name>C.so`` and, with MinGW-w64
(:func:`orchestrator.building.build_c.mingw`), ``binaries/x86_64-windows/<Name>C.dll``, with
build_c's flags; the C sources are in ``sources/`` with FMI 3.0's
``sources/buildDescription.xml``. The source hash covers the model file, the runtime, the
FMI 2.0 and Python FMI 3.0 twins' recorded hashes, the generators, the FMI 3.0 header, the
flags and the compilers.
"""

import hashlib
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from orchestrator.building import build_c, documentation, fmi3, model_description
from orchestrator.cosim.fmu_store import install, intact, manifest
from orchestrator.errors import BuildError
from orchestrator.paths import FMU_DIR
from orchestrator.toolchain import compiler_version

FMI3_DIR = fmi3.FMI3_DIR
# the core and the math of build_c.RUNTIME, with the FMI 3.0 entry points
RUNTIME = tuple("agv_fmi3.c" if f == "agv_fmi2.c" else f for f in build_c.RUNTIME)
LINUX, WINDOWS = "x86_64-linux", "x86_64-windows"  # FMI 3.0's platform names of linux64, win64
BUILD_DESCRIPTION = "sources/buildDescription.xml"


def available():
    """The FMI 3.0 native twins the build makes: those of :func:`build_c.available`."""
    return build_c.available()


def description(native_xml2_bytes, model_identifier, model_exchange=None):
    """The FMI 3.0 model description (bytes) of the native twin ``model_identifier``: its FMI 2.0
    model description ``native_xml2_bytes`` (from the Python FMU's, from the block's ``Var``
    rows) translated as the Python FMUs' are (:func:`orchestrator.building.fmi3.translate`: the
    same variables, value references, units, bounds, dependencies, experiment and capability
    flags, plus ``time``), co-simulation and, with ``model_exchange`` (the Python twin's FMI
    3.0 model description, an Element, when it declares Model Exchange), Model Exchange with
    its derivatives (:func:`python_model_exchange`), with an instantiation token of its interface
    (name-based, like the FMI 2.0 GUID), no generation date and the one log category the
    runtime uses. The C sources are listed in ``sources/buildDescription.xml``
    (:func:`orchestrator.building.model_description.build_description`), FMI 3.0's place for
    them."""
    root = ET.fromstring(native_xml2_bytes)
    if root.find("CoSimulation").get("modelIdentifier") != model_identifier:
        raise BuildError(f"{model_identifier}: the FMI 2.0 model description is "
                         f"{root.find('CoSimulation').get('modelIdentifier')}'s")
    interface = model_description.interface_key(native_xml2_bytes)
    token = str(uuid.uuid5(model_description._GUID_NAMESPACE, f"{model_identifier}\nFMI 3.0\n{interface}"))
    categories = ET.Element("LogCategories")
    ET.SubElement(categories, "Category", name="logStatusError", description="Log messages with fmi3Error status.")
    return fmi3.translate(native_xml2_bytes, token=token, tool=root.get("generationTool"), categories=categories,
                          model_exchange=model_exchange)


def python_model_exchange(fmu_name, fmi3_dir=FMI3_DIR):
    """The Python twin's FMI 3.0 model description (an Element) if it declares Model Exchange,
    else None: what the FMI 3.0 twin ``fmu_name`` declares beside co-simulation."""
    python = build_c.PYTHON_TWINS[fmu_name]
    xml = _member(Path(fmi3_dir) / python, "modelDescription.xml",
                  f"the Python twin whose Model Exchange the FMI 3.0 {fmu_name} declares")
    root = ET.fromstring(xml)
    return root if root.find("ModelExchange") is not None else None


def _member(fmu, member, why):
    """``member`` (bytes) of the FMU zip ``fmu``; BuildError saying ``why`` it is needed."""
    try:
        with zipfile.ZipFile(fmu) as z:
            return z.read(member)
    except (OSError, KeyError, zipfile.BadZipFile):
        raise BuildError(f"{Path(fmu).name} is {why}, and is missing or unreadable in "
                         f"{Path(fmu).parent}: run `python -m orchestrator build`") from None


def _inputs(fmu_name, fmi2_dir):
    """The FMI 2.0 twin's model description and documentation page (bytes), what the FMI 3.0
    twin ``fmu_name`` is made from."""
    twin2 = Path(fmi2_dir) / fmu_name
    why = f"what the FMI 3.0 {fmu_name} is generated from"
    return _member(twin2, "modelDescription.xml", why), _member(twin2, documentation.PAGE, why)


def source_hash(fmu_name, cc=None, fmi2_dir=FMU_DIR, win=None, fmi3_dir=FMI3_DIR):
    """Hash of everything the FMI 3.0 twin ``fmu_name`` is made of (module docstring)."""
    cc = cc or build_c.compiler()
    win = build_c.mingw() if win is None else win
    h = hashlib.sha256()
    files = [build_c.model_source(fmu_name)]
    files += [build_c.C_SOURCES / f for f in RUNTIME + build_c.RUNTIME_HEADERS]
    files += [Path(__file__), Path(model_description.__file__), Path(fmi3.__file__),
              build_c.fmi_headers() / "fmi3Functions.h"]
    for p in files:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    h.update((manifest(fmi2_dir).get(fmu_name) or "none").encode())  # the FMI 2.0 twin it translates
    h.update((manifest(fmi3_dir).get(build_c.PYTHON_TWINS[fmu_name]) or "none").encode())  # its ME
    h.update(" ".join(build_c.CFLAGS + build_c.WIN64_CFLAGS).encode())
    h.update(compiler_version(cc).encode())
    h.update(build_c._file_identity(win).encode() if win else b"no win64")
    return h.hexdigest()


def build_one(fmu_name, out_dir, cc, fmi2_dir=FMU_DIR, *, win=None, defines=(), fmi3_dir=FMI3_DIR):
    """Generate and compile the FMI 3.0 twin ``fmu_name`` into ``out_dir``; return its path.
    ``fmi2_dir``: where the FMI 2.0 twin is; ``fmi3_dir``: the Python FMI 3.0 twin; ``win``,
    ``defines``: as :func:`build_c.build_one`."""
    model_id = Path(fmu_name).stem
    src = build_c.model_source(fmu_name)
    if not src.is_file():
        raise BuildError(f"{fmu_name}: no model file {src.name} in sources/c")
    xml2, page = _inputs(fmu_name, fmi2_dir)
    xml = description(xml2, model_id, python_model_exchange(fmu_name, fmi3_dir))
    sources = (src.name,) + RUNTIME
    gen = Path(out_dir) / f"{model_id}-generated3"
    gen.mkdir(parents=True, exist_ok=True)
    (gen / "fmu_vars.h").write_text(model_description.c_header(xml, build_c.PYTHON_TWINS[fmu_name]))
    members = [(BUILD_DESCRIPTION, model_description.build_description(model_id, sources)),
               (documentation.PAGE, fmi3.retitled(page.decode("utf-8"), xml))]
    return build_c._package(Path(out_dir) / fmu_name, xml, gen, sources, cc=cc, win=win, defines=defines,
                            platforms=(LINUX, WINDOWS), version="FMI 3.0 ", extra=lambda so: members)


def stale(fmu_dir=FMI3_DIR, fmi2_dir=FMU_DIR, log=None):
    """Names of the FMI 3.0 twins missing or older than their sources ([] without a compiler)."""
    cc = build_c._compiler_or_none(log)
    if cc is None:
        return []
    recorded, win = manifest(fmu_dir), build_c.mingw()
    out = []
    for n in available():
        try:
            fresh = recorded.get(n) == source_hash(n, cc, fmi2_dir, win, fmu_dir)
        except BuildError:  # a twin it is made from is missing: building will say so
            fresh = False
        if not fresh or not intact(n, fmu_dir, recorded):
            out.append(n)
    return out


def build(names=None, fmu_dir=FMI3_DIR, fmi2_dir=FMU_DIR, log=None):
    """Build ``names`` (default: every FMI 3.0 twin) into ``fmu_dir`` from the FMI 2.0 twins in
    ``fmi2_dir``; return the list built."""
    names = available() if names is None else [n for n in names if n in available()]
    if not names:
        return []
    cc = build_c._compiler_or_none(None)  # build_c has said why there are no native FMUs
    if cc is None:
        return []
    win = build_c.mingw()
    from orchestrator.cosim import fmu_store
    from orchestrator.files import private_temporary
    fmu_dir = fmu_store.claim(fmu_dir, names)
    with private_temporary("buildc3") as tmp:
        built = {}
        for name in names:
            build_one(name, tmp, cc, fmi2_dir, win=win, fmi3_dir=fmu_dir)
            built[name] = source_hash(name, cc, fmi2_dir, win, fmu_dir)
            if log:
                log(f"built fmi3/{name} (native C, {LINUX}" + (f" + {WINDOWS})" if win else ")"))
        install(built, tmp, fmu_dir)
    return list(built)


def ensure_built(fmu_dir=FMI3_DIR, fmi2_dir=FMU_DIR, log=None):
    """Build whichever FMI 3.0 twin is missing or stale; return the list built."""
    todo = stale(fmu_dir, fmi2_dir)
    return build(todo, fmu_dir, fmi2_dir, log) if todo else []

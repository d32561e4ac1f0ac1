"""The FMI 3.0 versions of the native twins (issue #32): ``fmus/fmi3/<Name>C.fmu``.

The same model file ``sources/c/<Name>C.c`` and the same runtime core (``agv_fmu.c``,
``agv_pymath.c``) as the FMI 2.0 twin built by :mod:`orchestrator.building.build_c`, on the
FMI 3.0 entry points ``agv_fmi3.c`` instead of ``agv_fmi2.c``; nothing about a block is
written twice. Its interface is generated like the FMI 2.0 twin's:

- the model description is the Python FMU's FMI 3.0 one (``fmus/fmi3/<Name>.fmu``, built by
  :mod:`orchestrator.building.fmi3` from the FMI 2.0 one, itself from the block's ``Var``
  rows) with the twin's identity and the FMI 2.0 twin's capability flags
  (:func:`orchestrator.building.model_description.native_fmi3_description`): Float64 reals,
  Int32 integer parameters, the same names, value references, units, bounds, dependencies,
  documentation and experiment, plus ``time``;
- ``fmu_vars.h`` is generated from that model description
  (:func:`orchestrator.building.model_description.c_header`: its instantiation token, which
  the binary checks, and ``AGV_VR_TIME``).

So it is built after the FMI 2.0 twin (its page, retitled, is the FMU's documentation) and
after the Python FMU's FMI 3.0 version. Binaries: ``binaries/x86_64-linux/<Name>C.so`` and,
with MinGW-w64 (:func:`orchestrator.building.build_c.mingw`), ``binaries/x86_64-windows/
<Name>C.dll``, with build_c's flags; the C sources are in ``sources/`` with FMI 3.0's
``sources/buildDescription.xml``. The source hash covers the model file, the runtime, the
Python FMU's FMI 3.0 interface, the FMI 2.0 twin's recorded hash, the generators, the FMI
3.0 header, the flags and the compilers.
"""

import hashlib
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


def _member(fmu, member, why):
    """``member`` (bytes) of the FMU zip ``fmu``; BuildError saying ``why`` it is needed."""
    try:
        with zipfile.ZipFile(fmu) as z:
            return z.read(member)
    except (OSError, KeyError, zipfile.BadZipFile):
        raise BuildError(f"{Path(fmu).name} is {why}, and is missing or unreadable in "
                         f"{Path(fmu).parent}: run `python -m orchestrator build`") from None


def _inputs(fmu_name, fmi2_dir, fmu_dir):
    """The Python FMU's FMI 3.0 model description and the FMI 2.0 twin's model description
    and documentation page (bytes) the FMI 3.0 twin ``fmu_name`` is made from."""
    python = Path(fmu_dir) / build_c.PYTHON_TWINS[fmu_name]
    twin2 = Path(fmi2_dir) / fmu_name
    xml3 = _member(python, "modelDescription.xml", f"what the FMI 3.0 {fmu_name} is generated from")
    xml2 = _member(twin2, "modelDescription.xml", f"what the FMI 3.0 {fmu_name} takes its flags from")
    page = _member(twin2, documentation.PAGE, f"what the FMI 3.0 {fmu_name} takes its page from")
    return xml3, xml2, page


def source_hash(fmu_name, cc=None, fmi2_dir=FMU_DIR, fmu_dir=FMI3_DIR, win=None):
    """Hash of everything the FMI 3.0 twin ``fmu_name`` is made of (module docstring)."""
    cc = cc or build_c.compiler()
    win = build_c.mingw() if win is None else win
    h = hashlib.sha256()
    files = [build_c.model_source(fmu_name)]
    files += [build_c.C_SOURCES / f for f in RUNTIME + build_c.RUNTIME_HEADERS]
    files += [Path(__file__), Path(model_description.__file__), build_c.fmi_headers() / "fmi3Functions.h"]
    for p in files:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    xml3 = _member(Path(fmu_dir) / build_c.PYTHON_TWINS[fmu_name], "modelDescription.xml",
                   f"what the FMI 3.0 {fmu_name} is generated from")
    h.update(model_description.interface_key(xml3).encode())
    h.update((manifest(fmi2_dir).get(fmu_name) or "none").encode())  # the FMI 2.0 twin: its page
    h.update(" ".join(build_c.CFLAGS + build_c.WIN64_CFLAGS).encode())
    h.update(compiler_version(cc).encode())
    h.update(build_c._file_identity(win).encode() if win else b"no win64")
    return h.hexdigest()


def build_one(fmu_name, out_dir, cc, fmi2_dir=FMU_DIR, fmu_dir=FMI3_DIR, *, win=None, defines=()):
    """Generate and compile the FMI 3.0 twin ``fmu_name`` into ``out_dir``; return its path.
    ``fmi2_dir``: where the FMI 2.0 twin is, ``fmu_dir``: where the Python FMU's FMI 3.0
    version is; ``win``, ``defines``: as :func:`build_c.build_one`."""
    model_id = Path(fmu_name).stem
    src = build_c.model_source(fmu_name)
    if not src.is_file():
        raise BuildError(f"{fmu_name}: no model file {src.name} in sources/c")
    xml3, xml2, page = _inputs(fmu_name, fmi2_dir, fmu_dir)
    xml = model_description.native_fmi3_description(xml3, xml2, model_id)
    sources = (src.name,) + RUNTIME
    gen = Path(out_dir) / f"{model_id}-generated3"
    gen.mkdir(parents=True, exist_ok=True)
    (gen / "fmu_vars.h").write_text(model_description.c_header(xml, build_c.PYTHON_TWINS[fmu_name]))
    paths = [str(build_c.C_SOURCES / s) for s in sources]
    macros = [f"-D{d}" for d in defines]
    includes = [f"-I{gen}", f"-I{build_c.C_SOURCES}", f"-I{build_c.fmi_headers()}"]
    so = gen / f"{model_id}.so"
    build_c._compile([cc, *build_c.CFLAGS, *macros, *includes, *paths, "-o", str(so), "-lm"],
                     fmu_name, f"FMI 3.0 {LINUX}")
    dll = None
    if win:
        dll = gen / f"{model_id}.dll"
        build_c._compile([win, *build_c.WIN64_CFLAGS, *macros, *includes, *paths, "-o", str(dll)],
                         fmu_name, f"FMI 3.0 {WINDOWS}")
    fmu = Path(out_dir) / fmu_name
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml)
        z.write(so, f"binaries/{LINUX}/{model_id}.so")
        if dll is not None:
            z.write(dll, f"binaries/{WINDOWS}/{model_id}.dll")
        for s in sources + build_c.RUNTIME_HEADERS:
            z.write(build_c.C_SOURCES / s, f"sources/{s}")
        z.write(gen / "fmu_vars.h", "sources/fmu_vars.h")
        z.writestr(BUILD_DESCRIPTION, model_description.build_description(model_id, sources))
        z.writestr(documentation.PAGE, fmi3.retitled(page.decode("utf-8"), xml))
    return fmu


def stale(fmu_dir=FMI3_DIR, fmi2_dir=FMU_DIR, log=None):
    """Names of the FMI 3.0 twins missing or older than their sources ([] without a compiler)."""
    cc = build_c._compiler_or_none(log)
    if cc is None:
        return []
    recorded, win = manifest(fmu_dir), build_c.mingw()
    out = []
    for n in available():
        try:
            fresh = recorded.get(n) == source_hash(n, cc, fmi2_dir, fmu_dir, win)
        except BuildError:  # a twin it is made from is missing: building will say so
            fresh = False
        if not fresh or not intact(n, fmu_dir, recorded):
            out.append(n)
    return out


def build(names=None, fmu_dir=FMI3_DIR, fmi2_dir=FMU_DIR, log=None):
    """Build ``names`` (default: every FMI 3.0 twin) into ``fmu_dir`` from the FMI 2.0 twins in
    ``fmi2_dir`` and the Python FMUs' FMI 3.0 versions in ``fmu_dir``; return the list built."""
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
            build_one(name, tmp, cc, fmi2_dir, fmu_dir, win=win)
            built[name] = source_hash(name, cc, fmi2_dir, fmu_dir, win)
            if log:
                log(f"built fmi3/{name} (native C, {LINUX}" + (f" + {WINDOWS})" if win else ")"))
        install(built, tmp, fmu_dir)
    return list(built)


def ensure_built(fmu_dir=FMI3_DIR, fmi2_dir=FMU_DIR, log=None):
    """Build whichever FMI 3.0 twin is missing or stale; return the list built."""
    todo = stale(fmu_dir, fmi2_dir)
    return build(todo, fmu_dir, fmi2_dir, log) if todo else []

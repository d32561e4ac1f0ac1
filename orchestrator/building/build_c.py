"""Build the native (C) FMUs from ``sources/c/`` into ``fmus/`` with the system C compiler.

Every Python FMU has a native twin (``NATIVE_TWINS``): ``<Name>C.fmu``, modelIdentifier
``<Name>C``, the same interface and law, no Python at run time. A twin is one model file
``sources/c/<Name>C.c`` plus the common runtime (``agv_fmu.c``: the instance, values and
state, ``agv_fmi2.c``: every FMI 2.0 function, ``agv_pymath.c``: the laws' hypot, CPython's
repr); its FMI 3.0 version, the same model file on ``agv_fmi3.c``, is
:mod:`orchestrator.building.build_c3`'s. Its interface is generated, never written by
hand: the model description is the Python FMU's (built first), renamed
(``orchestrator.building.model_description.native_description``), and the C header ``fmu_vars.h``
with the GUID, value references and start values is generated from that
(``c_header``), so an interface change of a Python FMU reaches its twin at the next
build, and the binary checks the GUID of its own model description.

Binaries: ``binaries/linux64/<Name>C.so`` with ``$CC``/gcc/cc, and
``binaries/win64/<Name>C.dll`` cross-compiled with MinGW-w64
(``x86_64-w64-mingw32-gcc``, Debian package gcc-mingw-w64-x86-64) when it is installed;
without it the FMUs are linux64-only and the build says so. Without any C compiler the
native FMUs are skipped with a note (the Python FMUs work alone). Both compilers get
``-ffp-contract=off`` (no fused multiply-add: the C arithmetic rounds exactly like the
Python FMUs'). The FMU also carries its C sources (``sources/``).

The zips are written in a temporary directory and moved into ``fmus/`` under the same lock
and manifest as the Python FMUs (see :mod:`orchestrator.building.build`); the manifest hash covers
the model file, the runtime, the Python twin's interface, the generator
(``model_description.py``), the flags, the C compiler's version and the cross compiler's
file (or its absence).
"""

import hashlib
import os
import shutil
import zipfile
from pathlib import Path

from orchestrator.building import documentation, model_description
from orchestrator.cosim.fmu_store import PYTHON_FMUS, install, intact, manifest
from orchestrator.cosim.system import NATIVE_TWINS  # the one table of Python FMU -> native twin
from orchestrator.errors import BuildError
from orchestrator.paths import FMU_DIR, ROOT, SOURCES_DIR
from orchestrator.toolchain import compile_bounded, compiler, compiler_version, first_error

C_SOURCES = ROOT / "sources" / "c"
# Python FMU file name -> its native twin (same interface, value references and law). The
# native set of a system is this table applied to each component's FMU file name.
PYTHON_TWINS = {native: python for python, native in NATIVE_TWINS.items()}
# the common runtime, compiled into every native FMU (headers are shipped in sources/ too): the
# version-neutral core, the FMI 2.0 entry points (FMI 3.0: agv_fmi3.c, build_c3) and the math
RUNTIME = ("agv_fmu.c", "agv_fmi2.c", "agv_pymath.c")
RUNTIME_HEADERS = ("agv_fmu.h", "agv_pymath.h")
# -ffp-contract=off: no fused multiply-add, so the C arithmetic rounds exactly like the
# Python FMU's (same IEEE double operations in the same order). -fvisibility=hidden: only
# the FMI functions are exported, so FMUs loaded into one process never bind each other's
# runtime symbols.
# -s: stripped (no symbol table beyond the dynamic one); -Wl,--hash-style=both: the classic
# DT_HASH next to DT_GNU_HASH, for the dynamic loaders of old glibc systems (issue #19: the
# binaries load on glibc 2.17; tests/native/test_binaries.py reads every version they need).
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fvisibility=hidden",
          "-s", "-Wl,--hash-style=both", "-Wall", "-Wextra")
# win64: a DLL exports exactly the FMI2_Export (dllexport) functions; libgcc linked in, so
# the DLL needs only KERNEL32.dll and msvcrt.dll, present on every Windows
WIN64_CFLAGS = ("-std=c99", "-O2", "-shared", "-ffp-contract=off", "-static-libgcc", "-s",
                "-Wall", "-Wextra")
MINGW_CC = "x86_64-w64-mingw32-gcc"
MINGW_HINT = "apt-get install gcc-mingw-w64-x86-64"


def model_source(fmu_name):
    """``sources/c/<Name>C.c`` of native FMU ``fmu_name``."""
    return C_SOURCES / (Path(fmu_name).stem + ".c")


def available():
    """The native FMUs that are built: those whose Python twin the build makes
    (``build.PYTHON_FMUS``) and whose model file exists."""
    return [n for n, py in PYTHON_TWINS.items() if py in PYTHON_FMUS and model_source(n).is_file()]


def built_twins():
    """``{Python FMU: native FMU}`` of the twins the build makes (``available``)."""
    return {PYTHON_TWINS[n]: n for n in available()}


def mingw():
    """The MinGW-w64 cross compiler for win64 ($AGV_MINGW_CC or x86_64-w64-mingw32-gcc), or
    None."""
    name = os.environ.get("AGV_MINGW_CC", MINGW_CC)
    return shutil.which(name) if name else None


def fmi_headers():
    """The directory holding fmi2Functions.h from the installed fmpy."""
    import fmpy
    d = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (d / "fmi2Functions.h").is_file():
        raise BuildError(f"fmpy's FMI 2.0 headers not found in {d}")
    return d


def _file_identity(path):
    """A cheap identity of an installed tool (path, size, modification time): asking the
    cross compiler for its version would cost a subprocess in every run's staleness check."""
    st = os.stat(path)
    return f"{os.path.realpath(path)} {st.st_size} {st.st_mtime_ns}"


def _twin_description(fmu_name, fmu_dir):
    """The Python twin's (post-processed) modelDescription.xml, bytes."""
    twin = Path(fmu_dir) / PYTHON_TWINS[fmu_name]
    try:
        with zipfile.ZipFile(twin) as z:
            return z.read("modelDescription.xml")
    except (OSError, KeyError, zipfile.BadZipFile):
        raise BuildError(f"{fmu_name} is generated from {twin.name}, which is missing or "
                         f"unreadable in {fmu_dir}: build the Python FMUs first") from None


def source_hash(fmu_name, cc=None, fmu_dir=FMU_DIR, win=None):
    """Hash of everything a native FMU is made of: model file, runtime, its Python twin's
    interface, the generator (model_description.py), headers, flags and compilers."""
    cc = cc or compiler()
    win = mingw() if win is None else win
    h = hashlib.sha256()
    files = [model_source(fmu_name)] + [C_SOURCES / f for f in RUNTIME + RUNTIME_HEADERS]
    files += [Path(model_description.__file__), Path(documentation.__file__),
              Path(documentation.binaries.__file__), fmi_headers() / "fmi2Functions.h",
              SOURCES_DIR / PYTHON_FMUS[PYTHON_TWINS[fmu_name]]]  # its docstring: the page
    for p in files:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    h.update(model_description.interface_key(_twin_description(fmu_name, fmu_dir)).encode())
    h.update(" ".join(CFLAGS + WIN64_CFLAGS).encode())
    h.update(compiler_version(cc).encode())
    h.update(_file_identity(win).encode() if win else b"no win64")
    return h.hexdigest()


def _compile(cmd, fmu_name, target):
    proc = compile_bounded(cmd, f"{fmu_name} for {target}")
    if proc.returncode != 0 or not Path(cmd[cmd.index("-o") + 1]).is_file():
        raise BuildError(f"compiling {fmu_name} for {target} failed: {first_error(proc)}")


def build_one(fmu_name, out_dir, cc, fmu_dir=FMU_DIR, win=None, defines=()):
    """Generate and compile native FMU ``fmu_name`` into ``out_dir``; return its path.
    ``win``: the MinGW-w64 compiler (None: no win64 binary); ``defines``: extra -D macros
    (test builds, e.g. AGV_FAULT_ERROR_AT=0.5)."""
    model_id = Path(fmu_name).stem
    src = model_source(fmu_name)
    if not src.is_file():
        raise BuildError(f"{fmu_name}: no model file {src.relative_to(ROOT)}")
    sources = (src.name,) + RUNTIME
    # <SourceFiles>: what a tool compiles (FMI 2.0); the headers are in sources/ beside them
    xml = model_description.native_description(_twin_description(fmu_name, fmu_dir), model_id, sources)
    gen = Path(out_dir) / f"{model_id}-generated"
    gen.mkdir(parents=True, exist_ok=True)
    (gen / "modelDescription.xml").write_bytes(xml)
    (gen / "fmu_vars.h").write_text(model_description.c_header(xml, PYTHON_TWINS[fmu_name]))
    law = documentation.script_docstring(SOURCES_DIR / PYTHON_FMUS[PYTHON_TWINS[fmu_name]])
    return _package(Path(out_dir) / fmu_name, xml, gen, sources, cc=cc, win=win, defines=defines,
                    platforms=("linux64", "win64"), version="",
                    extra=lambda so: [("documentation/index.html", documentation.index_html(
                        xml, law, documentation.requirement(xml, so.read_bytes())))])


def _package(fmu, xml, gen, sources, *, cc, win, defines, platforms, version, extra):
    """Compile a native FMU and zip it; return ``fmu``, its path.

    Parameters
    ----------
    fmu : Path
        The FMU to write; its stem is the model identifier.
    xml : bytes
        Its modelDescription.xml.
    gen : Path
        The folder of the generated ``fmu_vars.h``, where the binaries are compiled to.
    sources : tuple of str
        The C files of ``sources/c`` to compile: the model file, then the runtime.
    cc, win : str
        The C compiler and the MinGW-w64 one (None: no Windows binary).
    defines : sequence of str
        Extra -D macros (test builds).
    platforms : (str, str)
        The FMI version's folder names under ``binaries/``: Linux, Windows.
    version : str
        Named in a compiler error before the platform (``"FMI 3.0 "`` or ``""``).
    extra : callable
        ``extra(so)``: the (name, text) members written after the sources, given the Linux
        binary's path.
    """
    model_id = fmu.stem
    paths = [str(C_SOURCES / s) for s in sources]
    macros = [f"-D{d}" for d in defines]
    includes = [f"-I{gen}", f"-I{C_SOURCES}", f"-I{fmi_headers()}"]
    linux, windows = platforms
    so = gen / f"{model_id}.so"
    _compile([cc, *CFLAGS, *macros, *includes, *paths, "-o", str(so), "-lm"], fmu.name, version + linux)
    dll = None
    if win:
        dll = gen / f"{model_id}.dll"
        _compile([win, *WIN64_CFLAGS, *macros, *includes, *paths, "-o", str(dll)], fmu.name,
                 version + windows)
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml)
        z.write(so, f"binaries/{linux}/{model_id}.so")
        if dll is not None:
            z.write(dll, f"binaries/{windows}/{model_id}.dll")
        for s in sources + RUNTIME_HEADERS:
            z.write(C_SOURCES / s, f"sources/{s}")
        z.write(gen / "fmu_vars.h", "sources/fmu_vars.h")
        for name, text in extra(so):
            z.writestr(name, text)
    return fmu


def _compiler_or_none(log):
    """The compiler, or None (logged): the C FMUs are optional, a run without them works."""
    try:
        return compiler()
    except BuildError as exc:
        if log:
            log(f"skipped the native FMUs ({', '.join(available())}): {exc}")
        return None


def stale(fmu_dir=FMU_DIR, log=None):
    """Names of the native FMUs that are missing or older than their sources ([] without a
    compiler)."""
    cc = _compiler_or_none(log)
    if cc is None:
        return []
    recorded = manifest(fmu_dir)
    win = mingw()
    out = []
    for n in available():
        try:
            fresh = recorded.get(n) == source_hash(n, cc, fmu_dir, win)
        except BuildError:  # the Python twin is missing: building will say so
            fresh = False
        if not fresh or not intact(n, fmu_dir, recorded):
            out.append(n)
    return out


def build(names=None, fmu_dir=FMU_DIR, log=None):
    """Build ``names`` (default: every native FMU) into ``fmu_dir``; return the list built."""
    names = available() if names is None else [n for n in names if n in available()]
    if not names:
        return []
    cc = _compiler_or_none(log)
    if cc is None:
        return []
    win = mingw()
    if log and not win:
        log(f"native FMUs get linux64 binaries only: {MINGW_CC} not found ({MINGW_HINT} "
            "for win64 binaries)")
    from orchestrator.cosim import fmu_store
    fmu_dir = fmu_store.claim(fmu_dir, names)  # the project's directory, no user's file replaced
    from orchestrator.files import private_temporary
    with private_temporary("buildc") as tmp:  # in this process's private, marked directory
        built = {}
        for name in names:
            build_one(name, tmp, cc, fmu_dir, win)
            built[name] = source_hash(name, cc, fmu_dir, win)
            if log:
                targets = "linux64" + (" + win64" if win else "")
                log(f"built {name} (native C, {targets})")
        install(built, tmp, fmu_dir)
    return list(built)


def ensure_built(fmu_dir=FMU_DIR, log=None):
    """Build whichever native FMU is missing or stale; return the list built."""
    todo = stale(fmu_dir, log)
    return build(todo, fmu_dir, log) if todo else []

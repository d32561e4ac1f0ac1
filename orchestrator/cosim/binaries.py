"""What an FMU brings to run in this process, checked before it is loaded.

- :func:`check_linux_binary`: the FMU's ``binaries/linux64/<id>.so`` is a complete x86-64
  ELF shared object (every loadable segment lies inside the file: a truncated library
  would end the process with SIGBUS when the loader touches a missing page) that exports
  every FMI 2.0 function an importer binds (fmpy binds the common and co-simulation sets
  when it loads a library). A bad binary is a one-line FmuFileError, never a crash or a
  traceback. Parsing uses pyelftools.
- :func:`python_modules`: the Python modules a pythonfmu FMU brings (its slave script and
  the packages bundled in ``resources/``), each with a digest of its files. pythonfmu runs
  every FMU of a process in one interpreter, where a module name is imported once: two FMUs
  that bundle different code under the same name would both run the first one's. The
  master refuses that (:func:`check_module_clashes`), so the code that runs is always the
  code of the FMU the provenance names.
- :func:`check_python_host`: a pythonfmu FMU runs only in a host process with the right
  CPython, pythonfmu, glibc and libstdc++; what is missing is one sentence before loading.
"""

import hashlib
import io
import operator
import posixpath
import re
from collections import namedtuple

from orchestrator.errors import FmuFileError
from orchestrator.paths import relative

FMI2_FUNCTIONS = (  # the common and co-simulation functions of FMI 2.0 (fmi2Functions.h)
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal",
    "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger",
    "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus",
    "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
)


def check_linux_binary(data, where, symbols=FMI2_FUNCTIONS, what="the FMI 2.0 functions"):
    """FmuFileError unless ``data`` (the bytes of a .so) is a complete x86-64 ELF shared
    object exporting ``symbols`` (default :data:`FMI2_FUNCTIONS`; ``what`` names them);
    ``where`` names the library in the message. The stepping kernel is checked the same way
    with its own functions."""
    from elftools.common.exceptions import ELFError
    from elftools.elf.elffile import ELFFile
    if data[:4] != b"\x7fELF":
        raise FmuFileError(f"{where} is not an ELF shared library")
    try:
        elf = ELFFile(io.BytesIO(data))
        if elf.elfclass != 64 or elf["e_machine"] != "EM_X86_64":
            raise FmuFileError(f"{where} is not an x86-64 (linux64) library "
                               f"({elf['e_machine']}, ELF{elf.elfclass})")
        if elf["e_type"] != "ET_DYN":
            raise FmuFileError(f"{where} is not a shared library ({elf['e_type']})")
        for seg in elf.iter_segments():
            if seg["p_type"] == "PT_LOAD" and seg["p_offset"] + seg["p_filesz"] > len(data):
                raise FmuFileError(f"{where} is truncated: a loadable segment ends at byte "
                                   f"{seg['p_offset'] + seg['p_filesz']} of a {len(data)}-byte file")
        dynsym = elf.get_section_by_name(".dynsym")
        exported = set()
        if dynsym is not None:
            exported = {s.name for s in dynsym.iter_symbols()
                        if s["st_shndx"] != "SHN_UNDEF" and s["st_info"]["type"] == "STT_FUNC"}
    except (ELFError, ValueError, KeyError, IndexError, OSError, AssertionError) as exc:
        raise FmuFileError(f"{where} is not a valid ELF library "
                           f"({str(exc).splitlines()[0][:80] if str(exc) else type(exc).__name__})") from None
    missing = [f for f in symbols if f not in exported]
    if missing:
        raise FmuFileError(f"{where} does not export {what} "
                           f"({len(missing)} missing, e.g. {missing[0]})")


def python_modules(archive):
    """``{module name: digest}`` of a pythonfmu FMU (an open ZipFile): its slave script and
    every top-level module or package in ``resources/``; empty for other FMUs."""
    names = archive.namelist()
    if "resources/slavemodule.txt" not in names:
        return {}
    groups = {}
    for n in names:
        if not n.startswith("resources/") or n.endswith("/"):
            continue
        rel = n[len("resources/"):]
        top, _, rest = rel.partition("/")
        if rest:  # a package (or data folder) of the FMU
            if "__pycache__" in rest.split("/"):
                continue
            groups.setdefault(top, []).append(n)
        elif top.endswith(".py"):
            groups.setdefault(top[:-3], []).append(n)
    out = {}
    for module, members in sorted(groups.items()):
        h = hashlib.sha256()
        for m in sorted(members):
            h.update(posixpath.relpath(m, "resources").encode() + b"\0")
            h.update(archive.read(m))
        out[module] = h.hexdigest()
    return out


_LOADED = {}  # module name -> (digest, FMU file) of the pythonfmu code this process runs


def check_module_clashes(files):
    """ConfigError-like FmuFileError if two FMUs (of ``files``: component -> FmuFile, or
    already loaded in this process) bring different code under one Python module name."""
    seen = dict(_LOADED)
    for comp, f in files.items():
        for module, digest in f.python_modules.items():
            other = seen.get(module)
            if other is not None and other[0] != digest:
                raise FmuFileError(
                    f"component {comp}: {relative(f.path)} brings Python module "
                    f"{module!r} with other code than {relative(other[1])} "
                    f"({'loaded earlier in this process' if module in _LOADED else 'in this system'}); "
                    "pythonfmu imports a module name once per process, so both would run the "
                    "first one's code: give the FMU's script and packages names of their own")
            seen[module] = (digest, f.path)


def register_modules(f):
    """Record the Python modules of FMU file ``f`` as loaded in this process."""
    for module, digest in f.python_modules.items():
        _LOADED.setdefault(module, (digest, f.path))



# ---- what a pythonfmu FMU needs of its host (issue #19, point 5) -------------------------
# pythonfmu 0.7.0's binary runs the FMU's Python code in the host process's own CPython: it
# has no libpython of its own (its Py* symbols must already be in the process: a Python host,
# or a host that preloads libpython3.X.so), imports the pythonfmu package bundled in the
# FMU's resources/ there, and needs the glibc and libstdc++ versions its build machine had.
# Without one of them a host says
# "undefined symbol: _Py_NoneStruct" or "[ctor] findClass"; this master says what is missing
# before it loads the FMU. The build records the CPython version in the model description
# (<VendorAnnotations><Tool name="agv-cosim"><PythonHost .../>: build.model_description).
PythonHost = namedtuple("PythonHost", "cpython requires pythonfmu glibc glibcxx")


def _highest(names, prefix):
    found = [tuple(int(p) for p in n[len(prefix):].split(".")) for n in names
             if n.startswith(prefix) and n[len(prefix):].replace(".", "").isdigit()]
    return ".".join(map(str, max(found))) if found else None


def binary_versions(data):
    """The symbol versions the ELF library ``data`` (bytes) needs (.gnu.version_r)."""
    from elftools.elf.elffile import ELFFile
    sec = ELFFile(io.BytesIO(data)).get_section_by_name(".gnu.version_r")
    return [a.name for _, aux in (sec.iter_versions() if sec is not None else ()) for a in aux]


# the FMI 3.0 functions every co-simulation FMU exports (fmi3Functions.h; the project's FMI 3.0
# FMUs export them all): what the master calls, and what tells a complete library
FMI3_FUNCTIONS = (
    "fmi3GetVersion", "fmi3SetDebugLogging", "fmi3InstantiateCoSimulation", "fmi3FreeInstance",
    "fmi3EnterInitializationMode", "fmi3ExitInitializationMode", "fmi3Terminate", "fmi3Reset",
    "fmi3GetFloat64", "fmi3SetFloat64", "fmi3GetInt32", "fmi3SetInt32", "fmi3GetFMUState",
    "fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState",
    "fmi3DeserializeFMUState", "fmi3DoStep",
)
PLATFORMS = {2: "linux64", 3: "x86_64-linux"}  # the Linux binaries' directory per FMI version


def binary_member(model_identifier, fmi=2):
    """The Linux binary of an FMU of FMI version ``fmi`` (2 or 3) in its archive."""
    return f"binaries/{PLATFORMS[fmi]}/{model_identifier}.so"


def guarded_binary(model_identifier, fmi=2):
    """pythonfmu's linux64 binary in an FMU whose ``<id>.so`` is the fixed-parameter guard
    (orchestrator.building.guard): ``binaries/linux64/<id>_pythonfmu.so``, loaded by it
    (FMI 3.0, pythonfmu3's behind orchestrator.building.fmi3's guard: ``binaries/x86_64-linux/``)."""
    return f"binaries/{PLATFORMS[fmi]}/{model_identifier}_pythonfmu.so"


def linux_binaries(archive, model_identifier, fmi=2):
    """``[(member, bytes)]`` of the libraries a host loads from an FMU (an open ZipFile): its
    ``binaries/linux64/<id>.so`` (FMI 3.0: ``binaries/x86_64-linux/``) and, behind the guard
    of a pythonfmu FMU, pythonfmu's binary (``guarded_binary``): what the master checks, and
    whose needs it reads."""
    members = [binary_member(model_identifier, fmi)]
    if guarded_binary(model_identifier, fmi) in archive.namelist():
        members.append(guarded_binary(model_identifier, fmi))
    return [(m, archive.read(m)) for m in members]


def python_host(md_xml, binary):
    """The PythonHost a pythonfmu FMU needs, from its model description (bytes) and Linux
    binary (bytes; or a list of them: the guard and pythonfmu's binary, whose needs add
    up)."""
    import xml.etree.ElementTree as ET
    root = ET.fromstring(md_xml)
    tag = root.find("VendorAnnotations/Tool[@name='agv-cosim']/PythonHost")
    if tag is None:  # FMI 3.0 (orchestrator.building.fmi3): <Annotations><Annotation type=...>
        tag = root.find("Annotations/Annotation[@type='agv-cosim']/PythonHost")
    tool = root.get("generationTool", "")
    versions = [v for b in ([binary] if isinstance(binary, bytes) else binary)
                for v in binary_versions(b)]
    return PythonHost(cpython=tag.get("cpython") if tag is not None else None,
                      requires=tag.get("requiresPython") if tag is not None else None,
                      pythonfmu=tool.split()[-1] if tool.startswith("PythonFMU") else None,
                      glibc=_highest(versions, "GLIBC_"), glibcxx=_highest(versions, "GLIBCXX_"))


def python_host_sentence(req):
    """One sentence: what a host needs to run a pythonfmu FMU with requirements ``req``."""
    built = f"built with CPython {req.cpython}" if req.cpython else "built with CPython"
    runs = f"runs on CPython {req.requires}" if req.requires else "runs on CPython"
    return (f"this pythonfmu {req.pythonfmu or ''} FMU ({built}) {runs} inside the host "
            f"process: the host must be such a Python, or load its libpython3.X.so with "
            f"global symbols (e.g. LD_PRELOAD, and PYTHONHOME for a Python outside /usr) "
            f"before the FMU, on glibc >= {req.glibc} with a libstdc++ providing "
            f"GLIBCXX_{req.glibcxx}").replace("pythonfmu  FMU", "pythonfmu FMU")


_COMPARE = {">=": operator.ge, ">": operator.gt, "<=": operator.le, "<": operator.lt,
            "==": operator.eq, "!=": operator.ne}


def _satisfies(version, spec):
    """Whether ``version`` (a tuple) meets ``spec``, clauses such as ``<3.14,>=3.11`` (each
    compared on as many parts as it names); a clause of another form is not met (an FMU
    whose requirement this check cannot read is not loaded on a guess)."""
    for clause in (c.strip() for c in spec.split(",")):
        m = re.fullmatch(r"(>=|<=|==|!=|>|<)\s*(\d+(?:\.\d+)*)", clause)
        if m is None:
            return False
        want = _version(m.group(2))
        if not _COMPARE[m.group(1)](tuple(version[:len(want)]), want):
            return False
    return True


def _version(text):
    return tuple(int(p) for p in text.split(".") if p.isdigit())


def _host_glibcxx():
    """The highest GLIBCXX version of the libstdc++.so.6 this process would load, or None."""
    import ctypes
    try:
        ctypes.CDLL("libstdc++.so.6")
        with open("/proc/self/maps") as f:
            path = next(line.split()[-1] for line in f if "libstdc++.so.6" in line)
        from elftools.elf.elffile import ELFFile
        with open(path, "rb") as lib:
            sec = ELFFile(lib).get_section_by_name(".gnu.version_d")
            names = [a.name for _, aux in sec.iter_versions() for a in aux]
        return _highest(names, "GLIBCXX_")
    except (OSError, StopIteration, AttributeError):
        return None


def python_host_problem(req):
    """What this process lacks to run a pythonfmu FMU needing ``req`` (None: nothing)."""
    import os
    import sys
    here = sys.version_info[:2]
    if req.requires and not _satisfies(here, req.requires):
        return f"this is CPython {here[0]}.{here[1]}"
    libc = os.confstr("CS_GNU_LIBC_VERSION") if hasattr(os, "confstr") else None
    if req.glibc and (not libc or _version(libc.split()[-1]) < _version(req.glibc)):
        return f"this system has {libc or 'no glibc'}"
    have = _host_glibcxx() if req.glibcxx else None
    if req.glibcxx and (have is None or _version(have) < _version(req.glibcxx)):
        return f"this system's libstdc++ provides up to GLIBCXX_{have}" if have else \
            "this system has no libstdc++.so.6"
    return None


def check_python_host(md_xml, binary, where):
    """FmuFileError with ``python_host_sentence`` if this process cannot run the pythonfmu
    FMU ``where`` (model description and Linux binary, or binaries, as bytes)."""
    req = python_host(md_xml, binary)
    problem = python_host_problem(req)
    if problem:
        raise FmuFileError(f"{where}: {python_host_sentence(req)}; {problem}")

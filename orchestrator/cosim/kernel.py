"""The C stepping kernel (``csrc/agv_kernel.c``): compiled once, loaded once per process.

The master's loop in C (see the C file): the same FMI calls, in the same order, on the
same arrays, without the interpreter and ctypes between them. Python FMUs spend most of
a step in pythonfmu's own per-call work; the kernel removes what the master adds around
it (about 0.6 us of ctypes per call, 17 calls per step in Figure 2).

A library found there is checked before it is loaded, as the FMUs' libraries are (complete
ELF, the kernel's functions exported), rebuilt when it is damaged, and loaded from a private
copy of the checked bytes.

The shared library is compiled with the system C compiler in a subprocess into
``build/kernel/agv_kernel-<hash>.so`` (the hash covers the source, the flags and the
compiler), written under a temporary name and moved into place, so concurrent runs
never load a partial file. Without a compiler, or when compiling fails, ``load()``
returns None with the reason in ``unavailable()`` and the master uses its Python loop,
which computes the same numbers.
"""

import contextlib
import ctypes
import functools
import hashlib
from ctypes import POINTER, c_double, c_int, c_long, c_uint, c_void_p
from pathlib import Path

from orchestrator.paths import BUILD_DIR, SOURCES_DIR

SOURCE = Path(__file__).resolve().parent / "csrc" / "agv_kernel.c"
# compiled into the same library: the CSV number formatter of results.write_csv
CSV_SOURCE = SOURCE.with_name("agv_csv.c")


# the step-visibility rule, one header shared with the plain C host (sources/c/hosts/)
COUPLING_HEADER = SOURCES_DIR / "c" / "hosts" / "agv_coupling.h"


def _sources():
    return (SOURCE, CSV_SOURCE)  # looked up at call time (tests swap SOURCE)
KERNEL_DIR = BUILD_DIR / "kernel"
# -ffp-contract=off: the kernel does no model arithmetic, but keep it from fusing anyway
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-Wall", "-Wextra")

# what the kernel stopped for (enum in agv_kernel.c)
END, SET, STEP, GET, BOUND, MONITOR, STOP = range(7)
FUNCTION = {SET: "fmi2SetReal", STEP: "fmi2DoStep", GET: "fmi2GetReal"}


class Component(ctypes.Structure):
    """agv_component in agv_kernel.c (same field order and types)."""
    _fields_ = [
        ("comp", c_void_p), ("set", c_void_p), ("step", c_void_p), ("get", c_void_p),
        ("in_vr", POINTER(c_uint)), ("nin", c_long), ("in_ptr", POINTER(c_double)),
        ("gather", POINTER(c_long)), ("in_buf", POINTER(c_double)),
        ("out_vr", POINTER(c_uint)), ("nout", c_long), ("out_ptr", POINTER(c_double)),
        ("h_i", c_double), ("every", c_long), ("fmi", c_long),
    ]


_reason = [None]


def unavailable():
    """Why the kernel could not be loaded (None if it was, or was not tried yet)."""
    return _reason[0]


def _library_path(cc):
    from orchestrator.errors import BuildError
    from orchestrator.toolchain import compiler_version
    if not COUPLING_HEADER.is_file():  # the package copied without the project's files
        raise BuildError("the C stepping kernel needs sources/c/hosts/agv_coupling.h (the "
                         "step rule it shares with the C host), which is not installed here "
                         "(pip install <clone> carries it)")
    h = hashlib.sha256()
    for src in (*_sources(), COUPLING_HEADER):
        h.update(src.read_bytes())
    h.update(" ".join(CFLAGS).encode())
    h.update(compiler_version(cc).encode())
    return KERNEL_DIR / f"agv_kernel-{h.hexdigest()[:16]}.so"


SYMBOLS = ("agv_run", "agv_floor", "agv_csv_g10", "agv_layout")  # what the master binds


def _checked(so):
    """The bytes of library ``so`` if it is a complete x86-64 ELF exporting :data:`SYMBOLS`
    (checked as the FMUs' libraries are: a truncated one would end the process with SIGBUS
    when loaded), else None."""
    from orchestrator.cosim.binaries import check_linux_binary
    from orchestrator.errors import FmuFileError
    try:
        data = so.read_bytes()
        check_linux_binary(data, so.name, SYMBOLS, "the kernel's functions")
    except (OSError, FmuFileError):
        return None
    return data


def compile_kernel():
    """Path of the compiled kernel, compiling it first if needed or if the library there is
    damaged (truncated, not ELF, functions missing); BuildError on failure."""
    from orchestrator.errors import BuildError
    from orchestrator.toolchain import compile_bounded, compiler, first_error
    cc = compiler()
    so = _library_path(cc)
    if so.is_file() and _checked(so) is not None:
        return so
    from orchestrator.files import staged_file
    try:
        KERNEL_DIR.mkdir(parents=True, exist_ok=True)
        staged = staged_file(so, mode=None)  # a marked staging directory beside the library
        tmp = staged.__enter__()
    except OSError as exc:
        raise BuildError(f"cannot write the C kernel into {KERNEL_DIR}: {exc}") from None
    with contextlib.ExitStack() as stack:
        stack.push(staged.__exit__)
        proc = compile_bounded([cc, *CFLAGS, f"-I{COUPLING_HEADER.parent}", *map(str, _sources()),
                                "-o", str(tmp), "-lm"], SOURCE.name)
        if proc.returncode != 0:
            raise BuildError(f"compiling {SOURCE.name} failed: {first_error(proc)}")
        if _checked(Path(tmp)) is None:
            raise BuildError(f"compiling {SOURCE.name} gave a library without the kernel's "
                             "functions")
    return so


@functools.lru_cache(maxsize=None)
def _load():
    from orchestrator.errors import BuildError
    try:
        so = compile_kernel()
    except BuildError as exc:
        _reason[0] = str(exc)
        return None
    # load a private copy of bytes that were checked (the shared file may be damaged or
    # replaced by another process between the check and the load)
    data = _checked(so)
    if data is None:
        _reason[0] = f"{so.name} is damaged and could not be rebuilt"
        return None
    from orchestrator.files import private_tmpdir
    private = Path(private_tmpdir("kernel")) / so.name
    private.write_bytes(data)
    lib = ctypes.PyDLL(str(private))  # PyDLL: called with the GIL held (see agv_kernel.c)
    run = lib.agv_run
    run.restype = c_long
    run.argtypes = [POINTER(Component), c_long, POINTER(c_double), POINTER(c_double), c_long,
                    c_int, c_double, c_long, c_long, POINTER(c_double), c_long, c_double,
                    c_long, c_double, POINTER(c_int), POINTER(c_long), POINTER(c_long),
                    POINTER(c_double)]
    floor = lib.agv_floor
    floor.restype = None
    floor.argtypes = [POINTER(Component), c_long, c_double, c_long]
    csv = lib.agv_csv_g10
    csv.restype = c_long
    csv.argtypes = [POINTER(c_double), c_long, c_long, ctypes.c_char_p, c_long]
    lib.agv_layout.restype = c_long
    lib.agv_layout.argtypes = [POINTER(c_long)]
    if layout(lib) != python_layout():  # a mismatch would pass garbage pointers to the FMUs
        _reason[0] = f"{so.name}: agv_component layout differs from kernel.Component"
        return None
    return lib


def layout(lib):
    """(sizeof, field offsets) of agv_component as the compiled kernel sees it."""
    offsets = (c_long * len(Component._fields_))()
    size = lib.agv_layout(offsets)
    return size, list(offsets)


def python_layout():
    """(sizeof, field offsets) of the ctypes mirror ``Component``."""
    return (ctypes.sizeof(Component),
            [getattr(Component, name).offset for name, _ in Component._fields_])


def load():
    """The loaded kernel library, or None (see ``unavailable``)."""
    return _load()


def address(fn):
    """The C address of a ctypes function pointer."""
    return ctypes.cast(fn, c_void_p).value


def component(*, comp, set_, step_, get_, in_vr, nin, in_ptr, gather, in_buf, out_vr, nout,
              out_ptr, h_i, every, fmi=2):
    """A ``Component`` from ctypes objects, every field by name (the fields of
    ``agv_component``): the function prototypes of one FMU, its value reference arrays,
    pointers (or arrays) to its input and output values, and ``gather`` (a numpy intp index
    array, or None when the inputs are read at ``in_ptr`` directly); ``fmi`` 3: the functions
    are fmi3SetFloat64, fmi3DoStep and fmi3GetFloat64."""
    uint_p, double_p = POINTER(c_uint), POINTER(c_double)
    return Component(comp=comp, set=address(set_), step=address(step_), get=address(get_),
                     in_vr=ctypes.cast(in_vr, uint_p), nin=nin, in_ptr=ctypes.cast(in_ptr, double_p),
                     gather=None if gather is None else ctypes.cast(gather.ctypes.data, POINTER(c_long)),
                     in_buf=ctypes.cast(in_buf, double_p), out_vr=ctypes.cast(out_vr, uint_p), nout=nout,
                     out_ptr=ctypes.cast(out_ptr, double_p), h_i=h_i, every=every, fmi=fmi)

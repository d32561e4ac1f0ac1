"""Loading FMUs and calling FMI 2.0 and FMI 3.0 co-simulation functions through fmpy.

``FmuFile`` reads and checks a model description; ``Slave`` owns one instance,
captures its log messages and turns every bad status into ``FmuCallError``.
The stepping loop calls the raw FMI functions through ``Slave.fast_calls``:
its own ctypes prototypes on preallocated arrays, no per-step allocation.

An FMI 3.0 FMU (issue #32) is seen through the same interface, in FMI 2.0 terms: its Float64
variables have type "Real" and its Int32 ones "Integer" in ``FmuFile`` (the only types the
master sets, reads and connects; any other FMI 3.0 type keeps its own name and is refused
where the master would use it), ``Slave.call("setReal", ...)`` calls fmi3SetFloat64, and
``fast_calls`` gives fmi3SetFloat64, fmi3DoStep and fmi3GetFloat64 behind the FMI 2.0
signatures (a step that asks to terminate, returns early or needs event handling, none of
which the master requested, is reported as fmi3Error); the C kernel calls the fmi3 functions
themselves (``Slave.kernel_calls``), with the same rule.
"""

import atexit
import ctypes
import functools
import hashlib
import io
import itertools
import os
import re
import shutil
import zipfile
from collections import deque
from ctypes import POINTER, byref, c_bool, c_double, c_int, c_size_t, c_uint, c_void_p

from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from orchestrator.cosim.binaries import (FMI2_FUNCTIONS, FMI3_FUNCTIONS, binary_member,
                                         check_linux_binary, check_python_host, guarded_binary,
                                         linux_binaries, python_modules, register_modules)
from orchestrator.cosim.model_checks import check_model_description
from orchestrator.errors import FmuCallError, FmuFileError
from orchestrator.files import private_tmpdir

try:  # fmpy's native proxy formats printf-style messages before Python sees them
    from fmpy.logging import addLoggerProxy
except Exception:  # pragma: no cover - platform without the proxy library
    addLoggerProxy = None


# PYFUNCTYPE: the call keeps the GIL. A Python FMU takes the GIL again for every
# call (PyGILState_Ensure), so releasing it first (CFUNCTYPE) only adds a
# release/re-acquire pair per call (~0.1-0.2 us each, 17 calls per step).
SET_REAL = ctypes.PYFUNCTYPE(c_int, c_void_p, POINTER(c_uint), c_size_t, POINTER(c_double))
GET_REAL = SET_REAL
DO_STEP = ctypes.PYFUNCTYPE(c_int, c_void_p, c_double, c_double, c_int)
# FMI 3.0: fmi3SetFloat64/fmi3GetFloat64 take the number of values too; fmi3DoStep returns flags
SET_FLOAT64 = ctypes.PYFUNCTYPE(c_int, c_void_p, POINTER(c_uint), c_size_t, POINTER(c_double),
                                c_size_t)
GET_FLOAT64 = SET_FLOAT64
DO_STEP3 = ctypes.PYFUNCTYPE(c_int, c_void_p, c_double, c_double, c_bool, POINTER(c_bool),
                             POINTER(c_bool), POINTER(c_bool), POINTER(c_double))
LOG_MESSAGE3 = ctypes.CFUNCTYPE(None, c_void_p, c_int, ctypes.c_char_p, ctypes.c_char_p)
# Slave.call's (FMI 2.0) names -> the fmpy FMU3Slave methods
FMI3_CALLS = {"setReal": "setFloat64", "getReal": "getFloat64", "setInteger": "setInt32",
              "getInteger": "getInt32"}
FMI3_NAMES = {"fmi2SetReal": "fmi3SetFloat64", "fmi2GetReal": "fmi3GetFloat64",
              "fmi2DoStep": "fmi3DoStep"}  # what the stepping loop reports

# fmpy's native logger proxy keeps one Python target per process, so all
# instances share one logger that routes messages by componentEnvironment.
_ROUTES = {}
_KEYS = itertools.count(1)


def _route(env, instance, status, category, message):
    log = _ROUTES.get(env or 0)
    if log is not None:
        log.append(message.decode("utf-8", "replace").strip() if message else "")


def _route3(env, status, category, message):
    log = _ROUTES.get(env or 0)
    if log is not None:
        log.append(message.decode("utf-8", "replace").strip() if message else "")


_LOG3 = LOG_MESSAGE3(_route3)  # fmi3LogMessageCallback of every FMI 3.0 instance (kept alive)


@functools.lru_cache(maxsize=None)
def _callback_functions():
    """(logger, allocateMemory, freeMemory) callbacks shared by every instance."""
    libc = ctypes.CDLL(None)
    calloc, free = libc.calloc, libc.free
    calloc.restype, calloc.argtypes = c_void_p, [c_size_t, c_size_t]
    free.argtypes = [c_void_p]
    return (fmi2CallbackLoggerTYPE(_route), fmi2CallbackAllocateMemoryTYPE(calloc),
            fmi2CallbackFreeMemoryTYPE(free))


# An FMU may keep the pointer to its callback structure until the process ends (an instance
# is never freed after fmi2Fatal, and a library is never unloaded), so every structure
# handed to fmi2Instantiate is kept alive for the life of the process.
_CALLBACK_STRUCTS = []


def exit_process(code):
    """Leave the process without interpreter finalisation, exit status ``code``.

    pythonfmu 0.7.0's binaries keep Python objects and threads in C++ statics; after
    many simulations in one process, tearing them down at interpreter exit has
    aborted with heap corruption ("corrupted double-linked list"), intermittently and
    after every result was written. So the Python-level exit handlers run (temporary
    FMU directories are removed), the streams are flushed, and the process ends with
    ``os._exit``. Used by the CLI, the bench workers and the test process."""
    import sys
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code if isinstance(code, int) else 1)


class FmuFile:
    """A checked FMU file: its model description and variables by name."""

    def __init__(self, path):
        self.path = os.fspath(path)
        if not os.path.isfile(self.path):
            raise FmuFileError(f"FMU file not found: {self.path}")
        if not zipfile.is_zipfile(self.path):
            raise FmuFileError(f"{self.path} is not an FMU (not a zip archive)")
        try:
            md = read_model_description(self.path, validate=False)
        except Exception as exc:  # fmpy raises many kinds for corrupt archives
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise FmuFileError(f"{self.path} is not a valid FMU: {first}") from None
        if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
            raise FmuFileError(f"{self.path} is not an FMI 2.0 or 3.0 co-simulation FMU "
                               f"(fmiVersion {md.fmiVersion!r})")
        self.fmi = 3 if md.fmiVersion == "3.0" else 2
        if self.fmi == 3:  # in FMI 2.0 terms (module docstring)
            for v in md.modelVariables:
                v.type = {"Float64": "Real", "Int32": "Integer"}.get(v.type, v.type)
        check_model_description(md, os.path.basename(self.path))
        self.md = md
        self.model_identifier = md.coSimulation.modelIdentifier
        self.variables = {v.name: v for v in md.modelVariables}
        self.python_modules = _checked_archive(self.path, self.model_identifier, self.fmi)

    def names(self, causality):
        """Names of the variables with the given causality, in file order."""
        return [v.name for v in self.md.modelVariables if v.causality == causality]

    def variable(self, name, causality, component):
        """The variable ``name`` with ``causality``, or FmuFileError listing the valid names."""
        v = self.variables.get(name)
        if v is None or v.causality != causality:
            valid = ", ".join(self.names(causality)) or "none"
            raise FmuFileError(f"{component} ({os.path.basename(self.path)}) has no {causality} "
                               f"{name!r}; its {causality}s are: {valid}")
        return v


_CHECKED = {}  # (real path, size, mtime) -> the archive's Python modules, once checked


def _checked_archive(path, model_identifier, fmi=2):
    """Check the FMU archive's Linux binary before anything loads it (see
    :mod:`orchestrator.cosim.binaries`) and return its Python modules; cached per file version."""
    st = os.stat(path)
    key = (os.path.realpath(path), st.st_size, st.st_mtime_ns)
    if key not in _CHECKED:
        try:
            with zipfile.ZipFile(path) as z:
                binary = binary_member(model_identifier, fmi)
                if binary not in z.namelist():
                    raise FmuFileError(f"{path} has no Linux binary {binary}")
                libraries = linux_binaries(z, model_identifier, fmi)  # + pythonfmu's behind the guard
                for member, data in libraries:
                    check_linux_binary(data, f"{os.path.basename(path)}: {member}",
                                       *_symbols(fmi))
                modules = python_modules(z)
                if modules:  # a pythonfmu FMU: can this Python run it?
                    check_python_host(z.read("modelDescription.xml"), [d for _, d in libraries],
                                      os.path.basename(path))
                _CHECKED[key] = modules
        except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError) as exc:
            raise FmuFileError(f"{path} is not a readable FMU archive: {exc}") from None
    return _CHECKED[key]


def _symbols(fmi):
    """(symbols, what) a library of an FMU of FMI version ``fmi`` must export."""
    return (FMI3_FUNCTIONS, "the FMI 3.0 functions") if fmi == 3 else \
        (FMI2_FUNCTIONS, "the FMI 2.0 functions")


MAX_FMU_BYTES = 1 << 30  # [bytes] an FMU file read into memory to be hashed and extracted


class Extraction:
    """One unzipped copy of an FMU's bytes, shared by all its instances in this process.

    Provenance at load: the file is read once; the SHA-256 recorded is that of these bytes,
    and the archive unzipped (into this process's private temporary directory) is the same
    bytes. The unzipped model description must name the GUID and model identifier that were
    checked, the Python code the modules that were checked, and the library is checked again
    (complete ELF, FMI symbols) as it lies on disk to be loaded: a file swapped or rebuilt
    after it was checked is refused, not recorded under the other file's name.

    Python FMUs must not be unloaded (``dlclose``) while the interpreter lives: objects
    created by pythonfmu's binary outlive the instance and crash the garbage collector once
    the library is gone. So each FMU (by content) is extracted and loaded once per process,
    and the extraction directories are removed at interpreter exit.
    """

    def __init__(self, fmu_file, data, digest):
        self.sha256 = digest
        self.dir = private_tmpdir("fmu")
        try:
            extract(io.BytesIO(data), self.dir)
        except Exception as exc:
            shutil.rmtree(self.dir, ignore_errors=True)
            raise FmuFileError(f"cannot unzip {fmu_file.path}: {exc}") from None
        try:
            self._check(fmu_file, data)
        except BaseException:
            shutil.rmtree(self.dir, ignore_errors=True)
            raise

    def _check(self, fmu_file, data):
        name = os.path.basename(fmu_file.path)
        changed = f"{fmu_file.path} changed after it was checked (rebuilt or replaced during the run?)"
        try:
            md = read_model_description(os.path.join(self.dir, "modelDescription.xml"),
                                        validate=False)
            with zipfile.ZipFile(io.BytesIO(data)) as z:
                modules = python_modules(z)
        except Exception:
            raise FmuFileError(f"{changed}: its model description cannot be read") from None
        if md.guid != fmu_file.md.guid or md.coSimulation is None \
                or md.coSimulation.modelIdentifier != fmu_file.model_identifier:
            raise FmuFileError(f"{changed}: GUID {md.guid} instead of {fmu_file.md.guid}")
        if modules != fmu_file.python_modules:
            raise FmuFileError(f"{changed}: its Python code differs")
        members = [binary_member(fmu_file.model_identifier, fmu_file.fmi)]
        inner = guarded_binary(fmu_file.model_identifier, fmu_file.fmi)
        if os.path.exists(os.path.join(self.dir, inner)):
            members.append(inner)  # behind the guard
        for member in members:
            try:
                with open(os.path.join(self.dir, *member.split("/")), "rb") as f:
                    so = f.read()
            except OSError:
                raise FmuFileError(f"{changed}: it has no Linux binary") from None
            check_linux_binary(so, f"{name}: {member}", *_symbols(fmu_file.fmi))

    def close(self):
        shutil.rmtree(self.dir, ignore_errors=True)


_EXTRACTIONS = {}  # (SHA-256, GUID) -> Extraction
_DIGESTS = {}  # (device, inode, size, mtime, ctime) of an FMU file -> (SHA-256, GUID)


def _remove_extractions():
    for e in _EXTRACTIONS.values():
        e.close()
    _EXTRACTIONS.clear()


def loaded():
    """True once this process has loaded an FMU library."""
    return bool(_EXTRACTIONS)


def extraction_for(fmu_file):
    """The process-wide Extraction of ``fmu_file``'s content (created on first use; an
    unchanged file, or another file with the same bytes, is not read or loaded again)."""
    try:
        st = os.stat(fmu_file.path)
        stamp = (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
        key = _DIGESTS.get(stamp)
        if key is None or key not in _EXTRACTIONS or key[1] != fmu_file.md.guid:
            if st.st_size > MAX_FMU_BYTES:
                raise FmuFileError(f"{fmu_file.path} is larger than {MAX_FMU_BYTES >> 20} MiB")
            with open(fmu_file.path, "rb") as f:
                data = f.read(MAX_FMU_BYTES + 1)
            key, data = (hashlib.sha256(data).hexdigest(), fmu_file.md.guid), data
        else:
            data = None
    except OSError as exc:
        raise FmuFileError(f"cannot read {fmu_file.path}: {exc.strerror or exc}") from None
    e = _EXTRACTIONS.get(key)
    if e is None:
        if not _EXTRACTIONS:
            atexit.register(_remove_extractions)
        e = Extraction(fmu_file, data, key[0])
        _EXTRACTIONS[key] = e
        register_modules(fmu_file)
    _DIGESTS[stamp] = key
    return e


class Slave:
    """One FMU instance with checked FMI calls and captured log messages."""

    FMU3 = FMU3Slave  # fmpy's class of an FMI 3.0 instance (orchestrator.cosim.model_exchange: FMU3Model)

    def __init__(self, name, fmu_file, extraction, logging_on=True):
        self.name = name
        self.file = fmu_file
        self.log = deque(maxlen=50)
        self.time = 0.0
        self._callbacks = fmi2CallbackFunctions()
        _CALLBACK_STRUCTS.append(self._callbacks)
        self._key = next(_KEYS)
        _ROUTES[self._key] = self.log
        logger, allocate, free = _callback_functions()
        self._callbacks.logger = logger
        self._callbacks.componentEnvironment = self._key
        self._callbacks.allocateMemory = allocate
        self._callbacks.freeMemory = free
        if addLoggerProxy is not None:
            addLoggerProxy(ctypes.byref(self._callbacks))
        md = fmu_file.md
        self.sha256 = extraction.sha256  # of the bytes that were loaded
        self.fmi = fmu_file.fmi
        self._experiment = (None, 0.0, None)  # FMI 3.0: (tolerance, start, stop) of setupExperiment
        kind = self.FMU3 if self.fmi == 3 else FMU2Slave
        self.fmu = kind(guid=md.guid, unzipDirectory=extraction.dir,
                        modelIdentifier=fmu_file.model_identifier, instanceName=name)
        self._instantiated = False
        try:
            if self.fmi == 3:
                self._instantiate3(logging_on)
            else:
                self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        except Exception:
            # a file its own binary refuses (e.g. a GUID that does not match) is bad input
            why = self.log_text() or "the FMU gave no reason"
            fn = "fmi3InstantiateCoSimulation" if self.fmi == 3 else "fmi2Instantiate"
            raise FmuFileError(f"component {name}: {os.path.basename(fmu_file.path)} cannot be "
                               f"instantiated ({fn} failed): {why}") from None
        self._instantiated = True
        if self.fmi == 3:  # the FMI 2.0 names the warm pool calls (orchestrator.cosim.warm)
            f = self.fmu
            f.getFMUstate, f.setFMUstate, f.freeFMUstate = f.getFMUState, f.setFMUState, f.freeFMUState
        self.failed = False
        self.fatal = False
        self.initialized = False

    def _instantiate3(self, logging_on):
        """fmi3InstantiateCoSimulation with this instance's log route as its environment (fmpy's
        ``instantiate`` passes none), no event mode, no early return, no intermediate update."""
        from fmpy.fmi3 import fmi3IntermediateUpdateCallback
        f = self.fmu
        f.logMessage, f.intermediateUpdate = _LOG3, fmi3IntermediateUpdateCallback()
        resources = os.path.join(f.unzipDirectory, "resources") + os.path.sep
        f.component = f.fmi3InstantiateCoSimulation(
            f.instanceName.encode("utf-8"), f.guid.encode("utf-8"), resources.encode("utf-8"),
            False, bool(logging_on), False, False, (c_uint * 0)(), 0, c_void_p(self._key),
            _LOG3, f.intermediateUpdate)
        if not f.component:
            raise RuntimeError("fmi3InstantiateCoSimulation returned NULL")

    def log_text(self):
        """The FMU's last log line; a logged Python exception is reduced to its message."""
        lines = [ln for entry in self.log for ln in entry.splitlines() if ln.strip()]
        if not lines:
            return ""
        m = re.fullmatch(r"\w+(?:Error|Exception)\(([\'\"])(.*)\1\)", lines[-1].strip())
        return m.group(2) if m else lines[-1].strip()

    def call(self, function, *args):
        """Call ``fmpy`` method ``function`` (its FMI 2.0 name; an FMI 3.0 FMU's equivalent,
        see the module docstring) and raise FmuCallError on a bad status."""
        prefix = "fmi2"
        if self.fmi == 3:
            prefix = "fmi3"
            if function == "setupExperiment":  # FMI 3.0: arguments of fmi3EnterInitializationMode
                self._experiment = args
                return 0
            if function == "enterInitializationMode":
                tolerance, start, stop = self._experiment
                args = (tolerance, start, stop)
            function = FMI3_CALLS.get(function, function)
        try:
            status = getattr(self.fmu, function)(*args)
        except Exception as exc:  # fmpy raises FMICallException itself for status > warning
            status = getattr(exc, "status", 3)
            self.failed = True
            self.fatal = status >= 4
            raise FmuCallError(self.name, prefix + function[0].upper() + function[1:],
                               self.time, status, self.log_text()) from None
        return status

    def fast_calls(self):
        """Raw (setReal, doStep, getReal) function pointers of this instance's library; for an
        FMI 3.0 FMU, Python functions of the same signatures around fmi3SetFloat64, fmi3DoStep
        and fmi3GetFloat64 (for the Python loop; the kernel takes :meth:`kernel_calls`)."""
        dll = self.fmu.dll
        if self.fmi == 3:
            return fmi3_calls(dll, self.log)
        return (SET_REAL(("fmi2SetReal", dll)), DO_STEP(("fmi2DoStep", dll)),
                GET_REAL(("fmi2GetReal", dll)))

    def kernel_calls(self):
        """The FMI 3.0 library's raw fmi3SetFloat64, fmi3DoStep and fmi3GetFloat64, for the C
        kernel (which calls them with their own signatures: agv_kernel.c, ``fmi = 3``)."""
        dll = self.fmu.dll
        return (SET_FLOAT64(("fmi3SetFloat64", dll)), DO_STEP3(("fmi3DoStep", dll)),
                GET_FLOAT64(("fmi3GetFloat64", dll)))

    def fail(self, function, status):
        """Raise the FmuCallError for a bad status returned by a fast call."""
        if self.fmi == 3:
            function = FMI3_NAMES.get(function, function)
        self.failed = True
        self.fatal = status >= 4
        raise FmuCallError(self.name, function, self.time, status, self.log_text())

    def reset(self):
        """Terminate (if initialised) and ``fmi2Reset`` the instance for another run; True if
        it is ready (state Instantiated again), False if it failed (then only free it)."""
        if not self._instantiated or self.failed:
            return False
        try:
            if self.initialized:
                self.fmu.terminate()
            self.fmu.reset()
        except Exception:  # a failed call: the instance is not reused
            self.failed = True
            return False
        self.initialized, self.time = False, 0.0
        self.log.clear()
        return True

    def free(self):
        """Free the instance (the library stays loaded, see Extraction); safe to call twice."""
        if self._instantiated:
            self._instantiated = False
            if self.initialized and not self.failed:
                try:
                    self.fmu.terminate()
                except Exception:  # a failed terminate is fmi2Fatal for pythonfmu: no free
                    self.fatal = True
            # FMI 2.0 allows no further call after fmi2Fatal. pythonfmu 0.7.0 reports every
            # Python exception as fmi2Fatal and has already released the instance's Python
            # objects; fmi2FreeInstance would release them again and crash the interpreter.
            if not self.fatal:
                try:
                    if self.fmi == 3:
                        self.fmu.fmi3FreeInstance(self.fmu.component)
                    else:
                        self.fmu.fmi2FreeInstance(self.fmu.component)
                except Exception:
                    pass
            _ROUTES.pop(self._key, None)


def fmi3_calls(dll, log):
    """(set, step, get) with the FMI 2.0 fast-call signatures on the FMI 3.0 library ``dll``;
    a step whose flags ask for what the master did not request (terminate, early return,
    event handling) returns fmi3Error (3) with a line in ``log``."""
    set3 = SET_FLOAT64(("fmi3SetFloat64", dll))
    get3 = GET_FLOAT64(("fmi3GetFloat64", dll))
    step3 = DO_STEP3(("fmi3DoStep", dll))
    event, terminate, early, last = c_bool(), c_bool(), c_bool(), c_double()
    refs = (byref(event), byref(terminate), byref(early), byref(last))

    def set_(comp, vr, n, values):
        return set3(comp, vr, n, values, n)

    def get_(comp, vr, n, values):
        return get3(comp, vr, n, values, n)

    def step_(comp, t, h, no_set_prior):
        status = step3(comp, t, h, bool(no_set_prior), *refs)
        if status <= 1 and (terminate.value or early.value or event.value):
            flags = [n for n, f in (("terminateSimulation", terminate), ("earlyReturn", early),
                                    ("eventHandlingNeeded", event)) if f.value]
            log.append(f"fmi3DoStep at t = {t:.9g} s set {', '.join(flags)}, which this master "
                       "does not handle")
            return 3
        return status
    return set_, step_, get_

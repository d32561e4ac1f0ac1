"""External programs: the system C compiler (where it is, which it is, how its errors
read) and :func:`run_bounded`, the one way the project runs a program it does not own.

Shared by the native FMU build (:mod:`orchestrator.building.build_c`), the guard
(:mod:`orchestrator.building.guard`), the stepping kernel (:mod:`orchestrator.cosim.kernel`)
and ``fmi-check`` (:mod:`orchestrator.building.fmi_tools`); part of the base layer, so it
imports only :mod:`orchestrator.errors`.
"""

import functools
import os
import shutil
import signal
import subprocess
import threading
from dataclasses import dataclass

from orchestrator.errors import BuildError

OUTPUT_CAP = 1 << 20  # [bytes] of each of a program's stdout and stderr kept
VERSION_TIMEOUT = 20  # [s] for `cc --version`
COMPILE_TIMEOUT = 300  # [s] for one compilation (the planner takes about 2 s)


@dataclass(frozen=True)
class Bounded:
    """What :func:`run_bounded` saw: the exit code (negative: killed by that signal), the
    first ``cap`` bytes of stdout and of stderr (text), and whether the program was killed
    for printing more (``flooded``) or for running longer than the timeout (``timed_out``)."""

    returncode: int
    stdout: str
    stderr: str
    flooded: bool
    timed_out: bool


def _kill_group(pgid):
    try:
        os.killpg(pgid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def run_bounded(cmd, timeout, cap=OUTPUT_CAP, env=None, cwd=None):
    """Run ``cmd`` in a process group of its own (a new session), stdin closed; keep at most
    ``cap`` bytes of each output stream; after ``timeout`` seconds, or as soon as a stream
    passes ``cap``, kill the whole group. The group is killed when the program ends too, so
    no child it left behind lives on (or holds its pipes open). OSError if it cannot start;
    KeyboardInterrupt kills the group before it propagates."""
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env, cwd=cwd, start_new_session=True)
    kept = {1: bytearray(), 2: bytearray()}
    flooded = threading.Event()

    def drain(stream, buf):
        while True:
            chunk = stream.read1(65536)
            if not chunk:
                return
            room = cap - len(buf)
            buf += chunk[:max(room, 0)]
            if len(chunk) > room:
                flooded.set()
                _kill_group(proc.pid)
                return

    readers = [threading.Thread(target=drain, args=(s, kept[k]), daemon=True)
               for k, s in ((1, proc.stdout), (2, proc.stderr))]
    for r in readers:
        r.start()
    timed_out = False
    try:
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            timed_out = True
    finally:
        _kill_group(proc.pid)  # the program's children too, whatever ended it
        proc.wait()
        for r in readers:
            r.join(timeout=5)
        proc.stdout.close()
        proc.stderr.close()
    return Bounded(proc.returncode, kept[1].decode(errors="replace"), kept[2].decode(errors="replace"),
                   flooded.is_set(), timed_out)


def compiler():
    """The C compiler: $CC or gcc or cc on PATH, else BuildError (also for one that does not
    answer ``--version`` within VERSION_TIMEOUT: a hanging $CC never hangs a command)."""
    for name in filter(None, (os.environ.get("CC"), "gcc", "cc")):
        path = shutil.which(name)
        if path:
            why = _unanswered(path)
            if why:
                raise BuildError(why)
            return path
    raise BuildError("no C compiler found (install gcc, e.g. apt-get install gcc, or set CC)")


@functools.lru_cache(maxsize=None)
def _version(cc):
    """(first line of ``cc --version`` or 'unknown', why it gave none in time or None)."""
    try:
        proc = run_bounded([cc, "--version"], timeout=VERSION_TIMEOUT)
    except OSError:
        return "unknown", None
    if proc.timed_out:
        return "unknown", (f"the C compiler {cc} did not answer --version within {VERSION_TIMEOUT} s "
                           "(killed): set CC to a working compiler")
    return (proc.stdout.splitlines() or ["unknown"])[0], None


def _unanswered(cc):
    return _version(cc)[1]


def compiler_version(cc):
    """The first line of ``cc --version`` ('unknown' when it cannot be run)."""
    return _version(cc)[0]


def compile_bounded(cmd, what):
    """Run the compiler command ``cmd`` (:func:`run_bounded`, COMPILE_TIMEOUT); BuildError
    naming ``what`` if it does not finish in time or cannot start."""
    try:
        proc = run_bounded(cmd, timeout=COMPILE_TIMEOUT)
    except OSError as exc:
        raise BuildError(f"compiling {what} failed: cannot run {cmd[0]}: {exc}") from None
    if proc.timed_out:
        raise BuildError(f"compiling {what} did not finish within {COMPILE_TIMEOUT} s (the "
                         f"compiler {cmd[0]} was killed)")
    return proc


def first_error(proc):
    """The compiler's first line that mentions an error (else its last line)."""
    lines = (proc.stderr or proc.stdout).strip().splitlines() or ["no output"]
    return next((ln for ln in lines if "error" in ln), lines[-1])

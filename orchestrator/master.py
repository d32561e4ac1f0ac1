"""The co-simulation master: fixed communication step, Gauss-Seidel or Jacobi.

Each base step ``n`` (time ``t = n*h``, integer counter) every component due at
``n`` reads its connected inputs, steps from ``t`` to ``t + every*h`` and
publishes its outputs. In Gauss-Seidel coupling the components run in
dependency order (``system.topological_order``), so a block sees the current
outputs of the blocks before it and the loop breakers' (the plant's) outputs of
the previous step, as in (12) and (15). In Jacobi coupling every block reads the
outputs of the previous communication point.

Multi-rate: a component with ``every = N`` steps at ``n = 0, N, 2N, ...`` with
step size ``N*h``; between its steps its outputs are held (they stay in ``y``)
and its inputs are not read. A block that reads a slower block sees the held
value; a slow block reads its inputs when it steps (sample and hold). Its new
outputs are published in the base step where it stepped (Gauss-Seidel: the
blocks after it see them at once) or, in Jacobi coupling, in the last base step
of its long step, so they appear at the communication point where that step
ends, as in libcosim (see ``_due``).

All outputs live in one float64 array ``y``; each FMU writes its outputs into
its slice with one ``fmi2GetReal`` and reads its inputs with one ``fmi2SetReal``,
straight from ``y`` when they are consecutive there, else after one gather into
a preallocated buffer. Every row is copied into a preallocated chunk of a
:class:`~orchestrator.recording.Recording`, which spills full chunks to a
temporary file, so memory is bounded for any run length. Nothing is allocated
inside the loop except when a chunk is full.

The loop body runs in C (:mod:`orchestrator.kernel`, ``csrc/agv_kernel.c``) when a C
compiler is available, else in Python (``_python_steps``). The kernel makes the same FMI
calls with the same arguments in the same order and returns to Python for every decision
(a bad status, divergence, track loss, a stop request, a full chunk, a progress report),
so both give bitwise the same results (tests/test_kernel.py).
"""

import contextlib
import ctypes
import math
import signal
import threading
import time as _time
from dataclasses import dataclass, field

import numpy as np

from . import kernel as _kernel
from .errors import ConfigError, FmuCallError, StepTimeout
from .fmi import Slave, extraction_for
from .recording import CHUNK_ROWS, Recording
from .system import topological_order, validate

BOUND = 1e12  # |value| beyond which an output counts as diverged
# Most base steps the C kernel runs per call: it returns to Python at least this often, so
# signal handlers and the watchdog thread run even when no FMU runs Python code (C FMUs)
KERNEL_STEPS = 1024


class InitError(ConfigError):
    """An FMU rejected its parameters during initialisation (before any step)."""


@dataclass
class RunResult:
    columns: list  # "time" then "component.variable" for every output
    data: np.ndarray  # rows = communication steps done, t = h .. t_end
    completed: bool
    reason: str  # finished | track_lost | diverged | fault | interrupted
    t_end: float
    message: str = ""
    parameters: dict = field(default_factory=dict)  # component -> {parameter: value}
    fmus: dict = field(default_factory=dict)  # component -> (path, guid)
    order: list = field(default_factory=list)
    step: float = 0.0
    stop: float = 0.0
    coupling: str = "gs"
    every: dict = field(default_factory=dict)
    wall_loop: float = 0.0  # [s] wall time of the stepping loop
    wall_init: float = 0.0  # [s] load, instantiate, initialise
    recording: object = None  # the Recording behind ``data`` (None for a result built by hand)
    loop: str = ""  # "c" (orchestrator/csrc/agv_kernel.c) or "python": what stepped the run
    component_times: dict = field(default_factory=dict)  # [s] per component, instrumented runs

    def column(self, name):
        """One column by name; reads a long run's file chunk by chunk, not all of ``data``."""
        j = self.columns.index(name)
        if self.recording is not None:
            return self.recording.column(j)
        return self.data[:, j]

    def chunks(self, rows=None):
        """The rows as consecutive 2-D blocks of at most ``rows`` rows (default: the
        recording's chunk size; bounded memory for long runs)."""
        if self.recording is not None:
            yield from self.recording.chunks(rows)
        elif rows is None:
            yield self.data
        else:
            for start in range(0, len(self.data), rows):
                yield self.data[start:start + rows]


def _ptr(array, offset=0):
    return ctypes.cast(array.ctypes.data + 8 * offset, ctypes.POINTER(ctypes.c_double))


def _vrs(refs):
    arr = (ctypes.c_uint * max(1, len(refs)))(*refs)
    return arr


LOOPS = ("auto", "c", "python")


class _StopFlag(list):
    """``[reason]``: False, True (a signal) or a StepTimeout; mirrored into ``self.c``, a C
    int that the kernel polls after every step."""

    def __init__(self):
        super().__init__([False])
        self.c = ctypes.c_int(0)

    def __setitem__(self, i, value):
        super().__setitem__(i, value)
        self.c.value = 1 if value else 0


def simulate(system, progress=None, record=True, lock=None, chunk_rows=CHUNK_ROWS,
             instrument=False, loop="auto"):
    """Run ``system``; return a RunResult. Raises ConfigError before any step.

    ``lock`` (a context-manager factory) is held while the FMU files are read,
    unzipped and instantiated, so a concurrent build cannot swap a file between
    reading its model description and loading its binary. ``chunk_rows`` is the
    number of recorded rows kept in memory; beyond it rows spill to a temporary
    file (see :mod:`orchestrator.recording`). ``instrument=True`` runs the kernel with a
    timer around each component's calls (nothing recorded) and puts their wall time into
    ``result.component_times`` (used by ``bench``; the normal loop carries no timers).

    ``loop``: "c" steps with the C kernel (:mod:`orchestrator.kernel`; ConfigError if it
    cannot be compiled here), "python" with the Python loop, "auto" (default) with the
    kernel when it is available. Both make the same FMI calls with the same arguments in
    the same order, so they give bitwise the same results (tested); ``result.loop`` says
    which one ran.
    """
    if loop not in LOOPS:
        raise ConfigError(f"unknown loop {loop!r}; allowed: {', '.join(LOOPS)}")
    if instrument and loop == "python":
        raise ConfigError("instrument=True times the calls inside the C kernel; loop must be "
                          "'c' or 'auto', got 'python'")
    lib = None
    if loop != "python":
        lib = _kernel.load()
        if lib is None and (loop == "c" or instrument):
            raise ConfigError(f"the C stepping kernel is not available: {_kernel.unavailable()}")
    slaves = {}
    stop = _StopFlag()  # set by SIGINT/SIGTERM (see _deferred_interrupts) or the watchdog
    t_wall0 = _time.perf_counter()
    with _deferred_interrupts(stop):  # never raise KeyboardInterrupt inside an FMU call
        return _simulate(system, progress, record, lock, chunk_rows, instrument, slaves, stop,
                         t_wall0, lib)


def _simulate(system, progress, record, lock, chunk_rows, instrument, slaves, stop, t_wall0,
              lib):
    try:
        with (lock() if lock else contextlib.nullcontext()):
            files = validate(system)
            order = topological_order(system)
            for name in order:
                f = files[name]
                slaves[name] = Slave(name, f, extraction_for(f))
        h = system.step
        n_steps = round(system.stop / h)
        # output layout: every Real output of every component, in order
        offsets, out_names, columns = {}, {}, ["time"]
        k = 0
        for name in order:
            outs = [v for v in files[name].md.modelVariables
                    if v.causality == "output" and v.type == "Real"]
            offsets[name] = k
            out_names[name] = outs
            columns += [f"{name}.{v.name}" for v in outs]
            k += len(outs)
        y = np.zeros(k)
        index = {f"{n}.{v.name}": offsets[n] + i for n in order for i, v in enumerate(out_names[n])}
        params = _initialise(system, order, files, slaves, y, offsets, out_names, index)
        result = RunResult(columns=columns, data=np.empty((0, len(columns))), completed=False,
                           reason="fault", t_end=0.0, parameters=params, order=order,
                           fmus={n: (files[n].path, files[n].md.guid) for n in order},
                           step=h, stop=system.stop, coupling=system.coupling,
                           every={n: system.components[n].every for n in order})
        result.wall_init = _time.perf_counter() - t_wall0
        if stop[0]:  # a signal during loading or initialisation
            raise KeyboardInterrupt
        if instrument:  # the kernel times each component's calls in C
            result.loop = "c"
            spent = np.zeros(len(order))
            _loop(system, order, files, slaves, y, offsets, out_names, index, n_steps, result,
                  None, False, chunk_rows, stop, lib, spent)
            result.component_times = dict(zip(order, spent.tolist()))
        else:
            result.loop = "c" if lib is not None else "python"
            _loop(system, order, files, slaves, y, offsets, out_names, index, n_steps, result,
                  progress, record, chunk_rows, stop, lib)
        return result
    finally:
        for s in slaves.values():
            s.free()


def _set_parameters(slave, f, parameters, time):
    reals = [(f.variables[n].valueReference, v) for n, v in parameters.items()
             if f.variables[n].type == "Real"]
    ints = [(f.variables[n].valueReference, v) for n, v in parameters.items()
            if f.variables[n].type == "Integer"]
    if reals:
        slave.call("setReal", [r for r, _ in reals], [float(v) for _, v in reals])
    if ints:
        slave.call("setInteger", [r for r, _ in ints], [int(v) for _, v in ints])


def _initialise(system, order, files, slaves, y, offsets, out_names, index):
    """setupExperiment, parameters, start bindings, initialisation mode, initial outputs."""
    params = {}
    for name in order:
        comp, f, s = system.components[name], files[name], slaves[name]
        values = dict(comp.parameters)
        for b in system.start_bindings:
            if b.dst == name and b.dst_var not in comp.parameters:
                values[b.dst_var] = float(y[index[f"{b.src}.{b.src_var}"]])
        try:
            s.call("setupExperiment", None, 0.0, system.stop)
            _set_parameters(s, f, values, 0.0)
            s.call("enterInitializationMode")
            s.call("exitInitializationMode")
        except FmuCallError as exc:
            raise InitError(f"{name} rejected its parameters: {exc.log or exc}") from None
        s.initialized = True
        outs = out_names[name]
        if outs:
            vals = s.call("getReal", [v.valueReference for v in outs])
            y[offsets[name]:offsets[name] + len(outs)] = vals
        params[name] = _read_parameters(s, f)
    return params


def _read_parameters(slave, f):
    """Every parameter value as the FMU reports it after initialisation."""
    out = {}
    reals = [v for v in f.md.modelVariables if v.causality == "parameter" and v.type == "Real"]
    ints = [v for v in f.md.modelVariables if v.causality == "parameter" and v.type == "Integer"]
    if reals:
        for v, x in zip(reals, slave.call("getReal", [v.valueReference for v in reals])):
            out[v.name] = x
    if ints:
        for v, x in zip(ints, slave.call("getInteger", [v.valueReference for v in ints])):
            out[v.name] = x
    return out


def _contiguous(idx):
    """Offset of ``idx`` in ``y`` if it is a run of consecutive indices, else None."""
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return int(idx[0])
    return None


def _plan(system, order, files, slaves, y, y_prev, offsets, out_names, index):
    """Per-component call data for the stepping loop, prepared once.

    Entry: ``(comp, set, step, get, in_vr, nin, in_ptr, gather, idx, in_buf,
    out_vr, nout, out_ptr, h_i, slave)``. Inputs that are consecutive outputs
    in ``y`` are passed to ``fmi2SetReal`` straight from ``y`` (``gather`` is
    None); others are gathered into ``in_buf`` first.
    """
    plan = []
    source = y_prev if system.coupling == "jacobi" else y
    for name in order:
        f, s = files[name], slaves[name]
        conns = [c for c in system.connections if c.dst == name]
        in_vr = _vrs([f.variables[c.dst_var].valueReference for c in conns])
        idx = np.array([index[f"{c.src}.{c.src_var}"] for c in conns], dtype=np.intp)
        in_buf = np.zeros(max(1, len(conns)))
        first = _contiguous(idx)
        if first is not None:
            gather, in_ptr = None, _ptr(source, first)
        else:
            gather, in_ptr = source.take, _ptr(in_buf)
        outs = out_names[name]
        out_vr = _vrs([v.valueReference for v in outs])
        set_, step_, get_ = s.fast_calls()
        every = system.components[name].every
        plan.append((s.fmu.component, set_, step_, get_, in_vr, len(conns), in_ptr, gather, idx,
                     in_buf, out_vr, len(outs), _ptr(y, offsets[name]), every * system.step, s))
    return plan


def _due(plan, everies, k, jacobi):
    """``(entry, steps, gets)`` of the components with something to do at base step ``k``.

    A component with ``every = e`` sets its inputs and steps at ``k % e == 0``. It reads its
    outputs in the same base step in Gauss-Seidel coupling (the blocks after it see them at
    once, as for ``every = 1``); in Jacobi coupling it reads them in its last base step,
    ``k % e == e - 1``, so they appear at the communication point where its step ends, as
    in libcosim. For ``e = 1`` both rules are the plain step."""
    out = []
    for p, e in zip(plan, everies):
        steps = k % e == 0
        gets = k % e == (e - 1 if jacobi else 0)
        if steps or gets:
            out.append((p, steps, gets))
    return tuple(out)


def _schedule(plan, everies, jacobi=False, limit=1000):
    """``_due`` for each phase ``n % period``; None if the period exceeds ``limit``."""
    period = math.lcm(*everies)
    if period > limit:
        return None
    return [_due(plan, everies, k, jacobi) for k in range(period)]


def _loop(system, order, files, slaves, y, offsets, out_names, index, n_steps, result,
          progress, record, chunk_rows, stop, lib=None, spent=None):
    """Step ``n_steps`` times. The body is, per due component: gather, set, doStep,
    get, each status checked; then per step: record, divergence and monitor checks.
    With ``lib`` (the C kernel) the same body runs in C, a chunk of steps per call."""
    h = system.step
    y_prev = y.copy()
    plan = _plan(system, order, files, slaves, y, y_prev, offsets, out_names, index)
    everies = [system.components[n].every for n in order]
    jacobi = system.coupling == "jacobi"
    mon_comp, mon_var, e_max = system.monitor
    mon = index.get(f"{mon_comp}.{mon_var}")
    mon = -1 if mon is None else mon
    e_max = float(e_max)
    rec = Recording(len(y) + 1, h, chunk_rows if record else 1)
    report_every = max(1, n_steps // 100) if progress is not None else n_steps + 1
    state = [0, 0]  # [steps done, rows in rec.buf]
    if lib is not None:
        cmark = (ctypes.c_long * 2)(0, -1)
        by_index = [None] + [p[-1] for p in plan]
        where = lambda: (by_index[cmark[0]], cmark[1])  # noqa: E731
        body = _kernel_steps
        args = (lib, plan, everies, jacobi, y, y_prev, h, n_steps, rec, record, mon, e_max,
                report_every, progress, stop, cmark, result, mon_comp, mon_var, spent)
    else:
        mark = [None, -1]  # [plan entry being called, step]: what the watchdog looks at
        where = lambda: (mark[0], mark[1])  # noqa: E731
        body = _python_steps
        args = (plan, everies, jacobi, y, y_prev, h, n_steps, rec, record, mon, e_max,
                report_every, progress, stop, mark, result, mon_comp, mon_var)
    t0 = _time.perf_counter()
    try:
        with _watchdog(system.step_timeout, where, stop, h):
            if body(state, *args):
                result.completed = True
                result.reason = "finished"
    except FmuCallError as exc:
        # An FMU that fails on a non-finite or exploding input (Gauss-Seidel hands a bad
        # value downstream within the step) is a divergence, reported with the fault.
        if not _diverged(result, y, (state[0] + 1) * h):
            result.reason = "fault"
            result.message = str(exc)
        else:
            result.message += f"; then {exc}"
    except KeyboardInterrupt:
        result.reason = "interrupted"
        result.message = f"interrupted at t = {state[0] * h:.6g} s"
    finally:
        result.wall_loop = _time.perf_counter() - t0
        result.t_end = state[0] * h
        if record:
            rec.finish(state[1])
            result.recording = rec
            result.data = rec.array()
        else:
            rec.close()


def _track_lost(result, y, mon, e_max, mon_comp, mon_var, t):
    result.reason = "track_lost"
    result.message = (f"{mon_comp}.{mon_var} = {y[mon]:.4g} m exceeded {e_max} m "
                      f"at t = {t:.6g} s")


def _stopped(result, stop, t):
    """Set the outcome for a stop request (a signal, or the watchdog's StepTimeout)."""
    if isinstance(stop[0], StepTimeout):
        result.reason = "fault"
        result.message = str(stop[0])
    else:
        result.reason = "interrupted"
        result.message = f"interrupted at t = {t:.6g} s"


def _python_steps(state, plan, everies, jacobi, y, y_prev, h, n_steps, rec, record, mon, e_max,
                  report_every, progress, stop, mark, result, mon_comp, mon_var):
    """The stepping loop in Python; True if it ran to the end. ``state`` = [done, rows]."""
    schedule = _schedule(plan, everies, jacobi)
    period = len(schedule) if schedule else 0
    rows, cap, i = rec.buf, len(rec.buf), 0
    copyto = np.copyto
    dot = y.dot
    bound2 = BOUND * BOUND
    for n in range(n_steps):
        t = n * h
        mark[1] = n
        if jacobi:
            copyto(y_prev, y)
        due = schedule[n % period] if schedule is not None else _due(plan, everies, n, jacobi)
        for (comp, set_, step_, get_, in_vr, nin, in_ptr, gather, idx, in_buf, out_vr,
             nout, out_ptr, h_i, slave), steps, gets in due:
            mark[0] = slave
            if steps:
                if nin:
                    if gather is not None:
                        gather(idx, out=in_buf)
                    st = set_(comp, in_vr, nin, in_ptr)
                    if st > 1:
                        slave.time = t
                        slave.fail("fmi2SetReal", st)
                st = step_(comp, t, h_i, 1)
                if st > 1:
                    slave.time = t
                    slave.fail("fmi2DoStep", st)
            if gets and nout:
                st = get_(comp, out_vr, nout, out_ptr)
                if st > 1:
                    slave.time = t + h
                    slave.fail("fmi2GetReal", st)
        done = state[0] = n + 1
        if record:
            rows[i, 1:] = y
            i += 1
            if i == cap:
                rec.flush(i)
                i = 0
            state[1] = i
        if not dot(y) < bound2 and _diverged(result, y, done * h):
            return False
        if mon >= 0 and not y[mon] <= e_max:
            _track_lost(result, y, mon, e_max, mon_comp, mon_var, done * h)
            return False
        if done % report_every == 0:
            progress(done, n_steps)
        if stop[0]:
            _stopped(result, stop, done * h)
            return False
    return True


def _kernel_components(plan, everies):
    """The plan as the C kernel's array of agv_component (pointers into the plan's arrays,
    which the caller keeps alive)."""
    arr = (_kernel.Component * len(plan))()
    for c, ((comp, set_, step_, get_, in_vr, nin, in_ptr, gather, idx, in_buf, out_vr, nout,
             out_ptr, h_i, _), e) in enumerate(zip(plan, everies)):
        arr[c] = _kernel.component(comp, set_, step_, get_, in_vr, nin, in_ptr,
                                   idx if gather is not None else None, _ptr(in_buf), out_vr,
                                   nout, out_ptr, h_i, e)
    return arr


def _kernel_steps(state, lib, plan, everies, jacobi, y, y_prev, h, n_steps, rec, record, mon,
                  e_max, report_every, progress, stop, cmark, result, mon_comp, mon_var,
                  spent=None):
    """The stepping loop in C, one chunk per call (up to the next full recording chunk,
    progress report or KERNEL_STEPS steps); the outcomes are decided here exactly as in
    ``_python_steps``."""
    assert all(p[8].dtype == np.intp and np.intp(0).itemsize == ctypes.sizeof(ctypes.c_long)
               for p in plan)
    comps = _kernel_components(plan, everies)
    run = lib.agv_run
    event = (ctypes.c_long * 3)()
    y_p, yp_p = _ptr(y), _ptr(y_prev)
    ny, ncols = len(y), rec.ncols
    cap = len(rec.buf)
    cstop = ctypes.byref(stop.c)
    bound2 = BOUND * BOUND
    spent_p = _ptr(spent) if spent is not None else None
    while state[0] < n_steps:
        done, i = state
        n1 = min(n_steps, (done // report_every + 1) * report_every,
                 done + (cap - i) if record else n_steps, done + KERNEL_STEPS)
        rows = _ptr(rec.buf, i * ncols) if record else None
        k = run(comps, len(plan), y_p, yp_p, ny, jacobi, h, done, n1, rows, ncols, bound2, mon,
                e_max, cstop, cmark, event, spent_p)
        done = state[0] = done + k
        if record:
            i += k
            if i == cap:
                rec.flush(i)
                i = 0
            state[1] = i
        what = event[0]
        if what in (_kernel.SET, _kernel.STEP, _kernel.GET):
            slave = plan[event[1]][-1]
            slave.time = done * h + (h if what == _kernel.GET else 0.0)
            slave.fail(_kernel.FUNCTION[what], event[2])
        if what == _kernel.BOUND:
            if _diverged(result, y, done * h):
                return False
            if mon >= 0 and not y[mon] <= e_max:  # the rest of the step's checks
                what = _kernel.MONITOR
            elif stop[0]:
                what = _kernel.STOP
        if what == _kernel.MONITOR:
            _track_lost(result, y, mon, e_max, mon_comp, mon_var, done * h)
            return False
        if done % report_every == 0:
            progress(done, n_steps)
        if what == _kernel.STOP or stop[0]:
            _stopped(result, stop, done * h)
            return False
    return True


@contextlib.contextmanager
def _watchdog(limit, where, stop, h):
    """With a per-step wall-time ``limit`` [s], a thread watches which FMU call the loop is
    in (``where()``: (slave or None, step)); one that lasts longer than ``limit`` sets ``stop[0]`` to a StepTimeout
    naming the component, and the loop ends after that call returns. (A call that never
    returns cannot be broken from Python; a second Ctrl-C interrupts at once.)"""
    if not limit:
        yield
        return
    import threading
    done = threading.Event()

    def watch():
        seen, since = None, _time.perf_counter()
        while not done.wait(limit / 4):
            now = _time.perf_counter()
            cur = where()
            if cur != seen:
                seen, since = cur, now
            elif cur[0] is not None and now - since > limit and not stop[0]:
                slave, n = cur
                stop[0] = StepTimeout(slave.name, "fmi2DoStep", n * h, limit)
    thread = threading.Thread(target=watch, name="agv-step-watchdog", daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()


@contextlib.contextmanager
def _deferred_interrupts(flag):
    """While a simulation runs (loading, initialisation, the loop, freeing), SIGINT/SIGTERM
    set ``flag[0]`` and the loop stops after the current step ("interrupted"), instead of raising KeyboardInterrupt inside an
    FMU's Python code (where pythonfmu turns it into fmi2Fatal, a "fault"). A second
    signal raises KeyboardInterrupt at once, so a hung FMU can still be broken into.
    Only Python-level handlers are replaced (an ignored or default signal is left
    alone); the previous handlers are restored afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        if flag[0]:
            raise KeyboardInterrupt
        flag[0] = True

    old = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            if callable(signal.getsignal(sig)):
                old[sig] = signal.signal(sig, handler)
        yield
    finally:
        for sig, previous in old.items():
            signal.signal(sig, previous)


def _diverged(result, y, t):
    """Set the 'diverged' outcome if some output is non-finite or beyond BOUND."""
    bad = [result.columns[1 + i] for i in np.flatnonzero(~(np.abs(y) < BOUND))]
    if not bad:  # the sum of squares tripped, but every single value is in range
        return False
    result.reason = "diverged"
    result.message = (f"{', '.join(bad[:3])} became non-finite or exceeded "
                      f"{BOUND:g} at t = {t:.6g} s")
    return True

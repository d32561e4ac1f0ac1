"""The stepping loop of the master: what it reads, prepared once (:class:`Loop`), and its
two bodies, in Python (:func:`_python_steps`) and driving the C kernel
(:func:`_kernel_steps`), side by side so that they stay the same: per due component gather,
set, doStep, get, each status checked; then per step record, divergence and monitor checks.
The outcomes (finished, track lost, diverged, fault, interrupted, timed out) are decided here.

Multi-rate: a component with ``every = N`` steps at ``n = 0, N, 2N, ...`` with step size
``N*h``; between its steps its outputs are held and its inputs are not read (see ``_due``).
"""

import contextlib
import ctypes
import math
import threading
import time as _time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from orchestrator.cosim import kernel as _kernel
from orchestrator.cosim.recording import Recording
from orchestrator.errors import FmuCallError, OutputError, StepTimeout

BOUND = 1e12  # |value| beyond which an output counts as diverged
# Most base steps the C kernel runs per call: it returns to Python at least this often, so
# signal handlers and the watchdog thread run even when no FMU runs Python code (C FMUs)
KERNEL_STEPS = 1024


def _ptr(array, offset=0):
    return ctypes.cast(array.ctypes.data + 8 * offset, ctypes.POINTER(ctypes.c_double))


def _vrs(refs):
    arr = (ctypes.c_uint * max(1, len(refs)))(*refs)
    return arr


def _contiguous(idx):
    """Offset of ``idx`` in ``y`` if it is a run of consecutive indices, else None."""
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return int(idx[0])
    return None


class Entry(NamedTuple):
    """One component's call data for the stepping loop, prepared once (:func:`_plan`).

    Inputs that are consecutive outputs in ``y`` are passed to ``fmi2SetReal`` straight
    from ``y`` (``gather`` is None); others are gathered into ``in_buf`` first
    (``gather(idx, out=in_buf)``). The Python loop unpacks an entry in field order."""

    comp: object  # the fmi2Component handle
    set: object  # fmi2SetReal, fmi2DoStep, fmi2GetReal of the FMU's library (fmi.Slave.fast_calls)
    step: object
    get: object
    in_vr: object  # input value references (ctypes array)
    nin: int
    in_ptr: object  # where fmi2SetReal reads the inputs
    gather: object
    idx: np.ndarray  # positions in y of the inputs' sources
    in_buf: np.ndarray
    out_vr: object  # output value references
    nout: int
    out_ptr: object  # this component's slice of y
    h_i: float  # its step size [s] (every * h)
    slave: object  # orchestrator.cosim.fmi.Slave


def _plan(system, files, slaves, y, y_prev, layout):
    """An :class:`Entry` per component, in ``layout.order``."""
    plan = []
    source = y_prev if system.coupling == "jacobi" else y
    for name in layout.order:
        f, s = files[name], slaves[name]
        conns = [c for c in system.connections if c.dst == name]
        idx = np.array([layout.index[f"{c.src}.{c.src_var}"] for c in conns], dtype=np.intp)
        in_buf = np.zeros(max(1, len(conns)))
        first = _contiguous(idx)
        if first is not None:
            gather, in_ptr = None, _ptr(source, first)
        else:
            gather, in_ptr = source.take, _ptr(in_buf)
        outs = layout.outputs[name]
        set_, step_, get_ = s.fast_calls()
        plan.append(Entry(comp=s.fmu.component, set=set_, step=step_, get=get_,
                          in_vr=_vrs([f.variables[c.dst_var].valueReference for c in conns]),
                          nin=len(conns), in_ptr=in_ptr, gather=gather, idx=idx, in_buf=in_buf,
                          out_vr=_vrs([v.valueReference for v in outs]), nout=len(outs),
                          out_ptr=_ptr(y, layout.offsets[name]),
                          h_i=system.components[name].every * system.step, slave=s))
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


@dataclass
class Loop:
    """Everything the stepping loop reads, prepared once (:func:`context`), and its
    progress: ``done`` steps completed, ``rows`` of them still in ``rec.buf``."""

    plan: list  # Entry per component, in order
    everies: list
    jacobi: bool
    y: np.ndarray  # the outputs now
    y_prev: np.ndarray  # the outputs of the previous communication point (Jacobi)
    h: float  # [s] base step
    n_steps: int
    rec: Recording
    record: bool
    mon: int  # position in y of the monitored output (-1: none)
    e_max: float  # [m] |y[mon]| above this: track lost
    mon_name: str
    report_every: int
    progress: object  # progress(done, n_steps) or None
    stop: object  # signals.StopFlag
    result: object  # orchestrator.cosim.master.RunResult
    timeout: float = None  # [s] per FMU call (watchdog)
    spent: np.ndarray = None  # [s] per component, instrumented runs
    done: int = 0
    rows: int = 0


def context(system, files, slaves, y, layout, *, result, stop, chunk_rows, progress, record,
            spent):
    """The :class:`Loop` of one run: the plan of ``system``'s components (``files``,
    ``slaves``) over the outputs ``y`` laid out as ``layout``, writing into ``result``."""
    n_steps = round(system.stop / system.step)
    y_prev = y.copy()
    mon_comp, mon_var, e_max = system.monitor
    mon = layout.index.get(f"{mon_comp}.{mon_var}", -1)
    return Loop(plan=_plan(system, files, slaves, y, y_prev, layout),
                everies=[system.components[n].every for n in layout.order],
                jacobi=system.coupling == "jacobi", y=y, y_prev=y_prev, h=system.step,
                n_steps=n_steps, rec=Recording(len(y) + 1, system.step, chunk_rows if record else 1),
                record=record, mon=mon, e_max=float(e_max), mon_name=f"{mon_comp}.{mon_var}",
                report_every=max(1, n_steps // 100) if progress is not None else n_steps + 1,
                progress=progress, stop=stop, result=result, timeout=system.step_timeout,
                spent=spent)


def run_loop(ctx, lib=None):
    """Step ``ctx.n_steps`` times. The body is, per due component: gather, set, doStep,
    get, each status checked; then per step: record, divergence and monitor checks.
    With ``lib`` (the C kernel) the same body runs in C, a chunk of steps per call."""
    result, h = ctx.result, ctx.h
    if lib is not None:
        cmark = (ctypes.c_long * 2)(0, -1)
        by_index = [None] + [p.slave for p in ctx.plan]
        where = lambda: (by_index[cmark[0]], cmark[1])  # noqa: E731
        body = lambda: _kernel_steps(ctx, lib, cmark)  # noqa: E731
    else:
        mark = [None, -1]  # [slave being called, step]: what the watchdog looks at
        where = lambda: (mark[0], mark[1])  # noqa: E731
        body = lambda: _python_steps(ctx, mark)  # noqa: E731
    t0 = _time.perf_counter()
    try:
        with _watchdog(ctx.timeout, where, ctx.stop, h):
            if body():
                result.completed = True
                result.reason = "finished"
    except OutputError as exc:  # the recording could not spill to disk: the run cannot go on
        result.reason = "fault"
        result.message = str(exc)
    except CallTimeout:  # delivered in the master's own code (the FMU call had returned)
        _stopped(result, ctx.stop, ctx.done * h)
    except FmuCallError as exc:
        if ctx.stop[0] is True or isinstance(ctx.stop[0], StepTimeout):
            # a second signal raised KeyboardInterrupt, or the watchdog CallTimeout, inside an
            # FMU's code, which reported it as an error: interrupted or timed out, not faulted
            _stopped(result, ctx.stop, ctx.done * h)
        # An FMU that fails on a non-finite or exploding input (Gauss-Seidel hands a bad
        # value downstream within the step) is a divergence, reported with the fault.
        elif not _diverged(result, ctx.y, (ctx.done + 1) * h):
            result.reason = "fault"
            result.message = str(exc)
        else:
            result.message += f"; then {exc}"
    except KeyboardInterrupt:
        result.reason = "interrupted"
        result.message = f"interrupted at t = {ctx.done * h:.6g} s"
    finally:
        result.wall_loop = _time.perf_counter() - t0
        result.t_end = ctx.done * h
        if ctx.record:
            ctx.rec.finish(ctx.rows)
            result.recording = ctx.rec
            result.data = ctx.rec.array()
        else:
            ctx.rec.close()


def _track_lost(ctx):
    ctx.result.reason = "track_lost"
    t = ctx.done * ctx.h
    ctx.result.message = (f"|{ctx.mon_name}| = {abs(ctx.y[ctx.mon]):.4g} m exceeded "
                          f"{ctx.e_max:g} m at t = {t:.6g} s")


def _stopped(result, stop, t):
    """Set the outcome for a stop request (a signal, or the watchdog's StepTimeout)."""
    if isinstance(stop[0], StepTimeout):
        result.reason = "fault"
        result.message = str(stop[0])
    else:
        result.reason = "interrupted"
        result.message = f"interrupted at t = {t:.6g} s"


# What the Python loop unpacks of each Entry, in the order of its unpacking below: taken from
# the Entry by name (reordering Entry's fields cannot mix them up), then unpacked as plain
# locals (attribute look-ups in the loop would cost ~5 % of a step).
_LOOP_FIELDS = ("comp", "set", "step", "get", "in_vr", "nin", "in_ptr", "gather", "idx", "in_buf",
                "out_vr", "nout", "out_ptr", "h_i", "slave")


def _python_steps(ctx, mark):
    """The stepping loop in Python; True if it ran to the end."""
    everies, jacobi, y, y_prev, h = ctx.everies, ctx.jacobi, ctx.y, ctx.y_prev, ctx.h
    plan = [tuple(getattr(p, name) for name in _LOOP_FIELDS) for p in ctx.plan]
    rec, record, mon, e_max, stop = ctx.rec, ctx.record, ctx.mon, ctx.e_max, ctx.stop
    progress, report_every, n_steps = ctx.progress, ctx.report_every, ctx.n_steps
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
        done = ctx.done = n + 1
        if record:
            rows[i, 1:] = y
            i += 1
            if i == cap:
                rec.flush(i)
                i = 0
            ctx.rows = i
        if not dot(y) < bound2 and _diverged(ctx.result, y, done * h):
            return False
        if mon >= 0 and not abs(y[mon]) <= e_max:
            _track_lost(ctx)
            return False
        if done % report_every == 0:
            progress(done, n_steps)
        if stop[0]:
            _stopped(ctx.result, stop, done * h)
            return False
    return True


def _kernel_components(plan, everies):
    """The plan as the C kernel's array of agv_component (pointers into the plan's arrays,
    which the caller keeps alive)."""
    arr = (_kernel.Component * len(plan))()
    for c, (p, e) in enumerate(zip(plan, everies)):
        fmi = getattr(p.slave, "fmi", 2)  # FMI 3.0: the raw fmi3 functions, not fast_calls'
        set_, step_, get_ = p.slave.kernel_calls() if fmi == 3 else (p.set, p.step, p.get)
        arr[c] = _kernel.component(
            comp=p.comp, set_=set_, step_=step_, get_=get_, in_vr=p.in_vr, nin=p.nin,
            in_ptr=p.in_ptr, gather=p.idx if p.gather is not None else None,
            in_buf=_ptr(p.in_buf), out_vr=p.out_vr, nout=p.nout, out_ptr=p.out_ptr, h_i=p.h_i,
            every=e, fmi=fmi)
    return arr


def _kernel_steps(ctx, lib, cmark):
    """The stepping loop in C, one chunk per call (up to the next full recording chunk,
    progress report or KERNEL_STEPS steps); the outcomes are decided here exactly as in
    ``_python_steps``."""
    assert all(p.idx.dtype == np.intp and np.intp(0).itemsize == ctypes.sizeof(ctypes.c_long)
               for p in ctx.plan)
    comps = _kernel_components(ctx.plan, ctx.everies)
    run = lib.agv_run
    event = (ctypes.c_long * 3)()
    y, h, rec, record, stop = ctx.y, ctx.h, ctx.rec, ctx.record, ctx.stop
    y_p, yp_p = _ptr(y), _ptr(ctx.y_prev)
    ncols, cap = rec.ncols, len(rec.buf)
    cstop = ctypes.byref(stop.c)
    bound2 = BOUND * BOUND
    spent_p = _ptr(ctx.spent) if ctx.spent is not None else None
    while ctx.done < ctx.n_steps:
        done, i = ctx.done, ctx.rows
        n1 = min(ctx.n_steps, (done // ctx.report_every + 1) * ctx.report_every,
                 done + (cap - i) if record else ctx.n_steps, done + KERNEL_STEPS)
        rows = _ptr(rec.buf, i * ncols) if record else None
        k = run(comps, len(ctx.plan), y_p, yp_p, len(y), ctx.jacobi, h, done, n1, rows, ncols,
                bound2, ctx.mon, ctx.e_max, cstop, cmark, event, spent_p)
        done = ctx.done = done + k
        if record:
            i += k
            if i == cap:
                rec.flush(i)
                i = 0
            ctx.rows = i
        what = event[0]
        if what in (_kernel.SET, _kernel.STEP, _kernel.GET):
            slave = ctx.plan[event[1]].slave
            slave.time = done * h + (h if what == _kernel.GET else 0.0)
            slave.fail(_kernel.FUNCTION[what], event[2])
        if what == _kernel.BOUND:
            if _diverged(ctx.result, y, done * h):
                return False
            if ctx.mon >= 0 and not abs(y[ctx.mon]) <= ctx.e_max:  # the rest of the step's checks
                what = _kernel.MONITOR
            elif stop[0]:
                what = _kernel.STOP
        if what == _kernel.MONITOR:
            _track_lost(ctx)
            return False
        if done % ctx.report_every == 0:
            ctx.progress(done, ctx.n_steps)
        if what == _kernel.STOP or stop[0]:
            _stopped(ctx.result, stop, done * h)
            return False
    return True


@contextlib.contextmanager
def _watchdog(limit, where, stop, h):
    """With a per-step wall-time ``limit`` [s], a thread watches which FMU call the loop is
    in (``where()``: (slave or None, step)); one that lasts longer than ``limit`` sets
    ``stop[0]`` to a StepTimeout naming the component and raises :class:`CallTimeout` in the
    thread that steps (the caller's, a worker thread included). A Python FMU is interrupted
    inside its own code (pythonfmu reports the
    exception as fmi2Fatal, the FMU is not called again); code that never returns to Python
    (a hung C FMU) ends its call first. The run stops with reason "fault" and the
    timeout's message. A second Ctrl-C interrupts at once."""
    if not limit:
        yield
        return
    done = threading.Event()
    main = threading.get_ident()  # the thread that runs the loop (not always the main one)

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
                _async_raise(main, CallTimeout)
    thread = threading.Thread(target=watch, name="agv-step-watchdog", daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()
        _async_raise(main, None)  # a timeout that was not delivered any more is dropped


class CallTimeout(BaseException):
    """Raised in the stepping thread by the watchdog when an FMU call exceeds the limit."""


def _async_raise(thread_id, exc):
    """Raise ``exc`` (a class) in thread ``thread_id`` at its next Python instruction (None:
    cancel a pending one)."""
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread_id),
                                               ctypes.py_object(exc) if exc else None)


def _diverged(result, y, t):
    """Set the 'diverged' outcome if some output is non-finite or beyond BOUND."""
    bad = [result.columns[1 + i] for i in np.flatnonzero(~(np.abs(y) < BOUND))]
    if not bad:  # the sum of squares tripped, but every single value is in range
        return False
    result.reason = "diverged"
    result.message = (f"{', '.join(bad[:3])} became non-finite or exceeded "
                      f"{BOUND:g} at t = {t:.6g} s")
    return True

"""The co-simulation master: fixed communication step, Gauss-Seidel or Jacobi.

Each base step ``n`` (time ``t = n*h``, integer counter) every component due at
``n`` reads its connected inputs, steps from ``t`` to ``t + every*h`` and
publishes its outputs. In Gauss-Seidel coupling the components run in
dependency order (``system.topological_order``), so a block sees the current
outputs of the blocks before it and the loop breakers' (the plant's) outputs of
the previous step, as in (12) and (15). In Jacobi coupling every block reads the
outputs of the previous communication point.

All outputs live in one float64 array ``y``; each FMU writes its outputs into
its slice with one ``fmi2GetReal`` and reads its inputs with one gather and one
``fmi2SetReal``. Nothing is allocated inside the loop.
"""

import contextlib
import ctypes
import math
import os
import time as _time
from dataclasses import dataclass, field

import numpy as np

from .errors import ConfigError, FmuCallError
from .fmi import Slave, extraction_for
from .system import topological_order, validate

BOUND = 1e12  # |value| beyond which an output counts as diverged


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

    def column(self, name):
        return self.data[:, self.columns.index(name)]


def _ptr(array, offset=0):
    return ctypes.cast(array.ctypes.data + 8 * offset, ctypes.POINTER(ctypes.c_double))


def _vrs(refs):
    arr = (ctypes.c_uint * max(1, len(refs)))(*refs)
    return arr


def simulate(system, progress=None, record=True, lock=None):
    """Run ``system``; return a RunResult. Raises ConfigError before any step.

    ``lock`` (a context-manager factory) is held while the FMU files are read,
    unzipped and instantiated, so a concurrent build cannot swap a file between
    reading its model description and loading its binary.
    """
    slaves = {}
    t_wall0 = _time.perf_counter()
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
        _loop(system, order, files, slaves, y, offsets, out_names, index, n_steps, result,
              progress, record)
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


def _plan(system, order, files, slaves, y, y_prev, offsets, out_names, index):
    """Preallocated per-component call data for the stepping loop."""
    plan = []
    source = y_prev if system.coupling == "jacobi" else y
    for name in order:
        f, s = files[name], slaves[name]
        conns = [c for c in system.connections if c.dst == name]
        in_vr = _vrs([f.variables[c.dst_var].valueReference for c in conns])
        idx = np.array([index[f"{c.src}.{c.src_var}"] for c in conns], dtype=np.intp)
        in_buf = np.zeros(max(1, len(conns)))
        outs = out_names[name]
        out_vr = _vrs([v.valueReference for v in outs])
        set_, step_, get_ = s.fast_calls()
        every = system.components[name].every
        plan.append((every, s.fmu.component, set_, step_, get_, in_vr, len(conns), in_buf,
                     _ptr(in_buf), idx, out_vr, len(outs), _ptr(y, offsets[name]),
                     every * system.step, s, source))
    return plan


def _loop(system, order, files, slaves, y, offsets, out_names, index, n_steps, result,
          progress, record):
    h = system.step
    y_prev = y.copy()
    plan = _plan(system, order, files, slaves, y, y_prev, offsets, out_names, index)
    jacobi = system.coupling == "jacobi"
    mon_comp, mon_var, e_max = system.monitor
    mon = index.get(f"{mon_comp}.{mon_var}")
    rows = np.empty((n_steps if record else 1, len(y) + 1))
    take = np.take
    copyto = np.copyto
    report_every = max(1, n_steps // 100)
    done = 0
    t0 = _time.perf_counter()
    try:
        for n in range(n_steps):
            t = n * h
            if jacobi:
                copyto(y_prev, y)
            for (every, comp, set_, step_, get_, in_vr, nin, in_buf, in_ptr, idx, out_vr,
                 nout, out_ptr, h_i, slave, src) in plan:
                if n % every:
                    continue
                if nin:
                    take(src, idx, out=in_buf)
                    st = set_(comp, in_vr, nin, in_ptr)
                    if st > 1:
                        slave.time = t
                        slave.fail("fmi2SetReal", st)
                st = step_(comp, t, h_i, 1)
                if st > 1:
                    slave.time = t
                    slave.fail("fmi2DoStep", st)
                if nout:
                    st = get_(comp, out_vr, nout, out_ptr)
                    if st > 1:
                        slave.time = t + h_i
                        slave.fail("fmi2GetReal", st)
            done = n + 1
            if record:
                rows[n, 1:] = y
            total = y.sum()
            if not abs(total) < BOUND:
                bad = [result.columns[1 + i] for i in np.flatnonzero(~(np.abs(y) < BOUND))]
                result.reason = "diverged"
                result.message = (f"{', '.join(bad[:3])} became non-finite or exceeded "
                                  f"{BOUND:g} at t = {done * h:.6g} s")
                break
            if mon is not None and not y[mon] <= e_max:
                result.reason = "track_lost"
                result.message = (f"{mon_comp}.{mon_var} = {y[mon]:.4g} m exceeded "
                                  f"{e_max} m at t = {done * h:.6g} s")
                break
            if progress is not None and done % report_every == 0:
                progress(done, n_steps)
        else:
            result.completed = True
            result.reason = "finished"
    except FmuCallError as exc:
        result.reason = "fault"
        result.message = str(exc)
    except KeyboardInterrupt:
        result.reason = "interrupted"
        result.message = f"interrupted at t = {done * h:.6g} s"
    finally:
        result.wall_loop = _time.perf_counter() - t0
        result.t_end = done * h
        if record:
            rows = rows[:done]
            rows[:, 0] = np.arange(1, done + 1) * h
            result.data = rows

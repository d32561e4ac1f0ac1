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
:class:`~orchestrator.cosim.recording.Recording`, which spills full chunks to a
temporary file, so memory is bounded for any run length. Nothing is allocated
inside the loop except when a chunk is full.

This module sets a run up (validation, loading, the start pose, initialisation, the output
layout) and hands it to :mod:`orchestrator.cosim.stepping`, where the loop body runs in C
(:mod:`orchestrator.cosim.kernel`, ``csrc/agv_kernel.c``) when a C compiler is available, else in
Python. The kernel makes the same FMI calls with the same arguments in the same order and
returns to Python for every decision (a bad status, divergence, track loss, a stop request,
a full chunk, a progress report), so both give bitwise the same results
(tests/cosim/test_kernel.py).
"""

import contextlib
from dataclasses import dataclass, field

import numpy as np

from orchestrator.cosim import kernel as _kernel
from orchestrator.cosim import warm as _warm
from orchestrator.cosim.fmi import Slave, extraction_for
from orchestrator.cosim.model_exchange import MeSlave
from orchestrator.cosim.recording import CHUNK_ROWS
from orchestrator.cosim.stepping import context, run_loop
from orchestrator.cosim.system import split_name, start_values, topological_order, validate
from orchestrator.cosim.wiring import wiring
from orchestrator.errors import ConfigError, FmuCallError
from orchestrator.signals import StopFlag, deferred_signals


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
    sha256: dict = field(default_factory=dict)  # component -> SHA-256 of the FMU bytes loaded
    order: list = field(default_factory=list)
    step: float = 0.0
    stop: float = 0.0
    coupling: str = "gs"
    every: dict = field(default_factory=dict)
    wall_loop: float = 0.0  # [s] wall time of the stepping loop
    recording: object = None  # the Recording behind ``data`` (None for a result built by hand)
    loop: str = ""  # "c" (orchestrator/cosim/csrc/agv_kernel.c) or "python": what stepped the run
    component_times: dict = field(default_factory=dict)  # [s] per component, instrumented runs
    monitor: tuple = ()  # (component, variable, e_max) of the track-loss test
    wiring: dict = field(default_factory=dict)  # orchestrator.cosim.wiring.wiring of the system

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


LOOPS = ("auto", "c", "python")


def simulate(system, progress=None, record=True, lock=None, chunk_rows=CHUNK_ROWS,
             instrument=False, *, loop="auto", stop=None, warm=False):
    """Run ``system``; return a RunResult. Raises ConfigError before any step.

    ``lock`` (a context-manager factory) is held while the FMU files are read,
    unzipped and instantiated, so a concurrent build cannot swap a file between
    reading its model description and loading its binary. ``chunk_rows`` is the
    number of recorded rows kept in memory; beyond it rows spill to a temporary
    file (see :mod:`orchestrator.cosim.recording`). ``instrument=True`` runs the kernel with a
    timer around each component's calls (nothing recorded) and puts their wall time into
    ``result.component_times`` (used by ``bench``; the normal loop carries no timers).

    ``loop``: "c" steps with the C kernel (:mod:`orchestrator.cosim.kernel`; ConfigError if it
    cannot be compiled here), "python" with the Python loop, "auto" (default) with the
    kernel when it is available. Both make the same FMI calls with the same arguments in
    the same order, so they give bitwise the same results (tested); ``result.loop`` says
    which one ran.

    ``warm=True`` takes each component initialised from this process's pool when an earlier
    warm run had the same FMU, parameters and stop time (its saved FMU state is restored:
    :mod:`orchestrator.cosim.warm`), or reset (``fmi2Reset``) for new parameters, and keeps
    the instances for the next run (tune, studies and sweeps run warm); the results are
    bitwise those of a cold run.
    """
    if loop not in LOOPS:
        raise ConfigError(f"unknown loop {loop!r}; allowed: {', '.join(LOOPS)}")
    if instrument and loop == "python":
        raise ConfigError("instrument=True times the calls inside the C kernel; loop must be "
                          "'c' or 'auto', got 'python'")
    lib = None
    if any(c.interface == "me" for c in system.components.values()):  # the Python loop steps it
        if loop == "c" or instrument:
            raise ConfigError("a Model Exchange component (plant = \"me\") is stepped by the "
                              "Python loop only: loop must be 'python' or 'auto'")
        loop, warm = "python", False  # (the warm pool keeps co-simulation instances)
    if loop != "python":
        lib = _kernel.load()
        if lib is None and (loop == "c" or instrument):
            raise ConfigError(f"the C stepping kernel is not available: {_kernel.unavailable()}")
    slaves = {}
    # set by SIGINT/SIGTERM (orchestrator.signals) or the watchdog; a caller that defers
    # signals itself around the run passes its own flag
    own = stop is None
    stop = StopFlag() if own else stop
    with deferred_signals(stop):  # never raise KeyboardInterrupt inside an FMU call
        result = _simulate(system, _Options(progress=progress, record=record, lock=lock,
                                            chunk_rows=chunk_rows, instrument=instrument, stop=stop,
                                            lib=lib, pool=_warm.pool() if warm else None), slaves)
    if own and stop[0] is True and result.reason != "interrupted":
        # a signal after the last step (while the instances were freed): never swallowed;
        # a caller that passes its own flag (the CLI) decides itself
        raise KeyboardInterrupt
    return result


@dataclass
class Layout:
    """Where the outputs live: every Real output of every component, in ``order``, one
    float64 each in ``y``; ``index["comp.var"]`` is its position, ``columns`` the recorded
    names (``time`` first)."""

    order: list
    offsets: dict  # component -> first index in y
    outputs: dict  # component -> its Real output variables (fmpy ScalarVariable)
    index: dict
    columns: list

    @classmethod
    def of(cls, order, files):
        offsets, outputs, columns, k = {}, {}, ["time"], 0
        for name in order:
            outs = [v for v in files[name].md.modelVariables
                    if v.causality == "output" and v.type == "Real"]
            offsets[name], outputs[name] = k, outs
            columns += [f"{name}.{v.name}" for v in outs]
            k += len(outs)
        index = {f"{n}.{v.name}": offsets[n] + i for n in order for i, v in enumerate(outputs[n])}
        return cls(order, offsets, outputs, index, columns)

    @property
    def size(self):
        return len(self.columns) - 1


@dataclass
class _Options:
    """How :func:`simulate` runs a system: its arguments as checked, the stop flag, the C
    kernel (``lib``, None for the Python loop) and the warm pool (None for a cold run)."""
    progress: object
    record: bool
    lock: object
    chunk_rows: int
    instrument: bool
    stop: object
    lib: object
    pool: object


def _simulate(system, run, slaves):
    """Load, initialise and step ``system`` as ``run`` (:class:`_Options`) says, the
    instances in ``slaves`` (freed by the caller; a pooled one is handed back here)."""
    lock, pool, stop, instrument = run.lock, run.pool, run.stop, run.instrument
    try:
        with (lock() if lock else contextlib.nullcontext()):
            files = validate(system)
            order = topological_order(system)
            for name in order:
                f = files[name]
                extraction = extraction_for(f)
                if pool is None:  # (warm: instantiated in _initialise unless pooled)
                    slaves[name] = _slave_class(system.components[name])(name, f, extraction)
        layout = Layout.of(order, files)
        y = np.zeros(layout.size)
        params = _initialise(system, files, slaves, y, layout, pool)
        result = RunResult(columns=layout.columns, data=np.empty((0, len(layout.columns))),
                           completed=False, reason="fault", t_end=0.0, parameters=params,
                           order=order, fmus={n: (files[n].path, files[n].md.guid) for n in order},
                           sha256={n: slaves[n].sha256 for n in order},
                           step=system.step, stop=system.stop, coupling=system.coupling,
                           every={n: system.components[n].every for n in order},
                           monitor=tuple(system.monitor), wiring=wiring(system, files))
        if stop[0]:  # a signal during loading or initialisation
            raise KeyboardInterrupt
        result.loop = "c" if run.lib is not None else "python"
        spent = np.zeros(len(order)) if instrument else None  # the kernel times each component
        ctx = context(system, files, slaves, y, layout, result=result, stop=stop,
                      chunk_rows=run.chunk_rows, progress=None if instrument else run.progress,
                      record=run.record and not instrument, spent=spent)
        if ctx.progress is not None:  # every FMU initialised, no step taken yet
            ctx.progress(0, ctx.n_steps)
        run_loop(ctx, run.lib)
        if instrument:
            result.component_times = dict(zip(order, spent.tolist()))
        return result
    finally:
        for s in slaves.values():
            if pool is not None and pool.owns(s):
                pool.release(s)
            else:
                s.free()


def _slave_class(comp):
    """The class of the instance of ``comp``: a co-simulation :class:`Slave`, or for
    ``interface = "me"`` a :class:`orchestrator.cosim.model_exchange.MeSlave`."""
    return MeSlave if comp.interface == "me" else Slave


def _set_parameters(slave, f, parameters):
    reals = [(f.variables[n].valueReference, v) for n, v in parameters.items()
             if f.variables[n].type == "Real"]
    ints = [(f.variables[n].valueReference, v) for n, v in parameters.items()
            if f.variables[n].type == "Integer"]
    if reals:
        slave.call("setReal", [r for r, _ in reals], [float(v) for _, v in reals])
    if ints:
        slave.call("setInteger", [r for r, _ in ints], [int(v) for _, v in ints])


def _initialise(system, files, slaves, y, layout, pool=None):
    """setupExperiment, parameters, the start pose, initialisation mode, initial outputs.

    The components are initialised in ``layout.order``, so the start pose's source (the
    planner) is initialised, and its first point is in ``y``, before its target (the plant)."""
    params = {}
    first = lambda name: y[layout.index[name]]  # noqa: E731  an output at t0, once initialised
    sp_target = split_name(system.start_pose.target[0])[0] if system.start_pose else None
    for name in layout.order:
        comp, f = system.components[name], files[name]
        values = dict(comp.parameters)
        if name == sp_target:
            values.update(start_values(system, files, first).get(name, {}))
        key = pool.key(f, values, system.stop) if pool is not None else None
        s = pool.take(name, key) if pool is not None else slaves[name]
        if s is None:
            s = Slave(name, f, extraction_for(f))
        slaves[name] = s
        if not s.initialized:
            try:
                s.call("setupExperiment", None, 0.0, system.stop)
                _set_parameters(s, f, values)
                s.call("enterInitializationMode")
                s.call("exitInitializationMode")
            except FmuCallError as exc:
                raise InitError(f"{name} rejected its parameters: {exc.log or exc}") from None
            s.initialized = True
            if pool is not None:
                pool.keep(name, key, s)
        outs = layout.outputs[name]
        if outs:
            vals = s.call("getReal", [v.valueReference for v in outs])
            y[layout.offsets[name]:layout.offsets[name] + len(outs)] = vals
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



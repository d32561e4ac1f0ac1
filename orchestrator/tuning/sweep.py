"""Parameter sweeps: a grid (or a list) of settings, one simulation each, a table back.

    from orchestrator import sweep
    table = sweep("lemniscate", grid={"tracker.K": [0.5, 1.0, 1.5], "plant.m": [200, 250]},
                  workers=2, fmus="native")
    table[["tracker.K", "plant.m", "guidance.MAE", "completed"]]

The points run on local Dask worker processes or an existing scheduler, with the same
options as ``tune`` (:mod:`orchestrator.tuning.evaluators`), or in this process
(``workers=0``). Points travel in chunks, and each worker keeps its FMU instances between
the points of a chunk and across chunks (``orchestrator.cosim.master.simulate``'s ``warm``,
:mod:`orchestrator.cosim.warm`): a component whose parameters the point leaves as they were
is restored from its saved initialised state, one whose parameters change is reset
(``fmi2Reset``) and initialised again, so a point costs at most one initialisation and the
stepping, never an instantiation.

A row per point, in the order of the points (the Cartesian product in the grid's key order,
the last key fastest, or the list as given): the settings, ``completed``, ``reason``,
``message``, ``t_end`` and every metric (45)-(49) of both error definitions as
``<definition>.<metric>`` (``guidance.MAE``, ``tracking.RMSE``, ...). A point an FMU rejects
or that fails is a row (``completed`` False, ``reason`` ``rejected``, ``fault``, ...), not an
exception; bad names or values, and a grid of more than :data:`MAX_POINTS` points, are a
ConfigError before anything runs (or is allocated: :func:`check_point_count`).

Two settings choose the system rather than a parameter (:data:`AXES`): ``controller`` (a
controller's name, as ``make_system``'s) and ``tracker`` (the path of an FMU that replaces
the tracker, as ``replace={"tracker": path}``). The points of each combination of the two run
as one sweep of their own system (one evaluator each, in the order of first appearance);
their rows come back in the order of the points, with the name or the path as given.
"""

import itertools
import math
import time
from pathlib import Path

from orchestrator.building import build as fmu_build
from orchestrator.config import make_system
from orchestrator.cosim import fmu_store
from orchestrator.cosim import master  # master.simulate: looked up at each call
from orchestrator.cosim.system import split_name, validate
from orchestrator.cosim.values import check_fixed, check_value
from orchestrator.defaults import OPTION
from orchestrator.errors import ConfigError
from orchestrator.outputs.metrics import all_metrics
from orchestrator.tuning.evaluators import (CONNECT_TIMEOUT, Interrupted, check_scheduler,
                                            evaluator)

METRICS = ("MAE", "RMSE", "ME", "STD", "MAX", "YAR")
POINTS_PER_CHUNK = 10  # points of one Dask task (amortises the task overhead, ~ms each)
# the most points of one sweep (the API's and the CLI's): 10^5 rows of the table are about
# 100 MB and, at 20 points/s, more than an hour; a bigger grid is several sweeps
MAX_POINTS = 100_000
AXES = ("controller", "tracker")  # settings that choose the system: a name, an FMU path


def check_point_count(counts):
    """ConfigError unless the grid of ``counts`` (``{setting: number of values}``, the
    Cartesian product, or the number of listed points) has at most :data:`MAX_POINTS`
    points; called before the points, or the values of a ``LOW:HIGH:N`` range, are made."""
    listed = isinstance(counts, int)
    total = counts if listed else math.prod(counts.values())
    if total > MAX_POINTS:
        sizes = "" if listed else " (" + " x ".join(f"{k} {n}" for k, n in counts.items()) + ")"
        raise ConfigError(f"the grid has {total} points{sizes}, more than the bound of "
                          f"{MAX_POINTS} points of one sweep; split it into smaller sweeps")


def points_of(grid):
    """The list of ``{setting: value}`` points of ``grid``: a mapping of setting to a list
    of values (the Cartesian product, the last key fastest) or a list of mappings."""
    if isinstance(grid, dict):
        if not grid:
            raise ConfigError("grid is empty: give {setting: [values]} or a list of settings")
        keys = list(grid)
        for k in keys:
            values = grid[k]
            if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
                raise ConfigError(f"grid[{k!r}] must be a list of values, got {values!r}")
        check_point_count({k: len(grid[k]) for k in keys if hasattr(grid[k], "__len__")})
        lists = []
        for k in keys:  # an iterator is read up to one value past the bound
            lists.append(list(itertools.islice(grid[k], MAX_POINTS + 1)))
            if len(lists[-1]) > MAX_POINTS:
                raise ConfigError(f"grid[{k!r}] has more than {MAX_POINTS} values, the bound of "
                                  "points of one sweep; split it into smaller sweeps")
        check_point_count({k: len(v) for k, v in zip(keys, lists)})
        if any(not v for v in lists):
            raise ConfigError("every grid setting needs at least one value")
        return [dict(zip(keys, combo)) for combo in itertools.product(*lists)]
    if isinstance(grid, (list, tuple)) and grid and all(isinstance(p, dict) for p in grid):
        check_point_count(len(grid))
        return [dict(p) for p in grid]
    raise ConfigError("grid must be {setting: [values]} or a non-empty list of {setting: value}")


def _check_points(system, points):
    """ConfigError unless every setting names a parameter or input of the system's FMUs and
    every value suits its type (checked once, before any simulation)."""
    files = validate(system.copy())
    for point in points:
        for name, value in point.items():
            if name in AXES:
                continue  # checked by _check_axis
            comp, var = split_name(name, "sweep setting")
            check_fixed(system, name, value, "sweep setting")
            if comp not in files:
                raise ConfigError(f"sweep setting {name}: unknown component {comp!r}; "
                                  f"components: {', '.join(files)}")
            v = files[comp].variables.get(var)
            if v is None or v.causality != "input":
                v = files[comp].variable(var, "parameter", comp)
            if isinstance(value, str):
                raise ConfigError(f"sweep setting {name} = {value!r} is not a number")
            check_value(comp, var, v, value)


def _check_axis(name, value):
    """ConfigError unless ``value`` suits the system-choosing setting ``name``."""
    if name == "controller":
        choices = OPTION["controller"].choices
        if not isinstance(value, str) or value not in choices:
            raise ConfigError(f"sweep setting controller = {value!r}: expected a controller "
                              f"name, one of {', '.join(choices)}")
    else:
        if not isinstance(value, (str, Path)) or Path(value).suffix != ".fmu":
            raise ConfigError(f"sweep setting tracker = {value!r}: expected the path of a "
                              "tracker FMU (PATH.fmu)")
        if not Path(value).is_file():
            raise ConfigError(f"sweep setting tracker = {str(value)!r}: no such FMU file")


def _groups(points, options):
    """``[(make_system keywords, [(index, point without the AXES)])]``: the points grouped
    by their ``controller`` and ``tracker`` (each value checked), in order of appearance."""
    groups = {}
    for i, point in enumerate(points):
        for name in AXES:
            if name in point:
                _check_axis(name, point[name])
        key = tuple(str(point[n]) if n in point else None for n in AXES)
        groups.setdefault(key, []).append((i, {k: v for k, v in point.items() if k not in AXES}))
    out = []
    for (controller, tracker), items in groups.items():
        kw = dict(options)
        if controller is not None:
            kw["controller"] = controller
        if tracker is not None:
            kw["replace"] = {**(options.get("replace") or {}), "tracker": tracker}
        out.append((kw, items))
    return out


def run_point(system, point, loop="auto"):
    """One point on a copy of ``system``: its row (settings, outcome, metrics)."""
    sysm = system.copy()
    for name, value in point.items():
        comp, _, var = name.partition(".")
        sysm.components[comp].parameters[var] = value
    row = dict(point)
    try:
        result = master.simulate(sysm, record=True, warm=True, loop=loop)
    except master.InitError as exc:  # an FMU refused the point's parameters: a row, not an error
        row.update(completed=False, reason="rejected", message=str(exc)[:300], t_end=0.0)
        return row
    if result.reason == "interrupted":  # a signal: the sweep stops (an unfinished point is
        raise KeyboardInterrupt          # no row)
    row.update(completed=result.completed, reason=result.reason, message=result.message[:300],
               t_end=result.t_end)
    errors = all_metrics(result)
    for definition in ("guidance", "tracking"):
        m = errors.get(definition, {})
        for k in METRICS:
            row[f"{definition}.{k}"] = m.get(k, math.nan)
    return row


def run_chunk(system, chunk):
    """What a worker runs: ``[(index, row)]`` for ``chunk`` = ``(loop, [(index, point)])``."""
    loop, items = chunk
    return [(i, run_point(system, p, loop)) for i, p in items]


class SweepInterrupted(KeyboardInterrupt):
    """A signal stopped the sweep: ``table`` holds the rows of the points that finished
    (in the order of the points; its ``attrs`` as :func:`sweep`'s), ``total`` the number of
    points of the grid."""

    def __init__(self, table, total):
        super().__init__()
        self.table, self.total = table, total


def columns(points):
    """The columns of a sweep's table of ``points``."""
    settings = list(dict.fromkeys(k for p in points for k in p))
    return settings + ["completed", "reason", "message", "t_end"] + [
        f"{d}.{m}" for d in ("guidance", "tracking") for m in METRICS]


def sweep(trajectory=None, grid=None, *, workers=None, scheduler=None, connect_timeout=None,
          security=None, progress=True, chunk=POINTS_PER_CHUNK, loop="auto", build=True,
          **options):
    """Run every point of ``grid`` and return a pandas DataFrame, one row per point.

    Parameters
    ----------
    trajectory : str, optional
        ``circle``, ``ellipse`` or ``lemniscate`` (or given by ``scenario``).
    grid : mapping or list
        ``{"comp.var": [values], ...}`` (Cartesian product, the last key fastest) or a list of
        ``{"comp.var": value}`` points; any parameter, or an input to hold constant; also
        ``controller`` (names, e.g. ``["lpc", "pid"]``) and ``tracker`` (paths of tracker
        FMUs that replace the tracker), each combination on a system of its own.
    workers : int, optional
        Local Dask worker processes (default one per core); ``0`` runs in this process.
    scheduler : str, optional
        ``tcp://HOST:PORT`` or ``tls://HOST:PORT`` of an existing Dask scheduler (trusted
        only; ``security`` its TLS settings, ``connect_timeout`` [s] to reach it).
    progress : bool
        Print a progress bar (tqdm, on stderr).
    chunk : int
        Points per Dask task (default 10; in this process each point is its own).
    loop : str
        ``auto``, ``c`` or ``python`` (as :func:`orchestrator.simulate`).
    build : bool
        Build the project's FMUs first if they are missing or stale.
    **options
        The keywords of :func:`orchestrator.config.make_system` (``controller``, ``fmus``,
        ``stop``, ``parameters``, ``replace``, ...), the same for every point; a point's
        settings win over ``parameters``.

    Returns
    -------
    pandas.DataFrame
        The settings, ``completed``, ``reason``, ``message``, ``t_end`` and
        ``<definition>.<metric>`` for both error definitions; ``attrs["wall"]`` the wall time
        [s] of the points, ``attrs["startup"]`` that of starting the workers (or reaching
        the scheduler) and ``attrs["where"]`` where the points ran.

    Raises
    ------
    SweepInterrupted
        (a KeyboardInterrupt) on SIGINT, SIGTERM or SIGHUP: the unfinished points are
        cancelled, and its ``table`` holds the rows of the points that finished. In this
        process every point is its own batch, so each finished point is kept.
    """
    points = points_of(grid)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise ConfigError(f"chunk must be an integer >= 1, got {chunk!r}")
    timeout = CONNECT_TIMEOUT if connect_timeout is None else connect_timeout
    check_scheduler(scheduler, timeout, security)
    groups = [(make_system(trajectory, **kw), items) for kw, items in _groups(points, options)]
    if build and any(fmu_store.uses_project_fmus(system) for system, _ in groups):
        fmu_build.ensure_built()
    with fmu_store.fmu_lock(shared=True):
        for system, items in groups:  # every point of every system, before anything runs
            _check_points(system, [p for _, p in items])
    rows = [None] * len(points)
    bar = _bar(len(points), progress)
    t0 = time.perf_counter()
    startup, where = 0.0, []

    def keep(done):
        for i, row in done:
            rows[i] = {**points[i], **row}  # the point's settings as given, axes first
        if bar is not None:
            bar.update(len(done))
    ev = None
    try:
        for system, items in groups:
            t1 = time.perf_counter()
            ev = evaluator(system, run_chunk, workers, scheduler, timeout, security)
            startup += time.perf_counter() - t1
            where.append(ev.where)
            size = 1 if ev.n_workers == 0 else chunk  # in this process: a point per batch
            chunks = [(loop, items[k:k + size]) for k in range(0, len(items), size)]
            wave = max(1, ev.n_workers * 2)  # chunks per batch: the bar moves between batches
            for k in range(0, len(chunks), wave):
                for done in ev(chunks[k:k + wave]):
                    keep(done)
            ev.close()
            ev = None
    except KeyboardInterrupt as exc:  # keep every finished point
        for done in (exc.done.values() if isinstance(exc, Interrupted) else ()):
            keep(done)
        raise SweepInterrupted(_table([r for r in rows if r is not None], points, where, t0,
                                      startup), len(points)) from None
    finally:
        if ev is not None:
            ev.close()
        if bar is not None:
            bar.close()
    return _table(rows, points, where, t0, startup)


def _table(rows, points, where, t0, startup):
    import pandas as pd  # start-up time: pandas only when a table is made
    table = pd.DataFrame(rows, columns=columns(points) if not rows else None)
    table.attrs["wall"] = time.perf_counter() - t0 - startup
    table.attrs["startup"] = startup
    table.attrs["where"] = ", ".join(dict.fromkeys(where)) or "nowhere"
    return table


def _bar(total, progress):
    if not progress:
        return None
    from tqdm import tqdm  # only with a progress bar
    return tqdm(total=total, unit="point", desc="sweep", leave=False)

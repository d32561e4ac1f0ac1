"""GA tuning of the PID tracker gains (fitness (44)) and the PI wheel-speed gains (19).

``tune(kind, trajectory, ...)`` is the library function behind ``python -m orchestrator
tune pid|pi``: it configures the system with :func:`orchestrator.config.make_system`, runs
the GA of :mod:`orchestrator.tuning.ga` with its evaluations on :mod:`orchestrator.tuning.evaluators`
(Dask workers by default), and writes into ``out`` (default ``results/tune-<kind>-<curve>``):
``checkpoint.json`` after every generation, then ``history.csv``, ``convergence.png``,
``best.toml`` and ``tune.json``.

Committed gains are never replaced by surprise: the gains file is written only when
``gains_out`` names one, and then only if the new gains are better (lower fitness) than
the gains already in its table, evaluated on the same problem; ``accept_worse=True``
writes them anyway, saying so. Every output location is checked before the first
evaluation.
"""

import json
import math
import os
import random
import sys
import time
from pathlib import Path

from orchestrator.building import build as fmu_build
from orchestrator.config import make_system
from orchestrator.cosim import fmu_store
from orchestrator.cosim.system import TRAJECTORIES, validate
from orchestrator.errors import ConfigError
from orchestrator.files import atomic_write, check_output_dir, mark, sha256
from orchestrator.outputs.results import command_line, jsonable, versions
from orchestrator.paths import RESULTS_DIR, relative
from orchestrator.signals import deferred_signals
from orchestrator.tuning import ga
from orchestrator.tuning.evaluators import (CONNECT_TIMEOUT, ClusterError, DaskEvaluator,
                                            check_scheduler, evaluator)
from orchestrator.tuning import fitness  # fitness.evaluate_genes: looked up at each call
from orchestrator.tuning.gains import (format_gains, gains_path, load_gains, merge_gains, numbers,
                                       section)

KINDS = ("pid", "pi", "pure-pursuit", "stanley", "lpc", "lpc-tricycle")  # pi: the PI gains;
# else a tracker's, by (44)
TRACKER = "tracker"  # the system's tracker as it is (a replaced one): the parameters bounds names
TRACKER_NAMES = {"pid": "PID", "pure-pursuit": "pure pursuit", "stanley": "Stanley",
                 "lpc": "Lyapunov (differential)", "lpc-tricycle": "Lyapunov (tricycle)"}
OUTPUTS = ("checkpoint.json", "history.csv", "convergence.png", "best.toml", "tune.json")


def _problem(system, kind, trajectory):
    """What is simulated, as plain data (stored in the checkpoint, checked on resume): the
    settings, every parameter, and each FMU file by name and SHA-256."""
    return {"kind": kind, "trajectory": trajectory, "settings": _jsonable(system.settings),
            "stop": system.stop, "step": system.step, "coupling": system.coupling,
            "monitor": list(_jsonable(system.monitor)),
            "parameters": {n: _jsonable(dict(c.parameters)) for n, c in system.components.items()},
            "every": {n: c.every for n, c in system.components.items()},
            "fmus": {n: [os.path.basename(c.fmu), sha256(c.fmu)]
                     for n, c in system.components.items()}}


def _jsonable(x):
    return json.loads(json.dumps(jsonable(x)))


def _check_gains_out(path):
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"--gains-out {path}: is a directory; expected a gains file (TOML)")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"--gains-out {path}: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise ConfigError(f"--gains-out {path}: not writable")
    if p.exists():
        load_gains(str(p))  # a file that is not a gains file is refused before any work


def _check_out(out):
    out = check_output_dir(out, kind="tune")
    parent = out.parent
    probe = out if out.is_dir() else parent
    if not probe.exists():
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"--out {out}: cannot create it ({exc.strerror})") from None
    if not os.access(probe, os.W_OK):
        raise ConfigError(f"--out {out}: not writable")
    return out


def tune(kind, trajectory="lemniscate", *, out=None, gains_out=None, accept_worse=False,
         resume=False, force=False, workers=None, scheduler=None,
         connect_timeout=None, security=None, bounds=None, population=None, generations=None,
         crossover=None, mutation=None, elite=None, seed=None, progress=True, log=None,
         **system_options):
    """Tune the PID tracker gains (``kind="pid"``, fitness (44)) or the PI gains (``"pi"``,
    fitness (19)) on ``trajectory`` with the GA; return a summary dict.

    Parameters
    ----------
    kind : str
        ``pi`` or a tracker of :data:`KINDS`; or ``tracker``: the parameters ``bounds`` names
        of the system's tracker as configured (e.g. ``replace={"tracker": "my.fmu"}``), by
        fitness (44) with the same GA budget.
    trajectory : str
        ``circle``, ``ellipse`` or ``lemniscate``.
    out : path, optional
        Output directory (default ``results/tune-<kind>-<trajectory>``).
    gains_out : path, optional
        Gains file to update with the best gains if they beat the gains already there:
        ``tuned`` or ``paper`` (the committed files, as for ``gains``) or a path (default:
        write no gains file).
    accept_worse : bool
        Write ``gains_out`` even if the new gains are worse than the ones there.
    resume, force : bool
        Continue from ``out/checkpoint.json``; start over although it exists.
    workers : int, optional
        Local Dask workers (default one per core; 0 = in this process).
    scheduler : str, optional
        ``tcp://`` or ``tls://`` address of an existing Dask scheduler.
    connect_timeout : float, optional
        Seconds to reach ``scheduler`` (default 10).
    security : distributed.Security, optional
        Dask's TLS settings for a ``tls://`` scheduler.
    bounds : mapping, optional
        ``{gain: (low, high)}`` overriding :data:`orchestrator.tuning.ga.DEFAULT_BOUNDS`.
    population, generations, crossover, mutation, elite, seed : optional
        GA settings (defaults :data:`orchestrator.tuning.ga.DEFAULTS`, the paper's where it gives them).
    progress : bool
        Show a progress bar on stderr.
    log : callable, optional
        Receives one-line messages (default: print to stderr).
    **system_options
        Keywords of :func:`orchestrator.config.make_system` (``gains``, ``parameters``,
        ``stop``, ``coupling``, ``e_max``, ...).

    Returns
    -------
    dict
        ``best`` (gain values), ``fitness``, ``reason``, ``t_end``, ``out``,
        ``gains_written`` and the GA ``config``.
    """
    log = log or (lambda m: print(m, file=sys.stderr))
    provenance = _versions()  # the code and tree as the tuning starts
    if kind not in KINDS and kind != TRACKER:
        raise ConfigError(f"unknown tuning kind {kind!r}; allowed: {', '.join(KINDS)}, {TRACKER}")
    if trajectory not in TRAJECTORIES:
        raise ConfigError(f"unknown trajectory {trajectory!r}; allowed: {', '.join(TRAJECTORIES)}")
    s = dict(ga.DEFAULTS)
    s.update({k: v for k, v in (("population", population), ("generations", generations),
                                ("crossover", crossover), ("mutation", mutation),
                                ("elite", elite), ("seed", seed)) if v is not None})
    config = ga.ga_config(kind, ga.parse_bounds(kind, bounds), **s)
    connect_timeout = CONNECT_TIMEOUT if connect_timeout is None else connect_timeout
    check_scheduler(scheduler, connect_timeout, security)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 0):
        raise ConfigError(f"workers must be an integer >= 0 (0 = in this process), got {workers!r}")
    if kind != "pi":
        if kind != TRACKER and system_options.get("controller") not in (None, kind):
            raise ConfigError(f"tune {kind} tunes the {TRACKER_NAMES[kind]} tracker; got controller "
                              f"{system_options['controller']!r}")
        if kind != TRACKER:
            system_options["controller"] = kind
        # every evaluation sets the genes; until then they hold the middle of their bounds
        # (so a gains file without a [pid.<trajectory>] table is no error here)
        start = {f"tracker.{n}": 0.5 * (lo + hi) for n, (lo, hi) in zip(config["names"], config["bounds"])}
        system_options["parameters"] = {**start, **(system_options.get("parameters") or {})}
    system = make_system(trajectory, **system_options)
    if kind != "pi" and not math.isfinite(system.monitor[2]):
        raise ConfigError(f"tune {kind} needs a finite e_max: fitness (44) is MAE/e_MAX")
    _prepare(system, log)
    label = f"tune-{kind}-{trajectory}" + ("" if kind != "pi" else f"-{system.settings['controller']}")
    out = _check_out(Path(out) if out else RESULTS_DIR / label)
    if gains_out is not None:
        gains_out = gains_path(gains_out)  # "tuned", "paper": the committed files, as --gains
        _check_gains_out(gains_out)
    checkpoint = out / "checkpoint.json"
    problem = _problem(system, kind, trajectory)
    if resume:  # fail early, before a cluster is started
        ga.check_resume(ga.load_checkpoint(checkpoint), config, problem, checkpoint)
    elif checkpoint.exists() and not force:
        raise ConfigError(f"{relative(checkpoint)} exists: continue it with --resume or start "
                          "over with --force")
    task = _Task(kind, None if kind in ga.DEFAULT_BOUNDS else config["names"])
    t0 = time.perf_counter()
    ev = evaluator(system, task, workers, scheduler, connect_timeout, security)
    log(f"{label}: {', '.join(f'{n} in [{lo:g}, {hi:g}]' for n, (lo, hi) in zip(config['names'], config['bounds']))}; "
        f"population {config['population']}, {config['generations']} generations, "
        f"seed {config['seed']}; {system.stop:g} s per run on {ev.where}")
    bar = _progress(config, label, progress)
    try:
        out.mkdir(parents=True, exist_ok=True)
        mark(out, OUTPUTS, "tune")  # a tuning directory: the files below, nothing else
        state = ga.run_ga(config, problem, ev, checkpoint, resume=resume,
                          on_generation=lambda st: _tick(bar, st))
        genes, f, reason, t_end = ga.best_of(state)
        written = None
        if gains_out is not None:
            written = _write_gains(gains_out, kind, trajectory, genes, f, reason, ev, state,
                                   config, system, accept_worse, log)
    except KeyboardInterrupt:
        log(f"\ninterrupted; {_checkpointed(checkpoint)} checkpointed in {relative(checkpoint)}; "
            "continue with --resume")
        raise
    except ClusterError as exc:
        raise ClusterError(f"{exc}; {_checkpointed(checkpoint)} checkpointed in "
                           f"{relative(checkpoint)}, continue with --resume") from None
    finally:
        bar.close()
        ev.close()
    with deferred_signals() as stop:  # a signal while the outputs are written waits until
        # they are complete (a second one interrupts them: the checkpoint holds everything)
        wall = time.perf_counter() - t0
        values = _record(genes, f, reason, state, config, system)
        atomic_write(out / "history.csv", ga.history_csv(state).encode())
        atomic_write(out / "convergence.png", ga.convergence_png(
            state, f"GA {kind}, fitness {'(19)' if kind == 'pi' else '(44)'}, {trajectory}"))
        atomic_write(out / "best.toml", format_gains(
            {"pi": values} if kind == "pi" else {kind: {trajectory: values}},
            (f"best gains of {label}",)).encode())
        summary = {"label": label, "best": genes, "fitness": f, "reason": reason, "t_end": t_end,
                   "wall_time_s": wall, "workers": ev.where, "config": config,
                   "settings": problem["settings"], "gains_out": gains_out and relative(gains_out),
                   "gains_written": written, "command": command_line(), "versions": provenance}
        atomic_write(out / "tune.json", (json.dumps(jsonable(summary), indent=2, sort_keys=True,
                                                    allow_nan=False) + "\n").encode())
    if stop[0]:
        log(f"interrupted while writing; {relative(out)} was completed first")
        raise KeyboardInterrupt
    return dict(summary, out=out, evaluations=state["evaluations"])


class _Task:
    """The evaluation task of one tuning: ``kind`` (and the genes' ``names`` of a kind
    without default bounds) fixed, the genes per item (picklable)."""

    def __init__(self, kind, names=None):
        self.kind, self.names = kind, names

    def __call__(self, system, genes):
        item = (self.kind, genes) if self.names is None else (self.kind, genes, self.names)
        return fitness.evaluate_genes(system, item)


def _prepare(system, log):
    """Build the project's FMUs if the system uses them, and validate it."""
    if fmu_store.uses_project_fmus(system):
        fmu_build.ensure_built(log=log)
    with fmu_store.fmu_lock(shared=True):
        validate(system.copy())  # a copy: links resolved here would pin a linked gene


def _record(genes, f, reason, state, config, system):
    values = dict(genes)
    values.update({"fitness": f, "reason": reason, "generations": state["generation"],
                   "population": config["population"], "seed": config["seed"],
                   "stop": system.stop, "coupling": system.coupling,
                   "bounds": " ".join(f"{n}={lo:g}:{hi:g}" for n, (lo, hi) in
                                      zip(config["names"], config["bounds"])),
                   "evaluations": state["evaluations"]})
    for key in ("start", "error"):
        if key in system.settings:
            values[key] = system.settings[key]
    return values


def _write_gains(path, kind, trajectory, genes, f, reason, ev, state, config, system,
                 accept_worse, log):
    """Write the best gains into ``path`` unless the gains there are better on this problem
    (evaluated with the same evaluator); return what happened, for tune.json."""
    old = None
    if gains_path(path).exists():
        table = section(load_gains(str(path)), kind, trajectory)
        if table is not None:
            old = numbers(table, config["names"], f"{path}: [{kind}]")
    if old is not None:
        old_f = ev([list(old.values())])[0][0]
        if old_f <= f and not accept_worse:
            log(f"kept the gains in {relative(path)}: fitness {old_f:.6g} there vs {f:.6g} "
                "found now (lower is better); --accept-worse writes the new ones")
            return {"written": False, "old_fitness": old_f, "new_fitness": f}
        if old_f <= f:
            log(f"warning: writing gains worse than those in {relative(path)} (fitness "
                f"{f:.6g} vs {old_f:.6g}), as --accept-worse asks")
    merge_gains(path, kind, trajectory, _record(genes, f, reason, state, config, system))
    return {"written": True, "old_fitness": None if old is None else old_f, "new_fitness": f}


def _versions():
    return versions()


def _checkpointed(checkpoint):
    try:
        return f"generations 0..{ga.load_checkpoint(checkpoint)['generation']}"
    except ConfigError:
        return "no generation"


class _NoBar:
    def close(self):
        pass


def _progress(config, label, show):
    if not show:
        return _NoBar()
    from tqdm import tqdm  # only with a progress bar
    return tqdm(total=config["generations"] + 1, desc=label, unit="gen", file=sys.stderr,
                dynamic_ncols=True, leave=True)


def _tick(bar, state):
    if isinstance(bar, _NoBar):
        return
    row = state["history"][-1]
    bar.n = state["generation"] + 1
    bar.set_postfix_str(f"best {row['best']:.4g} mean {row['mean']:.4g}", refresh=False)
    bar.refresh()


def tune_bench(trajectory="lemniscate", evaluations=8, workers=(1, 2), log=print,
               **system_options):
    """Fitness evaluations per minute of the PID tuning with each number of Dask workers;
    returns ``{workers: evaluations per minute}``."""
    if isinstance(evaluations, bool) or not isinstance(evaluations, int) or evaluations < 1 \
            or not workers or any(isinstance(n, bool) or not isinstance(n, int) or n < 1
                                  for n in workers):
        raise ConfigError(f"tune-bench needs evaluations >= 1 and workers >= 1, got "
                          f"{evaluations} and {list(workers)}")
    system_options["controller"] = "pid"
    system = _make(trajectory, system_options)
    _prepare(system, log)
    rng = random.Random(0)
    # gains near the tuned ones so that every run completes its full stop time
    base = load_gains(system.settings["gains"])["pid"].get(trajectory) or \
        {"Kp": 60.0, "Ki": 100.0, "Kd": 1.0}
    batch = [[base["Kp"] * rng.uniform(0.9, 1.1), base["Ki"] * rng.uniform(0.9, 1.1),
              base["Kd"] * rng.uniform(0.9, 1.1)] for _ in range(evaluations)]
    rates = {}
    for n in workers:
        ev = DaskEvaluator(system, _Task("pid"), workers=n)
        try:
            ev(batch[:n])  # warm-up: FMUs written and loaded once per worker
            t0 = time.perf_counter()
            res = ev(batch)
            wall = time.perf_counter() - t0
        finally:
            ev.close()
        done = sum(1 for r in res if r[1] == "finished")
        rates[n] = len(batch) / wall * 60.0
        log(f"{n} worker(s): {len(batch)} evaluations of {system.stop:g} s ({done} completed) "
            f"in {wall:.1f} s: {rates[n]:.1f} evaluations/min")
    if len(rates) > 1:
        lo, hi = min(rates), max(rates)
        log(f"speed-up {hi} vs {lo} worker(s): {rates[hi] / rates[lo]:.2f}x")
    return rates


def _make(trajectory, system_options):
    return make_system(trajectory, **system_options)
